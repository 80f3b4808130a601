# Test Plan 2.0, Test 1 (report Appendix B; Simulation 1, Figs 3.1-3.5):
# maintain the initial orientation with the satellite control system and the
# virtual manipulator control system turned off.
scenario:
  name: test1
  description: "Test 1: control and robot off, the initial attitude is kept and no torque acts"
  duration: 20.0
  events:
    - {time: 0.0, satellite_control: false, robot: false, note: "everything off"}
  criteria:
    - name: attitude unchanged
      description: "the chaser's orientation is maintained along the whole run (Figs 3.1-3.3)"
      signal: attitude_angles
      metric: max_change
      threshold: 1.0e-9
    - name: actuator torque zero
      description: "the satellite control system stays off (Fig. 3.4)"
      signal: actuator_torque
      metric: max_abs
      threshold: 0.0
    - name: robot torque zero
      description: "the manipulator stays off: no torque on the satellite (Fig. 3.5)"
      signal: robot_torque_on_satellite
      metric: max_abs
      threshold: 1.0e-9
    - name: joints at rest
      signal: joint_velocities
      metric: max_abs
      threshold: 1.0e-9
    - name: momentum balance
      description: "the attitude torque is the only external load: dh/dt = τ_act,W, to 1e-6 of the momentum the bodies carry"
      # Measured exactly 0 here: nothing moves.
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
      # Measured exactly 0 here, 4.4e-15 N·m at worst (Simulations 2, 5): rounding, the
      # arm's load comes from the plant's own accelerations; the arm stays off here.
      # 1e-12 N·m is 230 times the worst (10 times would be within the rounding of the
      # 20 N·m actuator terms on another build).
      signal: robot_torque_consistency
      metric: max_abs
      threshold: 1.0e-12
