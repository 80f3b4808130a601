# Test 6 with cooperative control: the attitude controller adds the arm's
# predicted reaction torque (chaser model + ruckig's plan, the mean over
# each coming period) before its saturation, so the actuator cancels the
# disturbance as it happens instead of correcting the error it leaves.
# Measured (drake 1.51.1): peak attitude error 1.3e-5 rad after the robot
# is switched on, against 4.1e-3 rad for feedback alone (test6): 320x.
initial_state:
  attitude: {deg: [10, -5, 15]}
attitude_control:
  cooperative: true
scenario:
  name: test6_cooperative
  description: "Test 6 with cooperative control: the arm's reaction cancelled as it happens"
  duration: 90.0
  compare_with: test6
  events:
    - time: 0.0
      satellite_control: true
      robot: false
      attitude_command: {deg: [10, -5, 15]}
    - {time: 2.0, robot: true, note: "robot on, target: the handle"}
  criteria:
    - name: target reached
      description: "distance error below 1 mm at the end"
      signal: distance_error
      metric: final_abs
      threshold: 1.0e-3
    - name: arm at rest
      description: "all joint rates below 1e-4 rad/s at the end"
      signal: joint_velocities
      metric: final_abs
      threshold: 1.0e-4
    - name: attitude held cooperatively
      description: "the satellite stays within 2e-4 rad of its command while the arm reaches (30x below feedback alone)"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      start: 2.0
      threshold: 2.0e-4
    - name: actuator below saturation
      description: "the cancelling torque never saturates the actuator (limit 20 N·m)"
      signal: actuator_torque
      metric: max_abs
      threshold: 19.99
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
      start: 2.0
      threshold: 1.0e-3
    - name: joint tracking, velocity
      description: "the plant follows ruckig's plan within 1 mrad/s while the arm moves"
      signal: joint_velocity_error
      metric: max_abs
      start: 2.0
      threshold: 1.0e-3
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured 2.9e-7 here (2.9e-7 at worst, test6_cooperative): the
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
      # Measured 8.9e-16 N·m here, 4.4e-15 N·m at worst (Simulations 2, 5): rounding,
      # the arm's load comes from the plant's own accelerations; the arm's torque on the
      # satellite reaches 1.9 N·m, and a flipped reaction sign leaves twice that. 1e-12
      # N·m is 230 times the worst (10 times would be within the rounding of the 20 N·m
      # actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
