# Test Plan 2.0, Test 5: turn on the satellite's control system again while
# the manipulator pursues the (unreachable) target: cooperative motion.
initial_state:
  attitude: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
scenario:
  name: test5
  description: "Test 5: control back on while the arm pursues the target; the attitude recovers"
  duration: 150.0
  events:
    - time: 0.0
      satellite_control: false
      robot: true
      attitude_command: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
      target_position_W: [2.2, 1.6, 2.6]
      note: "Test 4: control off, robot on, target outside the workspace"
    - {time: 30.0, satellite_control: true, note: "control on again while the arm moves"}
  criteria:
    - name: attitude recovers
      description: "the attitude is back within 0.05 deg of its command at the end"
      signal: attitude_angles
      reference: attitude_command
      metric: final_abs
      threshold: 8.726646259971648e-04
    - name: arm keeps pursuing
      description: "the end effector ends at the point closest to the target"
      signal: reach_error
      metric: final_abs
      threshold: 1.0e-3
    - name: arm at rest
      signal: joint_velocities
      metric: final_abs
      threshold: 1.0e-4
    - name: torque within saturation
      signal: actuator_torque
      metric: max_abs
      threshold: 20.0
    - name: ensemble CoM fixed
      signal: ensemble_com_W
      metric: max_norm_change
      threshold: 1.0e-5
