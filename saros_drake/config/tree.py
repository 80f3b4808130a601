"""The configuration tree of a SAROS run: its sections as dataclasses, with
their defaults, units and the values some fields may take.

Every field carries its unit. Lists are per axis (x, y, z of S) or per joint
(joint1, joint2, joint3). Builders read a config and never write into it.

The integrator, the plant and the live view are Drake's own config structs
(``simulator``: SimulatorConfig, ``plant``: MultibodyPlantConfig,
``visualization``: VisualizationConfig), as Drake's ``examples/hardware_sim``
holds them; a file sets the keys listed in :data:`DRAKE_SECTIONS`. An angle
field (:func:`angle_fields`) reads a list in rad or the same list in degrees
as ``{deg: [10, -5, 15]}``. A config as plain YAML data: :func:`config_data`.

Periods are chosen exact in binary (1/8 s rather than 0.1 s) so that the
event schedules of the controllers and the logger never drift apart.
"""

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from saros_drake.kinematics import instance_of, one_line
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
    #: moment the robot is switched on. With it, a move keeps its goal
    #: while the goal drifts (the satellite turning under the arm's
    #: reaction) by less than 0.5 mrad on every joint, else replans; once the
    #: arm rests, the drift reaches it through a smooth low-pass
    #: (BUILD_NOTES.md).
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


def refuse_drake_field(schema, key, path: str, source: str) -> None:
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
    #: The logged signal judged (one of saros_drake.signals.LOG_SIGNALS).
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


#: Values of ``AttitudeControlConfig.feedforward_sampling``.
FEEDFORWARD_SAMPLINGS = ("impulse", "start")

#: What each ``Criterion.metric`` measures over the window's samples x(t)
#: (the signal less its reference, if set) of the chosen components.
METRIC_MEANINGS = {name: metric.meaning for name, metric in _METRIC_TABLE.items()}
#: The values of ``Criterion.metric``.
METRICS = tuple(METRIC_MEANINGS)


def config_data(config: SarosConfig) -> dict:
    """``config`` as plain YAML data: sections and list items as dicts in
    field order, tuples and 1-D arrays as lists, numpy scalars as Python
    numbers; what a scenario file with every key set would hold."""
    instance_of(config, SarosConfig, "config")
    return plain_data(config)


def plain_data(value):
    """A config, one of its sections or any value in one as plain YAML data
    (what :func:`config_data` says): sections as dicts in field order (a
    Drake struct's scenario keys only), tuples and 1-D arrays as lists, numpy
    scalars as Python numbers; anything else as it is."""
    if dataclasses.is_dataclass(value):
        return {
            item.name: plain_data(getattr(value, item.name)) for item in dataclasses.fields(value)
        }
    if type(value) in DRAKE_SECTIONS:
        return {name: plain_data(getattr(value, name)) for name in section_fields(type(value))}
    if isinstance(value, list | tuple | np.ndarray):
        return [plain_data(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
