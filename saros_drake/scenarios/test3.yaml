# Test Plan 2.0, Test 3: maintain the final orientation commanded (the
# attitude Test 2 ended at), with the satellite control system on.
initial_state:
  attitude: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
scenario:
  name: test3
  description: "Test 3: control on, the commanded final orientation is maintained"
  duration: 30.0
  events:
    - time: 0.0
      satellite_control: true
      robot: false
      attitude_command: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
      note: "hold the attitude reached in Test 2"
  criteria:
    - name: orientation maintained
      description: "the attitude stays within 0.05 deg of its command"
      signal: attitude_angles
      reference: attitude_command
      metric: max_abs
      threshold: 8.726646259971648e-04
    - name: torque within saturation
      signal: actuator_torque
      metric: max_abs
      threshold: 20.0
