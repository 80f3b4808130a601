# Test Plan 2.0, Test 6 (after Test 3, before Test 4): the target is inside
# the workspace (the target satellite's handle); the arm reaches it and holds.
initial_state:
  attitude: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
scenario:
  name: test6
  description: "Test 6: control on, robot on, the handle inside the workspace is reached and held"
  duration: 90.0
  events:
    - time: 0.0
      satellite_control: true
      robot: false
      attitude_command: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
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
    - name: ruckig velocity limit
      signal: joint_velocity_limit_ratio
      metric: max_abs
      threshold: 1.000000001
    - name: ruckig acceleration limit
      signal: joint_acceleration_limit_ratio
      metric: max_abs
      threshold: 1.000000001
    - name: ruckig jerk limit
      signal: joint_jerk_limit_ratio
      metric: max_abs
      threshold: 1.000000001
    - name: attitude held
      description: "the attitude controller keeps the satellite within 0.5 deg while the arm moves"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      threshold: 8.726646259971648e-03
    - name: ensemble CoM fixed
      signal: ensemble_com_W
      metric: max_norm_change
      threshold: 1.0e-5
