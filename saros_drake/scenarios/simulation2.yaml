# Simulation 2 (report section 3.2, Figs 3.6-3.10), Test 2: turn on the chaser
# satellite control system and then operate a roll, pitch and yaw maneuver.
scenario:
  name: simulation2
  description: "Simulation 2 (Test 2): control on, a roll/pitch/yaw maneuver of 10/-5/15 deg is reached and held"
  duration: 90.0
  events:
    - {time: 0.0, satellite_control: false, robot: false}
    - time: 5.0
      satellite_control: true
      attitude_command: {deg: [10, -5, 15]}
      note: "control on, command roll 10 deg, pitch -5 deg, yaw 15 deg"
  criteria:
    - name: command reached and held
      description: "each commanded angle reached within 0.05 deg and held from 60 s on"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      start: 60.0
      threshold: 8.726646259971648e-04
    - name: overshoot below 10 percent
      description: "no angle passes its command by more than 10 % of the step"
      signal: attitude_angles
      reference: attitude_command
      metric: overshoot
      start: 5.0
      threshold: 0.10
    - name: torque within saturation
      description: "the actuators' saturation block is never exceeded"
      signal: actuator_torque
      metric: max_abs
      threshold: 20.0
    - name: robot stays off
      description: "the robot trigger stays off (Fig. 3.10)"
      signal: robot_enable
      metric: max_abs
      threshold: 0.0
    - name: arm held by its servo
      description: "the joints hold their angles within 0.3 deg while the satellite turns"
      signal: joint_positions
      metric: max_change
      threshold: 5.0e-3
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured 5.2e-9 here (2.9e-7 at worst, test6_cooperative): the
      # integrator's error, in proportion to simulator.accuracy (3e-6; 1e-5: 8.6e-7).
      signal: momentum_balance_residual
      metric: max_abs
      threshold: 1.0e-6
    - name: ensemble CoM fixed
      description: "no external force: the ensemble CoM stays fixed in W"
      signal: com_drift
      metric: max_abs
      threshold: 1.0e-5
    - name: robot torque consistency
      description: "the satellite's Euler equation about its CoM balances with the arm's torque on it"
      # Measured 4.4e-15 N·m here, 4.4e-15 N·m at worst (Simulations 2, 5): rounding,
      # the arm's load comes from the plant's own accelerations; the arm's torque on the
      # satellite reaches 1.8 N·m, and a flipped reaction sign leaves twice that. 1e-12
      # N·m is 230 times the worst (10 times would be within the rounding of the 20 N·m
      # actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
