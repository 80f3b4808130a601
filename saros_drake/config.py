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
"""

import codecs
import dataclasses
import difflib
import math
import numbers
import os
import re
import stat
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig
from pydrake.visualization import VisualizationConfig

from saros_drake.kinematics import (
    ArgumentTypeError,
    finite_number,
    instance_of,
    one_line,
    short_repr,
)
from saros_drake.metrics import METRICS as _METRIC_TABLE

#: ``dataclasses.field`` metadata of an angle field: a list of angles (rad)
#: that a file may also give in degrees, ``{deg: [...]}``.
ANGLE = types.MappingProxyType({"unit": "rad"})


class ConfigError(ValueError):
    """A scenario or config that cannot be run; the message names the source,
    the field and the value, on one line of at most
    ``saros_drake.kinematics.MESSAGE_LIMIT`` characters whatever it quotes."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


@dataclass
class AttitudeControlConfig:
    """The satellite's attitude PID (Eq. 2.27) and its actuators.

    The error is the rotation vector from the measured attitude S to the
    commanded one C, expressed in S; the derivative term acts on the measured
    angular velocity w_WS_S (no derivative kick on command steps). How the
    defaults were tuned: BUILD_NOTES.md, "Controller tuning".
    """

    #: Sample period of the controller (s).
    period: float = 1.0 / 8.0
    #: Proportional gain per axis of S (N·m/rad).
    kp: list[float] = field(default_factory=lambda: [45.0, 45.0, 45.0])
    #: Integral gain per axis (N·m/(rad·s)).
    ki: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    #: Derivative gain per axis, on the measured rate (N·m·s/rad).
    kd: list[float] = field(default_factory=lambda: [280.0, 280.0, 280.0])
    #: Actuator saturation per axis (N·m): |torque| never exceeds this.
    torque_limit: list[float] = field(default_factory=lambda: [20.0, 20.0, 20.0])
    #: Anti-windup clamp of the integral of the error per axis (rad·s).
    integral_limit: list[float] = field(default_factory=lambda: [2.0, 2.0, 2.0])
    #: The integral only accumulates on axes whose error is within this band
    #: (rad): it trims what is left near the command, not the maneuver.
    integral_band: list[float] = field(
        default_factory=lambda: [0.0087, 0.0087, 0.0087], metadata=ANGLE
    )
    #: Cooperative control: add the arm's predicted reaction torque (from the
    #: chaser model and the planned joint trajectory) before the saturation,
    #: so that the actuator cancels the disturbance as it happens.
    cooperative: bool = False
    #: How the prediction is held over a controller period: "impulse" (the
    #: mean over the coming period, which ruckig's plan knows) or "start"
    #: (its value at the period's start).
    feedforward_sampling: str = "impulse"
    #: Share of each axis's torque_limit the predicted reaction may take (the
    #: rest is the PID's own); a cooperative reach that would need more is
    #: slowed down (ruckig's limits scaled for that move).
    feedforward_torque_budget: float = 0.8
    #: Every mass and inertia of the feed-forwards' own model scaled by
    #: (1 + this), to study model mismatch (-1 < value <= 1).
    feedforward_model_error: float = 0.0


@dataclass
class JointTrajectoryConfig:
    """The ruckig joint trajectory generator and the joint position limits.

    It runs on the flight computer with the attitude controller, at the same
    8 Hz; the joint servo that follows it is continuous (the drive
    electronics). At the default limits a period moves a joint by at most
    12.5 mrad, and ruckig keeps the reference's jerk within its limit.
    """

    #: Sample period of the generator (s).
    period: float = 1.0 / 8.0
    #: Per-joint velocity limit (rad/s).
    max_velocity: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    #: Per-joint acceleration limit (rad/s²).
    max_acceleration: list[float] = field(default_factory=lambda: [0.05, 0.05, 0.05])
    #: Per-joint jerk limit (rad/s³).
    max_jerk: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    #: Lower joint position limits (rad).
    min_position: list[float] = field(
        default_factory=lambda: [-math.pi, -math.pi / 6.0, 0.0], metadata=ANGLE
    )
    #: Upper joint position limits (rad).
    max_position: list[float] = field(
        default_factory=lambda: [math.pi, math.pi, math.pi], metadata=ANGLE
    )
    #: Recompute p_AT from the current satellite pose every period (Eq.
    #: 2.39-2.41, the report's dynamic correction). False freezes p_AT at the
    #: moment the robot is switched on.
    dynamic_correction: bool = True


@dataclass
class JointServoConfig:
    """The joint servo: a continuous PID per joint (Drake's C++ PidController)
    tracking the desired joint state, its torque clipped to ``torque_limit``.
    How the default gains were chosen: BUILD_NOTES.md, "Controller tuning".
    """

    #: Proportional gain per joint (N·m/rad).
    kp: list[float] = field(default_factory=lambda: [180.0, 100.0, 20.0])
    #: Integral gain per joint (N·m/(rad·s)).
    ki: list[float] = field(default_factory=lambda: [18.0, 10.0, 2.0])
    #: Derivative gain per joint (N·m·s/rad).
    kd: list[float] = field(default_factory=lambda: [240.0, 150.0, 20.0])
    #: Torque limit per joint (N·m).
    torque_limit: list[float] = field(default_factory=lambda: [100.0, 100.0, 100.0])
    #: Add the model's joint torques for the planned motion (the inverse
    #: dynamics of the free-floating chaser) to the PID's output.
    feedforward: bool = True


class SimulatorKeys:
    """The integrator: Drake's SimulatorConfig, applied with ApplySimulatorConfig.

    A scenario sets the keys below (this class documents them: pydrake's
    struct carries no field docs); Drake's other fields keep their defaults,
    ``start_time`` 0 (a scenario's times start there). Why these defaults:
    BUILD_NOTES.md, "The diagram: choices and why".
    """

    #: Integration scheme: one of Drake's names (GetIntegrationSchemes()).
    integration_scheme: str
    #: Largest integrator step (s); the controllers' periods bound it anyway.
    max_step_size: float
    #: Integrator accuracy (relative) for error-controlled schemes; at least
    #: 1e-12 (finer is rounding: a run that never ends), below 1.
    accuracy: float
    #: Error-controlled steps (true) or fixed steps of max_step_size (false).
    use_error_control: bool
    #: Pace the run at this many simulated seconds per wall second; 0: as
    #: fast as possible (``saros run --realtime-rate`` sets it for one run).
    target_realtime_rate: float


class PlantKeys:
    """The MultibodyPlant: Drake's MultibodyPlantConfig.

    A scenario sets the key below. The chaser and the target have no
    collision geometry, so Drake's contact fields would change nothing and
    are not keys of a scenario.
    """

    #: 0 for a continuous-time plant (integrated by ``simulator``); > 0 for
    #: a discrete plant with this step (s), at least 1e-5.
    time_step: float


class VisualizationKeys:
    """The live view: Drake's VisualizationConfig, applied with ApplyVisualizationConfig.

    Only a run given a Meshcat (``saros run --meshcat``, a notebook's) has a
    visualizer; a batch run adds none. A scenario sets the keys below. Of
    Drake's other fields: the proximity and contact ones are off (the models
    have no collision geometry, so there is nothing to show), the LCM bus is
    a null one (no Meldis traffic), ``enable_meshcat_creation`` has no effect
    (the Meshcat is the caller's), and Drake 1.58's mouse spring is off (it
    would take the plant's applied spatial force input and push the chaser).
    """

    #: Period of the viewer's updates (s), at least 1e-5. 1/32 s by default
    #: (exact in binary, as the controllers' periods are); a live run's
    #: integrator steps also end at these times, so its log differs from a
    #: batch run's within the integrator's accuracy.
    publish_period: float
    #: Draw the bodies' visual geometry.
    publish_illustration: bool
    #: Add each body's equivalent inertia ellipsoid (its own layer in Meshcat).
    publish_inertia: bool
    #: Clear the visualizer's drawing when a simulation initializes.
    delete_on_initialization_event: bool
    #: Add opacity sliders for the drawn layers to Meshcat's controls.
    enable_alpha_sliders: bool


#: Drake's config structs a scenario holds, each with the class that lists
#: (and documents) the keys a scenario may set; the others keep Drake's
#: defaults (or the ones their keys class names).
DRAKE_SECTIONS = types.MappingProxyType(
    {
        SimulatorConfig: SimulatorKeys,
        MultibodyPlantConfig: PlantKeys,
        VisualizationConfig: VisualizationKeys,
    }
)

#: Keys a scenario once had and where they are now (old path -> new path).
MOVED_KEYS = types.MappingProxyType(
    {
        "plant.integration_scheme": "simulator.integration_scheme",
        "plant.max_step_size": "simulator.max_step_size",
        "plant.accuracy": "simulator.accuracy",
    }
)


def _default_simulator() -> SimulatorConfig:
    # Why 3e-6 and runge_kutta3: BUILD_NOTES.md, "The diagram: choices and why".
    return SimulatorConfig(
        integration_scheme="runge_kutta3",
        max_step_size=1.0 / 8.0,
        accuracy=3e-6,
        use_error_control=True,
        target_realtime_rate=0.0,
    )


def _default_plant() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(time_step=0.0)


def _default_visualization() -> VisualizationConfig:
    # What VisualizationKeys says of the fields that are not keys.
    visualization = VisualizationConfig(
        publish_period=1.0 / 32.0, publish_proximity=False, publish_contacts=False
    )
    if hasattr(visualization, "mouse_interaction_stiffness"):  # Drake 1.58, not 1.51
        visualization.mouse_interaction_stiffness = None
    return visualization


def section_fields(schema) -> dict[str, type] | None:
    """A section's keys and their types, in file order: a dataclass's fields,
    or the keys of a Drake struct (:data:`DRAKE_SECTIONS`) that this Drake
    has; None when ``schema`` is not a section."""
    if dataclasses.is_dataclass(schema):
        return typing.get_type_hints(schema)
    keys = DRAKE_SECTIONS.get(schema)
    if keys is None:
        return None
    drake = {item.name: item.type for item in schema.__fields__}
    return {name: drake[name] for name in typing.get_type_hints(keys) if name in drake}


def _refuse_drake_field(schema, key, path: str, source: str) -> None:
    """ConfigError for a field of a Drake struct that is not a scenario's key."""
    if schema in DRAKE_SECTIONS and key in {item.name for item in schema.__fields__}:
        raise ConfigError(
            f"{source}: {path} is a field of Drake's {schema.__name__} that a scenario does "
            f"not set (its keys: {', '.join(section_fields(schema))})"
        )


def angle_fields(schema) -> frozenset[str]:
    """The names of the angle fields (ANGLE metadata) of a section."""
    if not dataclasses.is_dataclass(schema):
        return frozenset()
    return frozenset(
        item.name for item in dataclasses.fields(schema) if item.metadata.get("unit") == "rad"
    )


def _angle_list(value, where: str, source: str):
    """A file's value of an angle field in rad: ``{deg: [...]}`` converted
    (math.radians, so that ``{deg: [10]}`` is exactly math.radians(10)),
    anything else returned as it is, for the type check."""
    if not isinstance(value, dict):
        return value
    if list(value) != ["deg"]:
        raise ConfigError(
            f"{source}: {where} must be a list in rad or {{deg: [...]}} in degrees, "
            f"got {short_repr(value)}"
        )
    degrees = value["deg"]
    if not isinstance(degrees, list):
        raise ConfigError(f"{source}: {where}.deg must be a list, got {short_repr(degrees)}")
    radians = []
    for index, item in enumerate(degrees):
        _check_leaf(item, float, f"{where}.deg[{index}]", source)
        radians.append(math.radians(item))
    return radians


def in_degrees(values):
    """The list of angles ``values`` (rad) as ``{"deg": [...]}`` when each
    has a short decimal in degrees that reads back as exactly it (the
    shipped scenarios' 10, -5, 15); else ``values`` unchanged."""
    if not isinstance(values, list) or not values:
        return values
    degrees = []
    for value in values:
        found = None
        for digits in range(7):
            candidate = round(math.degrees(value), digits)
            if candidate.is_integer():
                candidate = int(candidate)
            if math.radians(candidate).hex() == float(value).hex():
                found = candidate
                break
        if found is None:
            return values
        degrees.append(found)
    return {"deg": degrees}


@dataclass
class InitialState:
    """Where the run starts."""

    #: Satellite attitude as 1-2-3 angles (roll, pitch, yaw) of R_WS (rad).
    attitude: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata=ANGLE)
    #: Satellite CoM position p_WS in W (m).
    position_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Satellite angular velocity w_WS_S (rad/s, in S).
    angular_velocity_S: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Satellite CoM velocity v_WS_W (m/s, in W).
    velocity_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Joint angles θ (rad).
    joint_positions: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata=ANGLE)


@dataclass
class TargetConfig:
    """The target satellite, drawn in Meshcat; its handle is the default T."""

    #: Position of the target body in W (m).
    position_W: list[float] = field(default_factory=lambda: [3.0, 0.0, 1.5])
    #: Attitude of the target body, 1-2-3 angles of R_WT (rad).
    attitude: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata=ANGLE)


@dataclass
class Event:
    """One step of a scenario's timeline; unset fields keep their value."""

    #: Time of the event (s).
    time: float = 0.0
    #: Switch the satellite's attitude control (propulsion) on or off.
    satellite_control: bool | None = None
    #: New commanded attitude, 1-2-3 angles (rad).
    attitude_command: list[float] | None = field(default=None, metadata=ANGLE)
    #: Switch the robot (joint trajectory generator) on or off.
    robot: bool | None = None
    #: New target point p_WT (m, in W).
    target_position_W: list[float] | None = None
    #: What this step is for, for the protocol.
    note: str = ""


@dataclass
class Criterion:
    """A pass criterion: a metric of a logged signal compared to a threshold.

    The metric (:data:`METRIC_MEANINGS` says what each does) is taken over
    the window of samples with ``start <= t <= end`` (``end`` unset = the
    end of the run), of the chosen components (empty = all), after
    subtracting ``reference`` (another logged signal) if set.
    """

    #: What the protocol calls it (one line; must not be empty).
    name: str = ""
    #: The logged signal judged (one of saros_drake.scenarios.LOG_SIGNALS).
    signal: str = ""
    #: How the window is measured: one of METRICS (docs/scenario-schema.md
    #: says what each measures).
    metric: str = "max_abs"
    #: The bound the measure is compared to, in the signal's unit.
    threshold: float = 0.0
    #: "<=" (pass when the measure is at most the threshold) or ">=".
    comparison: str = "<="
    #: A logged signal subtracted from ``signal`` before the metric (its
    #: final value for "overshoot"); empty: none.
    reference: str = ""
    #: The components of the signal judged (0-based); empty: all.
    components: list[int] = field(default_factory=list)
    #: Start of the window (s).
    start: float = 0.0
    #: End of the window (s); null: the end of the run.
    end: float | None = None
    #: The report's claim this criterion makes measurable.
    description: str = ""


@dataclass
class ScenarioConfig:
    """A scenario: the test-plan step it plays and how it is judged."""

    #: The scenario's name: the protocol's title and the run folder's prefix.
    name: str = "unnamed"
    #: One line for `saros list`.
    description: str = ""
    #: Simulated duration (s).
    duration: float = 60.0
    #: Period of the log (s): every second controller sample, 2560 rows in
    #: a 320 s run (each row evaluates the arm's load, the plant's forward
    #: dynamics, in Python: logging every sample costs a third of a run).
    log_period: float = 1.0 / 8.0
    #: The timeline, in time order.
    events: list[Event] = field(default_factory=list)
    #: How the run is judged; all must pass.
    criteria: list[Criterion] = field(default_factory=list)
    #: A scenario (shipped name or file) to run beside this one for the
    #: ``attitude_error_comparison.png`` figure; empty: none.
    compare_with: str = ""


@dataclass
class HilConfig:
    """The real-time link to the EPOS facility (``saros hil``).

    The facility frame F is placed by ``X_FW``: a point p_W of the simulation
    is commanded at p_F = X_FW p_W. The commanded chaser pose is checked
    against the facility's workspace box and speed/acceleration envelope
    every cycle; a pose outside it is clamped and flagged.
    """

    #: Chaser-state send rate (Hz). 250 Hz is EPOS's command rate; its period
    #: 4 ms is not exact in binary, so cycle k is always scheduled at
    #: t0 + k/rate (never by adding periods up), which cannot drift.
    rate: float = 250.0
    #: Where chaser states go: "HOST:PORT" (resolved once, before the run).
    epos_address: str = "127.0.0.1:25000"
    #: The local address every socket of the link binds to (loopback by
    #: default: a lab network must be named, never 0.0.0.0 by accident).
    interface: str = "127.0.0.1"
    #: Where target states are received: "HOST:PORT"; empty = on the socket
    #: chaser states are sent from (as KUKA RSI does), so the facility
    #: answers to the address it hears from and no port needs agreeing on.
    listen_address: str = ""
    #: The only sender accepted: empty = exactly ``epos_address`` (host and
    #: port); "HOST:PORT" another one; "HOST" any port of that host.
    peer: str = ""
    #: A shared secret (a file of at least 32 bytes): every datagram then
    #: carries an HMAC-SHA256 over its bytes and a signing timestamp
    #: (saros_drake.hil.auth); empty = no authentication.
    key_file: str = ""
    #: No valid target state for this long (s), since the start or since
    #: the last one, is reported at once: the loop is open.
    first_target_timeout: float = 1.0
    #: Facility frame pose: position of W's origin in F (m) ...
    p_FW: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: ... and the 1-2-3 angles of R_FW (rad).
    attitude_FW: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0], metadata=ANGLE)
    #: Facility workspace for the chaser position p_FS, a box (m).
    workspace_min_F: list[float] = field(default_factory=lambda: [-5.0, -5.0, -5.0])
    workspace_max_F: list[float] = field(default_factory=lambda: [5.0, 5.0, 5.0])
    #: Where the facility's target point p_FT can be, a box (m), and how fast
    #: the robot carrying it can move (m/s): a target state outside either
    #: is rejected and counted, never acted on.
    target_workspace_min_F: list[float] = field(default_factory=lambda: [-5.0, -5.0, -5.0])
    target_workspace_max_F: list[float] = field(default_factory=lambda: [5.0, 5.0, 5.0])
    target_max_speed: float = 2.0
    #: Envelope of the commanded motion: speed (m/s), acceleration (m/s²),
    #: angular speed (rad/s).
    max_speed: float = 0.5
    max_acceleration: float = 1.0
    max_angular_speed: float = 0.5
    #: Target data older than this (s of simulated time) is stale: the arm
    #: comes to rest and the attitude controller holds the current attitude.
    stale_timeout: float = 0.2
    #: Where the arm's target comes from: "facility" (target states) or
    #: "input" (the diagram's target_position_W input).
    target_source: str = "facility"
    #: A cycle later than this (s) counts as a deadline miss.
    lateness_limit: float = 0.004
    #: What a run of misses does: "warn", or "abort" after
    #: ``abort_after_misses`` consecutive misses: 100 (0.4 s at 250 Hz), as
    #: KUKA RSI allows by default; 25 aborted Test 6 on a shared machine at
    #: its first stall of 0.12 s.
    miss_policy: str = "abort"
    abort_after_misses: int = 100
    #: Who puts the chaser states on the wire: "process" (a small sender
    #: process of its own, SCHED_FIFO where the OS allows, sends each
    #: precomputed datagram at its deadline while the simulation computes
    #: the next: saros_drake/hil/sender.py) or "inline" (the simulation's
    #: loop sends each itself, between two advances).
    sender: str = "process"
    #: With the sender process: how many periods earlier than the inline
    #: loop a chaser state is computed (each one adds a period, 4 ms at
    #: 250 Hz, to the loop's delay and to the time the simulation may take
    #: over a cycle without a miss). 0..4.
    compute_ahead: int = 1
    #: Extrapolate the facility's target to the moment the facility applies
    #: the chaser state computed now, from its age, its measured velocity
    #: and the measured round-trip delay (wire version 2's applied echo).
    target_prediction: bool = False


@dataclass(eq=False)
class SarosConfig:
    """Everything one run needs.

    Two configs are equal when their YAML data (:func:`config_data`) is:
    Drake's config structs compare by identity.
    """

    #: The integrator (Drake's SimulatorConfig; keys: section ``simulator``).
    simulator: SimulatorConfig = field(default_factory=_default_simulator)
    #: The plant (Drake's MultibodyPlantConfig; keys: section ``plant``).
    plant: MultibodyPlantConfig = field(default_factory=_default_plant)
    #: The live view (Drake's VisualizationConfig; keys: section ``visualization``).
    visualization: VisualizationConfig = field(default_factory=_default_visualization)
    attitude_control: AttitudeControlConfig = field(default_factory=AttitudeControlConfig)
    joint_trajectory: JointTrajectoryConfig = field(default_factory=JointTrajectoryConfig)
    joint_servo: JointServoConfig = field(default_factory=JointServoConfig)
    initial_state: InitialState = field(default_factory=InitialState)
    target: TargetConfig = field(default_factory=TargetConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    hil: HilConfig = field(default_factory=HilConfig)

    def __eq__(self, other):
        if not isinstance(other, SarosConfig):
            return NotImplemented
        return config_data(self) == config_data(other)


#: The finest ``simulator.accuracy`` (relative): finer is rounding.
MIN_ACCURACY = 1e-12
#: Values of ``AttitudeControlConfig.feedforward_sampling``.
FEEDFORWARD_SAMPLINGS = ("impulse", "start")

#: What each ``Criterion.metric`` measures over the window's samples x(t)
#: (the signal less its reference, if set) of the chosen components.
METRIC_MEANINGS = {name: metric.meaning for name, metric in _METRIC_TABLE.items()}
#: The values of ``Criterion.metric``.
METRICS = tuple(METRIC_MEANINGS)


#: Shortest period or step (s) a config may ask for: at most 1e5 steps per
#: simulated second, so that no legal value makes a run that never ends.
MIN_PERIOD = 1e-5
#: Most rows a run's log may have (8.7 h at the default 1/8 s): the log is
#: kept in memory, 131 numbers a row (260 MB at this cap), and the signals
#: derived from it after the run have as many rows.
MAX_LOG_ROWS = 250_000
#: Drake's integration schemes, the values of ``simulator.integration_scheme``.
INTEGRATION_SCHEMES = tuple(GetIntegrationSchemes())
#: Largest scenario file (bytes); the shipped ones are below 10 KB.
MAX_FILE_BYTES = 1024 * 1024
#: Deepest nesting of a scenario file; the shipped ones nest 6 deep.
MAX_NESTING = 32
#: Most nodes of a scenario file's YAML, an alias counting as a copy of what
#: it names: what the file stands for once expanded, not its bytes.
MAX_NODES = 100_000


def load_config(path: str | Path) -> SarosConfig:
    """Reads a scenario YAML file into a validated :class:`SarosConfig`.

    The file is YAML 1.2 as far as numbers go (``1e3`` is a float), in
    UTF-8, at most MAX_FILE_BYTES long, nested at most MAX_NESTING deep,
    expanding to at most MAX_NODES nodes, without duplicate keys.

    Raises:
        ConfigError: naming the file, the field and the value, for a missing
            file, one that is not UTF-8 or too large, bad YAML, a duplicate
            or unknown key, a wrong type, a non-finite number or an
            impossible limit.
        ArgumentTypeError: when ``path`` is not a path.
    """
    if not isinstance(path, str | os.PathLike):
        raise ArgumentTypeError(f"path must be a str or a Path, got {short_repr(path)}")
    path = Path(path)
    # The file's name is at the end of its path: a long path keeps its tail.
    source = str(path) if len(str(path)) <= 100 else "..." + str(path)[-97:]
    raw = _parse_yaml(_read_scenario_text(path, source), source)
    if raw is None:
        raw = {}
    if isinstance(raw, dict):
        # Drake's loader drops the document's private keys (anchors and
        # templates live there); so do we, before checking the rest.
        raw = {key: value for key, value in raw.items() if not str(key).startswith("_")}
    return _config_from_data(raw, source)


def load_yaml_data(path: Path, source: str):
    """The YAML data of a file read as a scenario file is (UTF-8, size,
    nesting and alias caps, no duplicate keys, YAML 1.2 numbers), for other
    files of ours (a study's) that follow the same rules."""
    return _parse_yaml(_read_scenario_text(Path(path), source), source)


def _config_from_data(raw, source: str) -> SarosConfig:
    """The validated SarosConfig of a scenario's YAML data (a file's or one
    with overrides), its types checked field by field first."""
    _check_types(raw, SarosConfig, "", source)
    try:
        # The checked data, dumped: what yaml_load_typed reads is exactly
        # what was checked (its own YAML 1.1 loader would read 1e3 as text).
        config = yaml_load_typed(
            data=yaml.safe_dump(raw), schema=SarosConfig, defaults=SarosConfig()
        )
    except (RuntimeError, ValueError, TypeError, SystemExit) as error:
        raise ConfigError(f"{source}: {error}") from None
    validate_config(config, source=source)
    return config


def config_data(config: SarosConfig) -> dict:
    """``config`` as plain YAML data: sections and list items as dicts in
    field order, tuples and 1-D arrays as lists, numpy scalars as Python
    numbers; what a scenario file with every key set would hold."""
    instance_of(config, SarosConfig, "config")
    return _plain(config)


def _plain(value):
    if dataclasses.is_dataclass(value):
        return {item.name: _plain(getattr(value, item.name)) for item in dataclasses.fields(value)}
    if type(value) in DRAKE_SECTIONS:
        return {name: _plain(getattr(value, name)) for name in section_fields(type(value))}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


#: One step of an override's path: a key, then list indices (``criteria[0]``).
_PATH_STEP = re.compile(r"(?P<key>[A-Za-z_][A-Za-z0-9_]*)(?P<indices>(?:\[[0-9]+\])*)")


def apply_overrides(
    config: SarosConfig, overrides: list[str], source: str = "--set"
) -> SarosConfig:
    """A validated copy of ``config`` with each ``"PATH=VALUE"`` of
    ``overrides`` applied in order; ``config`` is not changed.

    PATH is a field's dotted path, a list item named by its index
    (``scenario.criteria[0].threshold``). VALUE is YAML flow, read as a
    scenario file's values are: ``true``, ``0.1``, ``[1, 2, 3]``, ``"text"``;
    a mapping given to a section sets the keys it names, as that many
    overrides would. The result is checked as a scenario file is, once all
    are applied (so limits that must move together can).

    Raises:
        ConfigError: naming ``source`` and the path: a text that is not
            PATH=VALUE, an unknown key (with the known keys at that level),
            an index out of range, bad YAML, or what a scenario file with
            that value would be refused for.
        ArgumentTypeError: when ``config`` is not a SarosConfig or an
            override not a string.
    """
    validate_config(config)
    instance_of(source, str, "source")
    data = config_data(config)
    for override in overrides:
        instance_of(override, str, "override")
        path, equals, text = override.partition("=")
        path = path.strip()
        if not equals or not path:
            raise ConfigError(
                f"{source} {short_repr(override)}: expected PATH=VALUE, for example "
                "attitude_control.kp=[50,50,50]"
            )
        _set_path(data, path, _parse_yaml(text, f"{source} {path}"), source)
    return _config_from_data(data, source)


def _set_path(data: dict, path: str, value, source: str) -> None:
    """Puts ``value`` at ``path`` of the scenario data ``data``, naming what
    does not exist; a mapping for a section sets its keys one by one."""
    node, schema, where = data, SarosConfig, ""
    parent, slot = None, None
    for step in path.split("."):
        match = _PATH_STEP.fullmatch(step)
        if match is None:
            raise ConfigError(
                f"{source} {short_repr(path)}: not a dotted path of keys (such as "
                "joint_trajectory.max_velocity or scenario.criteria[0].threshold)"
            )
        if typing.get_origin(schema) is list:
            raise ConfigError(
                f"{source} {path}: {where} is a list: name an item by its index, {where}[0]"
            )
        hints = section_fields(schema)
        if hints is None:
            raise ConfigError(f"{source} {path}: {where} is a value, not a section with keys")
        key = match["key"]
        moved = MOVED_KEYS.get(f"{where}.{key}" if where else key)
        if moved is not None:
            raise ConfigError(f"{source} {path}: {where}.{key} is now {moved}")
        if key not in hints:
            _refuse_drake_field(schema, key, where and f"{where}.{key}" or key, f"{source} {path}")
            close = difflib.get_close_matches(key, hints, n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise ConfigError(
                f"{source} {path}: {where or 'a scenario'} has no key {key} "
                f"({hint}known keys: {', '.join(hints)})"
            )
        where = f"{where}.{key}" if where else key
        parent, slot, node, schema = node, key, node[key], hints[key]
        for index in map(int, re.findall(r"[0-9]+", match["indices"])):
            schema = _optional_inner(schema) or schema
            if typing.get_origin(schema) is not list or node is None:
                raise ConfigError(f"{source} {path}: {where} is {short_repr(node)}, not a list")
            if index >= len(node):
                raise ConfigError(
                    f"{source} {path}: {where} has {len(node)} items, so no [{index}]"
                )
            where = f"{where}[{index}]"
            parent, slot, node, schema = node, index, node[index], typing.get_args(schema)[0]
    if section_fields(schema) is not None and isinstance(value, dict) and isinstance(node, dict):
        for key, item in value.items():
            _set_path(data, f"{path}.{key}", item, source)
        return
    parent[slot] = value


def _read_scenario_text(path: Path, source: str) -> str:
    """The text of the scenario file at ``path``, or ConfigError saying why
    it cannot be one; its size is checked before anything is read."""
    try:
        status = path.stat()
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such scenario file") from None
    except OSError as error:
        raise ConfigError(f"{source}: cannot read it ({error.strerror})") from None
    if stat.S_ISDIR(status.st_mode):
        raise ConfigError(f"{source}: is a directory, not a scenario file")
    if not stat.S_ISREG(status.st_mode):
        # A FIFO or a device would block or never end.
        raise ConfigError(f"{source}: not a regular file (a scenario is a YAML file)")
    too_large = f"larger than a scenario file may be ({MAX_FILE_BYTES // 2**20} MB)"
    if status.st_size > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {status.st_size / 2**20:.1f} MB, {too_large}")
    try:
        with open(path, "rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)  # it may have grown since
    except OSError as error:
        raise ConfigError(f"{source}: cannot read it ({error.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {too_large}")
    save_as = "save it as UTF-8"
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise ConfigError(
            f"{source}: not UTF-8 text but UTF-16 (it starts with a byte-order mark); {save_as}"
        )
    if b"\0" in data:
        line = data.count(b"\n", 0, data.index(b"\0")) + 1
        raise ConfigError(
            f"{source}: not UTF-8 text: a NUL byte at line {line} (UTF-16 or binary?); {save_as}"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise ConfigError(
            f"{source}: not UTF-8 text: byte 0x{data[error.start]:02x} at line {line} "
            f"(Latin-1 or Windows-1252?); {save_as}"
        ) from None


class _Refused(yaml.YAMLError):
    """What YAML allows but a scenario file may not do; the message says
    what and where."""


class _ScenarioLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader as scenario files need it: YAML 1.2 floats (the
    resolver below), duplicate keys refused, nesting and alias expansion
    bounded while composing, before recursion or expansion can grow."""

    def __init__(self, text: str):
        super().__init__(text)
        self._depth = 0
        # Nodes composed so far, an alias counting as a copy of what it
        # names, and each composed node's own count so.
        self._nodes = 0
        self._sizes: dict[int, int] = {}

    def compose_node(self, parent, index):
        event = self.peek_event()
        line = event.start_mark.line + 1
        self._depth += 1
        if self._depth > MAX_NESTING:
            raise _Refused(f"nests deeper than {MAX_NESTING} levels at line {line}")
        before = self._nodes
        node = super().compose_node(parent, index)
        self._depth -= 1
        if isinstance(event, yaml.AliasEvent):
            size = self._sizes.get(id(node))
            if size is None:
                raise _Refused(
                    f"alias *{one_line(event.anchor, 40)} at line {line} is inside the "
                    "node it names (a recursive alias)"
                )
            self._nodes += size
        else:
            self._nodes += 1
            self._sizes[id(node)] = self._nodes - before
        if self._nodes > MAX_NODES:
            raise _Refused(
                f"expands to more than {MAX_NODES} YAML nodes by line {line} (an alias "
                "counts as a copy of what it names)"
            )
        return node

    def compose_mapping_node(self, anchor):
        node = super().compose_mapping_node(anchor)
        # Checked on the keys as written, before merge keys (<<) bring in
        # entries that the mapping's own may override.
        first_marks = {}
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
                continue
            mark = key.start_mark
            first = first_marks.setdefault((key.tag, key.value), mark)
            if first is not mark:
                # Columns too when both are on one line (a flow mapping).
                if first.line == mark.line:
                    at = f"line {mark.line + 1}, column {mark.column + 1}"
                    before = f"column {first.column + 1}"
                else:
                    at, before = f"line {mark.line + 1}", f"line {first.line + 1}"
                raise _Refused(f"duplicate key {short_repr(key.value)} at {at} (first at {before})")
        return node


# YAML 1.2's floats (1e3, 1.0e3, -.5) besides YAML 1.1's (1.0e+3, which
# PyYAML alone knows): a user who types a number gets one.
_FLOAT_TAG = "tag:yaml.org,2002:float"
_ScenarioLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_ScenarioLoader.add_implicit_resolver(
    _FLOAT_TAG,
    re.compile(
        r"""^(?:[-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
        |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.VERBOSE,
    ),
    list("-+0123456789."),
)


class _ScenarioDumper(yaml.SafeDumper):
    """Writes YAML that _ScenarioLoader reads back unchanged: a string that
    it would read as a number (1e3, text to YAML 1.1) is quoted."""


_ScenarioDumper.yaml_implicit_resolvers = _ScenarioLoader.yaml_implicit_resolvers


def yaml_flow(value) -> str:
    """Plain YAML data (see :func:`config_data`) as one line of YAML flow
    that a scenario file reads back as ``value``."""
    # Escaped in double quotes, a string with a line break stays on one line.
    escaped = isinstance(value, str) and not value.isprintable()
    text = yaml.dump(
        value,
        Dumper=_ScenarioDumper,
        default_style='"' if escaped else None,
        default_flow_style=True,
        width=math.inf,
        allow_unicode=True,
        sort_keys=False,
    )
    # A scalar document ends with an explicit end marker.
    return text.removesuffix("...\n").strip()


def _parse_yaml(text: str, source: str):
    """The YAML data of a scenario file's text, or ConfigError naming the
    problem and its line."""
    loader = _ScenarioLoader(text)
    try:
        return loader.get_single_data()
    except _Refused as error:
        raise ConfigError(f"{source}: {error}") from None
    except yaml.MarkedYAMLError as error:
        # PyYAML's own message quotes the line and marks the column on the
        # next: one line here, the place said in words.
        problem = ", ".join(part for part in (error.context, error.problem) if part)
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{source}: not valid YAML: {problem}{where}") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{source}: not valid YAML: {error}") from None
    finally:
        loader.dispose()


def _check_leaf(value, schema, where: str, source: str):
    """Raises ConfigError unless ``value`` is of the leaf type ``schema``,
    by the same rules for YAML data and configs built in code: numpy
    scalars are numbers, bools are not, numbers are finite."""
    if schema is float:
        try:
            finite_number(value, f"{source}: {where}")
        except ValueError as error:  # ArgumentTypeError is one too
            raise ConfigError(str(error)) from None
        return
    if schema is int:
        problem = "must be an integer"
        wrong = isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral)
    elif schema is bool:
        problem = "must be true or false"
        wrong = not isinstance(value, bool | np.bool_)
    elif schema is str:
        problem = "must be a string"
        wrong = not isinstance(value, str)
    else:
        return
    if wrong:
        raise ConfigError(f"{source}: {where} {problem}, got {short_repr(value)}")


def _optional_inner(schema):
    """``X`` for an annotation ``X | None``, else None."""
    if typing.get_origin(schema) in (typing.Union, types.UnionType):
        (inner,) = [argument for argument in typing.get_args(schema) if argument is not type(None)]
        return inner
    return None


def _check_types(raw, schema, where: str, source: str):
    """Names the first field whose YAML value has the wrong type, and
    writes each angle field given in degrees into ``raw`` in rad.

    yaml_load_typed rejects such values too, but without naming the field.
    """
    label = where or "the document"
    hints = section_fields(schema)
    if hints is not None:
        if not isinstance(raw, dict):
            raise ConfigError(f"{source}: {label} must be a mapping, got {short_repr(raw)}")
        angles = angle_fields(schema)
        for key, value in raw.items():
            path = f"{where}.{key}" if where else str(key)
            if path in MOVED_KEYS:
                raise ConfigError(f"{source}: {path} is now {MOVED_KEYS[path]}")
            if key not in hints:
                _refuse_drake_field(schema, key, path, source)
                close = difflib.get_close_matches(str(key), hints, n=1)
                hint = f"did you mean {close[0]}?" if close else f"known keys: {', '.join(hints)}"
                raise ConfigError(
                    f"{source}: unknown key {f'{where}.' if where else ''}"
                    f"{one_line(str(key), 60)} "
                    f"({hint})"
                )
            if key in angles:
                value = raw[key] = _angle_list(value, path, source)
            _check_types(value, hints[key], path, source)
        return
    inner = _optional_inner(schema)
    if inner is not None:
        if raw is not None:
            _check_types(raw, inner, where, source)
    elif typing.get_origin(schema) is list:
        if not isinstance(raw, list):
            raise ConfigError(f"{source}: {label} must be a list, got {short_repr(raw)}")
        for index, item in enumerate(raw):
            _check_types(item, typing.get_args(schema)[0], f"{where}[{index}]", source)
    else:
        _check_leaf(raw, schema, label, source)


def _walk(value, schema, where: str, source: str):
    """Checks a config object against its declared types and every number
    for finiteness: a config built in code gets the checks a file's YAML
    gets from _check_types (a tuple or a 1-D array may stand for a list)."""
    hints = section_fields(schema)
    if hints is not None:
        if not isinstance(value, schema):
            raise ConfigError(
                f"{source}: {where} must be a {schema.__name__}, got {short_repr(value)}"
            )
        for name, hint in hints.items():
            path = f"{where}.{name}" if where else name
            _walk(getattr(value, name), hint, path, source)
        return
    inner = _optional_inner(schema)
    if inner is not None:
        if value is not None:
            _walk(value, inner, where, source)
    elif typing.get_origin(schema) is list:
        if not (
            isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim == 1)
        ):
            raise ConfigError(f"{source}: {where} must be a list, got {short_repr(value)}")
        for index, item in enumerate(value):
            _walk(item, typing.get_args(schema)[0], f"{where}[{index}]", source)
    else:
        _check_leaf(value, schema, where, source)


def _sized(
    values,
    size: int,
    where: str,
    source: str,
    *,
    positive: bool = False,
    non_negative: bool = False,
):
    if len(values) != size:
        raise ConfigError(
            f"{source}: {where} needs {size} values, got {len(values)}: {short_repr(values)}"
        )
    for index, value in enumerate(values):
        if positive and value <= 0.0:
            raise ConfigError(f"{source}: {where}[{index}] must be > 0, got {value!r}")
        if non_negative and value < 0.0:
            raise ConfigError(f"{source}: {where}[{index}] must be >= 0, got {value!r}")


def _below(lows, highs, where: str, low_name: str, high_name: str, source: str):
    """Each entry of ``lows`` strictly below the same entry of ``highs``."""
    for index, (low, high) in enumerate(zip(lows, highs, strict=True)):
        if not low < high:
            raise ConfigError(
                f"{source}: {where}.{low_name}[{index}] = {low!r} must be below "
                f"{high_name}[{index}] = {high!r}"
            )


def _period(value: float, where: str, source: str) -> None:
    """A period or step (s) that keeps a run's step count finite: at least
    MIN_PERIOD. (One longer than the run is harmless: a run shortened with
    ``--duration`` still samples at t = 0.)"""
    if not value > 0.0:
        raise ConfigError(f"{source}: {where} must be > 0 s, got {value!r}")
    if value < MIN_PERIOD:
        raise ConfigError(
            f"{source}: {where} = {value!r} s is below {MIN_PERIOD:g} s: a run may take at "
            f"most {1.0 / MIN_PERIOD:.0f} steps per simulated second"
        )


def validate_config(config: SarosConfig, source: str = "config") -> SarosConfig:
    """Checks ``config`` for everything a run cannot survive; returns it.

    Raises:
        ConfigError: naming ``source``, the field and the value.
        ArgumentTypeError: when ``config`` is not a SarosConfig or ``source``
            not a string.
    """
    instance_of(config, SarosConfig, "config")
    instance_of(source, str, "source")
    _walk(config, SarosConfig, "", source)
    scenario = config.scenario
    # First: the log's size is judged against the run's length.
    if scenario.duration <= 0.0:
        raise ConfigError(f"{source}: scenario.duration must be > 0 s, got {scenario.duration!r}")
    duration = scenario.duration

    _validate_simulator(config.simulator, source)
    plant = config.plant
    if plant.time_step < 0.0:
        raise ConfigError(f"{source}: plant.time_step must be >= 0 s, got {plant.time_step!r}")
    if plant.time_step > 0.0:
        _period(plant.time_step, "plant.time_step", source)
    _period(config.visualization.publish_period, "visualization.publish_period", source)

    attitude = config.attitude_control
    _period(attitude.period, "attitude_control.period", source)
    for name in ("kp", "ki", "kd"):
        _sized(getattr(attitude, name), 3, f"attitude_control.{name}", source, non_negative=True)
    _sized(attitude.torque_limit, 3, "attitude_control.torque_limit", source, positive=True)
    for name in ("integral_limit", "integral_band"):
        _sized(getattr(attitude, name), 3, f"attitude_control.{name}", source, non_negative=True)
    if attitude.feedforward_sampling not in FEEDFORWARD_SAMPLINGS:
        raise ConfigError(
            f"{source}: attitude_control.feedforward_sampling = "
            f"{short_repr(attitude.feedforward_sampling)} is not one of "
            f"{list(FEEDFORWARD_SAMPLINGS)}"
        )
    if not 0.0 < attitude.feedforward_torque_budget <= 1.0:
        raise ConfigError(
            f"{source}: attitude_control.feedforward_torque_budget must be in (0, 1], "
            f"got {attitude.feedforward_torque_budget!r}"
        )
    if not -1.0 < attitude.feedforward_model_error <= 1.0:
        raise ConfigError(
            f"{source}: attitude_control.feedforward_model_error must be in (-1, 1], "
            f"got {attitude.feedforward_model_error!r}"
        )

    trajectory = config.joint_trajectory
    _period(trajectory.period, "joint_trajectory.period", source)
    for name in ("max_velocity", "max_acceleration", "max_jerk"):
        _sized(getattr(trajectory, name), 3, f"joint_trajectory.{name}", source, positive=True)
    _sized(trajectory.min_position, 3, "joint_trajectory.min_position", source)
    _sized(trajectory.max_position, 3, "joint_trajectory.max_position", source)
    _below(
        trajectory.min_position,
        trajectory.max_position,
        "joint_trajectory",
        "min_position",
        "max_position",
        source,
    )

    servo = config.joint_servo
    for name in ("kp", "ki", "kd"):
        _sized(getattr(servo, name), 3, f"joint_servo.{name}", source, non_negative=True)
    _sized(servo.torque_limit, 3, "joint_servo.torque_limit", source, positive=True)

    initial = config.initial_state
    for name in ("attitude", "position_W", "angular_velocity_S", "velocity_W", "joint_positions"):
        _sized(getattr(initial, name), 3, f"initial_state.{name}", source)
    for index, (value, low, high) in enumerate(
        zip(initial.joint_positions, trajectory.min_position, trajectory.max_position, strict=True)
    ):
        if not low <= value <= high:
            raise ConfigError(
                f"{source}: initial_state.joint_positions[{index}] = {value!r} is outside "
                f"the joint limits [{low!r}, {high!r}]"
            )
    _sized(config.target.position_W, 3, "target.position_W", source)
    _sized(config.target.attitude, 3, "target.attitude", source)

    _validate_hil(config.hil, source)

    _period(scenario.log_period, "scenario.log_period", source)
    if scenario.log_period > duration:
        # The log's first two rows (t = 0 and one period) are what every
        # figure and rate needs.
        raise ConfigError(
            f"{source}: scenario.duration = {duration!r} s is shorter than one "
            f"scenario.log_period ({scenario.log_period!r} s): the log needs two samples"
        )
    rows = duration / scenario.log_period
    if rows > MAX_LOG_ROWS:
        raise ConfigError(
            f"{source}: scenario.log_period = {scenario.log_period!r} s over scenario.duration "
            f"= {duration!r} s makes {rows:.3g} log rows, more than the {MAX_LOG_ROWS:g} a run "
            "keeps in memory: raise the period or shorten the run"
        )
    previous = -math.inf
    for index, event in enumerate(scenario.events):
        where = f"scenario.events[{index}]"
        if not 0.0 <= event.time <= scenario.duration:
            raise ConfigError(
                f"{source}: {where}.time = {event.time!r} is outside the run "
                f"[0, {scenario.duration!r}] s"
            )
        if event.time < previous:
            raise ConfigError(
                f"{source}: {where}.time = {event.time!r} is before the previous event "
                f"({previous!r} s); events must be in time order"
            )
        previous = event.time
        if event.attitude_command is not None:
            _sized(event.attitude_command, 3, f"{where}.attitude_command", source)
        if event.target_position_W is not None:
            _sized(event.target_position_W, 3, f"{where}.target_position_W", source)
    for index, criterion in enumerate(scenario.criteria):
        where = f"scenario.criteria[{index}]"
        if not criterion.name:
            raise ConfigError(f"{source}: {where}.name is empty")
        if criterion.metric not in METRICS:
            raise ConfigError(
                f"{source}: {where}.metric = {short_repr(criterion.metric)} is not one of "
                f"{list(METRICS)}"
            )
        if criterion.metric == "overshoot" and not criterion.reference:
            raise ConfigError(
                f"{source}: {where}.metric = 'overshoot' needs a reference signal "
                f"({where}.reference is {criterion.reference!r})"
            )
        if criterion.comparison not in ("<=", ">="):
            raise ConfigError(
                f"{source}: {where}.comparison = {short_repr(criterion.comparison)} must be "
                "'<=' or '>='"
            )
        for component, value in enumerate(criterion.components):
            if value < 0:
                raise ConfigError(
                    f"{source}: {where}.components[{component}] = {value!r} must be >= 0"
                )
        if not 0.0 <= criterion.start <= scenario.duration:
            raise ConfigError(
                f"{source}: {where}.start = {criterion.start!r} is outside the run "
                f"[0, {scenario.duration!r}] s"
            )
        if criterion.end is not None and not criterion.end <= scenario.duration:
            raise ConfigError(
                f"{source}: {where}.end = {criterion.end!r} is after the run's end "
                f"({scenario.duration!r} s)"
            )
        if criterion.end is not None and criterion.end < criterion.start:
            raise ConfigError(
                f"{source}: {where}.end = {criterion.end!r} is before start = {criterion.start!r}"
            )
    return config


def _validate_simulator(simulator: SimulatorConfig, source: str) -> None:
    if simulator.integration_scheme not in INTEGRATION_SCHEMES:
        raise ConfigError(
            f"{source}: simulator.integration_scheme = {short_repr(simulator.integration_scheme)}"
            f" is not one of Drake's: {', '.join(INTEGRATION_SCHEMES)}"
        )
    _period(simulator.max_step_size, "simulator.max_step_size", source)
    # Below 1e-12 the error control asks for steps near rounding (0.5 s of
    # test1 took 2.3-9.6 s at 1e-308): a run that never ends, not a finer one.
    if not MIN_ACCURACY <= simulator.accuracy < 1.0:
        raise ConfigError(
            f"{source}: simulator.accuracy must be in [{MIN_ACCURACY:g}, 1), "
            f"got {simulator.accuracy!r}"
        )
    if not simulator.target_realtime_rate >= 0.0:
        raise ConfigError(
            f"{source}: simulator.target_realtime_rate must be >= 0, "
            f"got {simulator.target_realtime_rate!r}"
        )
    if simulator.start_time != 0.0:
        raise ConfigError(
            f"{source}: simulator.start_time must be 0 s (a scenario's times start at 0), "
            f"got {simulator.start_time!r}"
        )


def parse_address(text: str, where: str, *, port_required: bool = True) -> tuple[str, int | None]:
    """ "HOST:PORT" (or "HOST" when the port is optional) as (host, port).

    Raises:
        ConfigError: naming ``where`` and the text.
    """
    host, colon, port_text = text.rpartition(":")
    if not colon:
        host, port_text = text, ""
    if not host:
        raise ConfigError(f"{where} = {text!r} must be HOST:PORT")
    if not port_text:
        if port_required:
            raise ConfigError(f"{where} = {text!r} must be HOST:PORT")
        return host, None
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"{where} = {text!r}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise ConfigError(f"{where} = {text!r}: port {port} is outside 0..65535")
    return host, port


def _validate_hil(hil: HilConfig, source: str) -> None:
    if not hil.rate > 0.0:
        raise ConfigError(f"{source}: hil.rate must be > 0 Hz, got {hil.rate!r}")
    parse_address(hil.epos_address, f"{source}: hil.epos_address")
    if hil.listen_address:
        parse_address(hil.listen_address, f"{source}: hil.listen_address")
    if hil.peer:
        parse_address(hil.peer, f"{source}: hil.peer", port_required=False)
    if not hil.interface or ":" in hil.interface:
        raise ConfigError(f"{source}: hil.interface = {hil.interface!r} must be a HOST (no port)")
    for name in (
        "p_FW",
        "attitude_FW",
        "workspace_min_F",
        "workspace_max_F",
        "target_workspace_min_F",
        "target_workspace_max_F",
    ):
        _sized(getattr(hil, name), 3, f"hil.{name}", source)
    for low, high in (
        ("workspace_min_F", "workspace_max_F"),
        ("target_workspace_min_F", "target_workspace_max_F"),
    ):
        _below(getattr(hil, low), getattr(hil, high), "hil", low, high, source)
    for name in (
        "max_speed",
        "max_acceleration",
        "max_angular_speed",
        "stale_timeout",
        "lateness_limit",
        "first_target_timeout",
        "target_max_speed",
    ):
        if not getattr(hil, name) > 0.0:
            raise ConfigError(f"{source}: hil.{name} must be > 0, got {getattr(hil, name)!r}")
    if hil.target_source not in ("facility", "input"):
        raise ConfigError(
            f"{source}: hil.target_source = {hil.target_source!r} must be 'facility' or 'input'"
        )
    if hil.miss_policy not in ("warn", "abort"):
        raise ConfigError(
            f"{source}: hil.miss_policy = {hil.miss_policy!r} must be 'warn' or 'abort'"
        )
    if hil.abort_after_misses < 1:
        raise ConfigError(
            f"{source}: hil.abort_after_misses must be >= 1, got {hil.abort_after_misses!r}"
        )
    if hil.sender not in ("process", "inline"):
        raise ConfigError(f"{source}: hil.sender = {hil.sender!r} must be 'process' or 'inline'")
    if isinstance(hil.compute_ahead, bool) or hil.compute_ahead not in range(5):
        raise ConfigError(
            f"{source}: hil.compute_ahead must be a whole number 0..4, got {hil.compute_ahead!r}"
        )
