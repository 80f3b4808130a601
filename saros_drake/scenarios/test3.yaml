# Test Plan 2.0, Test 3: maintain the final orientation commanded (the
# attitude Test 2 ended at), with the satellite control system on.
initial_state:
  attitude: {deg: [10, -5, 15]}
scenario:
  name: test3
  description: "Test 3: control on, the commanded final orientation is maintained"
  duration: 30.0
  events:
    - time: 0.0
      satellite_control: true
      robot: false
      attitude_command: {deg: [10, -5, 15]}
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
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured 8.4e-10 here (2.9e-7 at worst, test6_cooperative): the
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
      # Measured 4.5e-19 N·m here, 4.4e-15 N·m at worst (Simulations 2, 5): rounding,
      # the arm's load comes from the plant's own accelerations; the arm's torque on the
      # satellite reaches 0.00017 N·m, and a flipped reaction sign leaves twice that.
      # 1e-12 N·m is 230 times the worst (10 times would be within the rounding of the
      # 20 N·m actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
