"""saros_drake: SAROS (Satellite Attitude and RObot Simulator) as a Drake diagram.

The public API: ``run_scenario``, ``list_scenarios``, ``add_saros``,
``make_saros_diagram``, ``make_simulator`` and the config types. The report's equations live in
``saros_drake.kinematics``, ``saros_drake.inertia`` and
``saros_drake.newton_euler`` (numpy only); the plant builder in
``saros_drake.model``.

The names below are imported on first use, so that ``import
saros_drake.kinematics`` stays a numpy-only import.
"""

import importlib

_EXPORTS = {
    "AttitudeControlConfig": "saros_drake.config",
    "ConfigError": "saros_drake.config",
    "Criterion": "saros_drake.config",
    "Event": "saros_drake.config",
    "InitialState": "saros_drake.config",
    "JointServoConfig": "saros_drake.config",
    "JointTrajectoryConfig": "saros_drake.config",
    "SarosConfig": "saros_drake.config",
    "ScenarioConfig": "saros_drake.config",
    "TargetConfig": "saros_drake.config",
    "load_config": "saros_drake.config",
    "INPUT_NAMES": "saros_drake.diagram",
    "OUTPUT_NAMES": "saros_drake.diagram",
    "Saros": "saros_drake.diagram",
    "add_saros": "saros_drake.diagram",
    "make_saros_diagram": "saros_drake.diagram",
    "make_simulator": "saros_drake.diagram",
    "ScenarioResult": "saros_drake.scenarios",
    "list_scenarios": "saros_drake.scenarios",
    "run_scenario": "saros_drake.scenarios",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'saros_drake' has no attribute {name!r}")


def __dir__():
    # A name already imported is in globals() too: list each once.
    return sorted(set(globals()) | set(__all__))
