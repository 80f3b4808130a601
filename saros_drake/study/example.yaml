# A design study (saros study FILE): a Monte Carlo of Test 6, the reach of
# the handle, with and without cooperative attitude control, over dispersed
# mass properties and initial rates. 32 runs of 30 s: under a minute on two
# cores. Copy it (saros show-study > my_study.yaml), edit, run:
#   saros study my_study.yaml --out runs/my_study [--workers N | --scheduler tcp://HOST:PORT]
# Every key: docs/studies.md. Run again with the same command to continue a
# study that was stopped or killed.

# The study's name (its Optuna study's too); letters, digits, _ and -.
name: test6_monte_carlo
# The base scenario: a shipped name (saros list) or a scenario file
# (relative to this file).
scenario: test6
# Every run ends here (s): events and criteria after it are dropped.
duration: 30.0
# Fixed overrides of the base, as saros run --set takes them.
set: []
# grid (every combination of the design values), monte_carlo (`runs`
# seeded runs at each design point) or optimize (NSGA-II over ranges).
mode: monte_carlo
# Runs per design point.
runs: 16
# The study's seed: run k's draws depend on it and k alone.
seed: 1
# Config fields varied, by path (saros show test6 lists them all).
design:
  - path: attitude_control.cooperative
    values: [false, true]
# Seeded draws per run. mass, inertia: relative (x in 1 + x); com: metres in
# the body frame; field: added to the config value (relative: true scales it).
# An inertia's draws are checked at their extremes: the links are slender
# rods (moments 0.03, 1.7, 1.7 kg·m²), whose moments cannot move apart by
# more than 2 % without breaking the triangle inequality.
# Mass properties and the initial attitude and rate go into the Context of
# one built diagram; other fields rebuild the diagram for the run.
dispersions:
  - {mass: satellite, uniform: [-0.05, 0.05]}
  - {inertia: satellite, uniform: [-0.05, 0.05]}
  - {mass: link1, normal: 0.03}
  - {mass: link2, normal: 0.03}
  - {com: satellite, uniform: [-0.01, 0.01]}
  - {field: initial_state.angular_velocity_S, normal: 2.0e-4}
# Numbers from each run's log (all minimized); the scenario's criteria are
# the constraints (a run that fails one is infeasible).
objectives:
  - {kind: peak_attitude_error, start: 2.0}
  - {kind: actuator_energy}
  - {kind: actuator_impulse}
  - {kind: reach_time, bound: 1.0e-3}
  - {kind: final_distance_error}
  - {kind: peak_robot_torque}
