"""Validation of a config: everything a run cannot survive (sizes, signs,
limits, periods, the integrator, the HIL link's addresses), refused with a
ConfigError naming the source, the field and the value.
"""

import math

from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from saros_drake.config.tree import (
    FEEDFORWARD_SAMPLINGS,
    METRICS,
    ConfigError,
    HilConfig,
    SarosConfig,
)
from saros_drake.config.typecheck import check_object_types
from saros_drake.kinematics import instance_of, short_repr

#: The finest ``simulator.accuracy`` (relative): finer is rounding.
MIN_ACCURACY = 1e-12
#: Shortest period or step (s) a config may ask for: at most 1e5 steps per
#: simulated second, so that no legal value makes a run that never ends.
MIN_PERIOD = 1e-5
#: Most rows a run's log may have (8.7 h at the default 1/8 s): the log is
#: kept in memory, 131 numbers a row (260 MB at this cap), and the signals
#: derived from it after the run have as many rows.
MAX_LOG_ROWS = 250_000
#: Drake's integration schemes, the values of ``simulator.integration_scheme``.
INTEGRATION_SCHEMES = tuple(GetIntegrationSchemes())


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
    check_object_types(config, SarosConfig, "", source)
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
