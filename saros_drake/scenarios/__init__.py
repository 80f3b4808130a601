"""The shipped scenarios (the report's Test Plan 2.0 and Simulations 1-5),
``run_scenario`` and the pass criteria. A package of modules, one job each:

- ``catalog``: the shipped YAML files, ``resolve_scenario``;
- ``runner``: a scenario's diagram, its run (``simulate``, ``run_scenario``)
  and its result;
- ``log``: the logged and the derived signals;
- ``physics``: the checks every run makes of its own physics;
- ``criteria``: the criteria checked before a run and measured after it.
"""

from saros_drake.scenarios.catalog import SCENARIO_DIR, list_scenarios, resolve_scenario
from saros_drake.scenarios.criteria import (
    CriterionResult,
    check_criteria_signals,
    evaluate_criterion,
)
from saros_drake.scenarios.log import (
    DERIVED_SIGNALS,
    LOG_SIGNALS,
    LOGGED_OUTPUTS,
    RUCKIG_LIMIT_RATIOS,
    SEQUENCER_OUTPUTS,
)
from saros_drake.scenarios.physics import (
    MOMENTUM_FLOOR,
    PHYSICS_CHECKS,
    held_torque_integral,
    physics_checks,
)
from saros_drake.scenarios.runner import (
    ABORTED,
    ERROR,
    INTERRUPTED,
    ScenarioDiagram,
    ScenarioResult,
    advance_batches,
    build_scenario_diagram,
    check_compare_with,
    checked_config,
    execute_scenario,
    run_scenario,
    shortened,
    simulate,
)

__all__ = [
    "ABORTED",
    "DERIVED_SIGNALS",
    "ERROR",
    "INTERRUPTED",
    "LOGGED_OUTPUTS",
    "LOG_SIGNALS",
    "MOMENTUM_FLOOR",
    "PHYSICS_CHECKS",
    "RUCKIG_LIMIT_RATIOS",
    "SCENARIO_DIR",
    "SEQUENCER_OUTPUTS",
    "CriterionResult",
    "ScenarioDiagram",
    "ScenarioResult",
    "advance_batches",
    "build_scenario_diagram",
    "check_compare_with",
    "check_criteria_signals",
    "checked_config",
    "evaluate_criterion",
    "execute_scenario",
    "held_torque_integral",
    "list_scenarios",
    "physics_checks",
    "resolve_scenario",
    "run_scenario",
    "shortened",
    "simulate",
]
