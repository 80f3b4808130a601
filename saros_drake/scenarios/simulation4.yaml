# Simulation 4 (report section 3.4, Figs 3.20-3.28): Test 3, then Test 6:
# hold the orientation, then reach the handle inside the workspace and hold
# it while the attitude controller fights the arm's disturbance.
initial_state:
  attitude: {deg: [10, -5, 15]}
scenario:
  name: simulation4
  description: "Simulation 4 (Tests 3, 6): hold, then reach the handle inside the workspace"
  duration: 110.0
  events:
    - time: 0.0
      satellite_control: true
      robot: false
      attitude_command: {deg: [10, -5, 15]}
      note: "Test 3: hold the commanded orientation"
    - {time: 20.0, robot: true, note: "Test 6: robot on, target: the handle"}
  criteria:
    - name: "Test 3: orientation maintained"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      end: 20.0
      threshold: 8.726646259971648e-04
    - name: "Test 6: target reached"
      description: "distance error below 1 mm at the end (Fig. 3.27)"
      signal: distance_error
      metric: final_abs
      threshold: 1.0e-3
    - name: "Test 6: arm at rest"
      description: "all joint rates below 1e-4 rad/s at the end (Fig. 3.28)"
      signal: joint_velocities
      metric: final_abs
      threshold: 1.0e-4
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
      start: 20.0
      threshold: 1.0e-3
    - name: joint tracking, velocity
      description: "the plant follows ruckig's plan within 1 mrad/s while the arm moves"
      signal: joint_velocity_error
      metric: max_abs
      start: 20.0
      threshold: 1.0e-3
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured 2.3e-7 here (2.9e-7 at worst, test6_cooperative): the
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
      # Measured 1.3e-15 N·m here, 4.4e-15 N·m at worst (Simulations 2, 5): rounding,
      # the arm's load comes from the plant's own accelerations; the arm's torque on the
      # satellite reaches 1.9 N·m, and a flipped reaction sign leaves twice that. 1e-12
      # N·m is 230 times the worst (10 times would be within the rounding of the 20 N·m
      # actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
