# Test Plan 2.0, Test 4: turn off the satellite control system and turn on the
# manipulator; the target is outside the workspace, so the arm takes its end
# effector as close to it as possible. With propulsion off, the arm's motion
# turns the satellite (the report's "phantom limb") while the ensemble CoM
# stays where it is.
initial_state:
  attitude: {deg: [10, -5, 15]}
scenario:
  name: test4
  description: "Test 4: control off, robot on, target outside the workspace: the arm stretches towards it"
  duration: 100.0
  events:
    - time: 0.0
      satellite_control: false
      robot: true
      attitude_command: {deg: [10, -5, 15]}
      target_position_W: [2.2, 1.6, 2.6]
      note: "control off, robot on, target outside the workspace"
  criteria:
    - name: arm at the closest reachable point
      description: "the end effector ends on the workspace boundary, closest to the target"
      signal: reach_error
      metric: final_abs
      threshold: 1.0e-3
    - name: target not reachable
      signal: target_reachable
      metric: final_abs
      threshold: 0.0
    - name: arm at rest
      description: "all joint rates below 1e-4 rad/s at the end"
      signal: joint_velocities
      metric: final_abs
      threshold: 1.0e-4
    - name: phantom limb
      description: "with propulsion off the arm's motion turns the satellite"
      signal: attitude_angles
      metric: max_norm_change
      comparison: ">="
      threshold: 0.01
    - name: propulsion off
      signal: actuator_torque
      metric: max_abs
      threshold: 0.0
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
      threshold: 1.0e-3
    - name: joint tracking, velocity
      description: "the plant follows ruckig's plan within 1 mrad/s while the arm moves"
      signal: joint_velocity_error
      metric: max_abs
      threshold: 1.0e-3
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured 1.2e-7 here (2.9e-7 at worst, test6_cooperative): the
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
      # Measured 1.8e-15 N·m here, 4.4e-15 N·m at worst (Simulations 2, 5): rounding,
      # the arm's load comes from the plant's own accelerations; the arm's torque on the
      # satellite reaches 2.2 N·m, and a flipped reaction sign leaves twice that. 1e-12
      # N·m is 230 times the worst (10 times would be within the rounding of the 20 N·m
      # actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
