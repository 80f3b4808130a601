# Test Plan 2.0, Test 4: turn off the satellite control system and turn on the
# manipulator; the target is outside the workspace, so the arm takes its end
# effector as close to it as possible. With propulsion off, the arm's motion
# turns the satellite (the report's "phantom limb") while the ensemble CoM
# stays where it is.
initial_state:
  attitude: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
scenario:
  name: test4
  description: "Test 4: control off, robot on, target outside the workspace: the arm stretches towards it"
  duration: 100.0
  events:
    - time: 0.0
      satellite_control: false
      robot: true
      attitude_command: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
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
    - name: ensemble CoM fixed
      description: "no external force: the ensemble CoM stays fixed in W"
      signal: ensemble_com_W
      metric: max_norm_change
      threshold: 1.0e-5
    - name: propulsion off
      signal: actuator_torque
      metric: max_abs
      threshold: 0.0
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
