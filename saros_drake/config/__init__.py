"""The configuration tree of a SAROS run, loaded from YAML with field-level errors.

Every field carries its unit. Lists are per axis (x, y, z of S) or per joint
(joint1, joint2, joint3). Builders read a config and never write into it.
Load with :func:`load_config` (a scenario file) or build one in code.

The integrator, the plant and the live view are Drake's own config structs
(``simulator``: SimulatorConfig, ``plant``: MultibodyPlantConfig,
``visualization``: VisualizationConfig), as Drake's ``examples/hardware_sim``
holds them; a file sets the keys listed in :data:`DRAKE_SECTIONS`. An angle
field (:func:`angle_fields`) reads a list in rad or the same list in degrees
as ``{deg: [10, -5, 15]}``.

Periods are chosen exact in binary (1/8 s rather than 0.1 s) so that the
event schedules of the controllers and the logger never drift apart.

The package's modules, one job each (every name is imported from here):

* :mod:`~saros_drake.config.tree`: the sections (dataclasses, the keys of
  Drake's structs, their defaults and field metadata) and a config as plain
  YAML data;
* :mod:`~saros_drake.config.typecheck`: YAML data and configs built in code
  checked against the sections' declared types;
* :mod:`~saros_drake.config.validation`: the limits a run needs;
* :mod:`~saros_drake.config.yaml_file`: scenario files read and YAML written
  safely (:func:`load_config`, :func:`yaml_flow`);
* :mod:`~saros_drake.config.overrides`: ``--set PATH=VALUE``
  (:func:`apply_overrides`).
"""

from saros_drake.config.overrides import apply_overrides
from saros_drake.config.tree import (
    ANGLE,
    DRAKE_SECTIONS,
    FEEDFORWARD_SAMPLINGS,
    METRIC_MEANINGS,
    METRICS,
    MOVED_KEYS,
    AttitudeControlConfig,
    ConfigError,
    Criterion,
    Event,
    HilConfig,
    InitialState,
    JointServoConfig,
    JointTrajectoryConfig,
    PlantKeys,
    SarosConfig,
    ScenarioConfig,
    SimulatorKeys,
    TargetConfig,
    VisualizationKeys,
    angle_fields,
    config_data,
    in_degrees,
    plain_data,
    section_fields,
)
from saros_drake.config.validation import (
    INTEGRATION_SCHEMES,
    MAX_LOG_ROWS,
    MIN_ACCURACY,
    MIN_PERIOD,
    parse_address,
    validate_config,
)
from saros_drake.config.yaml_file import (
    MAX_FILE_BYTES,
    MAX_NESTING,
    MAX_NODES,
    load_config,
    load_yaml_data,
    yaml_flow,
)

__all__ = [
    "ANGLE",
    "DRAKE_SECTIONS",
    "FEEDFORWARD_SAMPLINGS",
    "INTEGRATION_SCHEMES",
    "MAX_FILE_BYTES",
    "MAX_LOG_ROWS",
    "MAX_NESTING",
    "MAX_NODES",
    "METRICS",
    "METRIC_MEANINGS",
    "MIN_ACCURACY",
    "MIN_PERIOD",
    "MOVED_KEYS",
    "AttitudeControlConfig",
    "ConfigError",
    "Criterion",
    "Event",
    "HilConfig",
    "InitialState",
    "JointServoConfig",
    "JointTrajectoryConfig",
    "PlantKeys",
    "SarosConfig",
    "ScenarioConfig",
    "SimulatorKeys",
    "TargetConfig",
    "VisualizationKeys",
    "angle_fields",
    "apply_overrides",
    "config_data",
    "in_degrees",
    "load_config",
    "load_yaml_data",
    "parse_address",
    "plain_data",
    "section_fields",
    "validate_config",
    "yaml_flow",
]
