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
      attitude_command: [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]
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
    - name: ensemble CoM fixed
      signal: ensemble_com_W
      metric: max_norm_change
      threshold: 1.0e-5
    - name: torque within saturation
      signal: actuator_torque
      metric: max_abs
      threshold: 20.0
