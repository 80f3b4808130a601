# Simulation 5 with cooperative control (attitude_control.cooperative): the
# same timeline, the arm's predicted reaction cancelled by the attitude
# actuator while control is on. Measured (drake 1.51.1): peak attitude error
# in the Test 6 phase 9.1e-5 rad against 3.7e-3 rad for feedback alone (41x).
# With propulsion off (Test 4) there is nothing to cooperate with: the
# phantom limb is the same.
attitude_control:
  cooperative: true
scenario:
  name: simulation5_cooperative
  description: "Simulation 5 with cooperative control (the arm's reaction cancelled)"
  duration: 320.0
  compare_with: simulation5
  events:
    - {time: 0.0, satellite_control: false, robot: false, note: "Test 1: everything off"}
    - time: 20.0
      satellite_control: true
      attitude_command: {deg: [10, -5, 15]}
      note: "Test 2: control on, roll 10 deg, pitch -5 deg, yaw 15 deg"
    - {time: 80.0, note: "Test 3: hold the commanded orientation"}
    - {time: 100.0, robot: true, note: "Test 6: robot on, target: the handle"}
    - time: 170.0
      satellite_control: false
      target_position_W: [2.2, 1.6, 2.6]
      note: "Test 4: propulsion off, target outside the workspace"
    - {time: 250.0, satellite_control: true, note: "Test 5: propulsion on while the arm pursues"}
  criteria:
    - name: "Test 1: attitude unchanged"
      signal: attitude_angles
      metric: max_change
      end: 20.0
      threshold: 1.0e-9
    - name: "Test 2: command reached"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      start: 75.0
      end: 100.0
      threshold: 8.726646259971648e-04
    - name: "Test 2: overshoot below 10 percent"
      signal: attitude_angles
      reference: attitude_command
      metric: overshoot
      start: 20.0
      end: 100.0
      threshold: 0.10
    - name: "Test 6: attitude held cooperatively"
      description: "within 2e-4 rad of the command while the arm reaches (30x below feedback alone)"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      start: 100.0
      end: 169.9
      threshold: 2.0e-4
    - name: "Test 6: target reached"
      signal: distance_error
      metric: final_abs
      end: 169.9
      threshold: 1.0e-3
    - name: "Test 6: arm at rest"
      signal: joint_velocities
      metric: final_abs
      end: 169.9
      threshold: 1.0e-4
    - name: "Test 4: phantom limb"
      signal: attitude_angles
      metric: max_norm_change
      start: 170.0
      end: 250.0
      comparison: ">="
      threshold: 0.01
    - name: "Test 5: attitude recovers"
      signal: attitude_angles
      reference: attitude_command
      metric: final_abs
      threshold: 8.726646259971648e-04
    - name: "Test 5: arm keeps pursuing"
      signal: reach_error
      metric: final_abs
      threshold: 1.0e-3
    - name: "Test 5: arm at rest"
      signal: joint_velocities
      metric: final_abs
      threshold: 1.0e-4
    - name: torque within saturation
      signal: actuator_torque
      metric: max_abs
      threshold: 20.0
    - name: ruckig reference velocity limit
      description: "ruckig's plan as the servo gets it stays within its velocity limit at the controller's samples (it runs at it, by construction; 1e-4 is the C++ reference's integration)"
      signal: ruckig_velocity_limit_ratio
      metric: max_abs
      threshold: 1.0001
    - name: ruckig reference acceleration limit
      signal: ruckig_acceleration_limit_ratio
      metric: max_abs
      threshold: 1.0001
    - name: ruckig reference jerk limit
      signal: ruckig_jerk_limit_ratio
      metric: max_abs
      threshold: 1.0001
    - name: plant joint velocity limit
      description: "the plant's joints stay within 5 % of ruckig's velocity limit"
      signal: joint_velocity_limit_ratio
      metric: max_abs
      threshold: 1.05
    - name: plant joint acceleration limit
      description: "the plant's joints stay within 5 % of ruckig's acceleration limit"
      signal: joint_acceleration_limit_ratio
      metric: max_abs
      threshold: 1.05
    - name: joint tracking, position
      description: "the plant follows ruckig's plan within 1 mrad while the arm moves"
      signal: joint_position_error
      metric: max_abs
      start: 100.0
      threshold: 1.0e-3
    - name: joint tracking, velocity
      description: "the plant follows ruckig's plan within 1 mrad/s while the arm moves"
      signal: joint_velocity_error
      metric: max_abs
      start: 100.0
      threshold: 1.0e-3
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured 8.4e-8 here (2.9e-7 at worst, test6_cooperative): the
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
      # satellite reaches 2.2 N·m, and a flipped reaction sign leaves twice that. 1e-12
      # N·m is 230 times the worst (10 times would be within the rounding of the 20 N·m
      # actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
