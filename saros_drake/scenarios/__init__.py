"""The shipped scenarios (the report's Test Plan 2.0 and Simulations 1-5),
``run_scenario`` and the pass criteria."""

import copy
import datetime
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink

from saros_drake.config import ConfigError, SarosConfig, load_config, validate_config
from saros_drake.diagram import OUTPUT_NAMES, Saros, add_saros, simulator_config
from saros_drake.kinematics import (
    ArmGeometry,
    closest_reachable_point,
    p_SA,
    rotation_from_attitude_angles,
    target_in_arm_frame_unchecked,
)
from saros_drake.model import make_chaser_plant
from saros_drake.systems.monitors import MONITOR_DERIVED_SIGNALS
from saros_drake.systems.sequencer import COMMANDS, ScenarioSequencer

SCENARIO_DIR = Path(__file__).resolve().parent
# Simulated seconds between progress reports, and between the polls of
# ``stop``: a signal handler only sets a flag, the run stops here.
_PROGRESS_STEP = 1.0
# Simulated times this close count as the same (a criterion's window end,
# the run's end): the HIL loop reaches the end as k * period.
_TIME_TOLERANCE = 1e-9

#: Why a run ended before its scenario's end (``ScenarioResult.stopped``):
#: its ``stop`` asked (``saros``: SIGINT, SIGTERM) ...
INTERRUPTED = "INTERRUPTED"
#: ... its drive ended it by its own policy (``saros hil``: deadline misses) ...
ABORTED = "ABORTED"
#: ... or the simulation raised.
ERROR = "ERROR"

#: Logged diagram outputs: every exported vector output.
LOGGED_OUTPUTS = tuple(name for name in OUTPUT_NAMES if name != "chaser_pose")
#: The logger's column block with the monitor's inputs record (not a signal).
MONITOR_RECORD = "monitor inputs record"
SEQUENCER_OUTPUTS = {
    "satellite_control_on": "satellite_control_enable",
    "attitude_command": "attitude_command",
    "robot_on": "robot_enable",
    "target_position_W": "target_position_W",
}


#: ruckig's reference against its own limits: signal -> the limit's name.
RUCKIG_LIMIT_RATIOS = {
    "ruckig_velocity_limit_ratio": "velocity",
    "ruckig_acceleration_limit_ratio": "acceleration",
    "ruckig_jerk_limit_ratio": "jerk",
}
#: The checks every run makes of its own physics (see :func:`physics_checks`).
PHYSICS_CHECKS = ("momentum_balance_residual", "com_drift", "robot_torque_consistency")
#: Signals computed from the others after the run.
DERIVED_SIGNALS = (
    "joint_velocity_limit_ratio",
    "joint_acceleration_limit_ratio",
    *RUCKIG_LIMIT_RATIOS,
    "joint_position_error",
    "joint_velocity_error",
    "reach_error",
    "angular_momentum_W",
    "actuator_impulse_W",
    *PHYSICS_CHECKS,
)
#: Below this momentum (N·m·s: the bare satellite turning at 3 mrad/s) a run
#: hardly moves, and the momentum balance is judged as an absolute residual
#: in units of it: test3 holds still with 7e-6 N·m·s of integration noise in
#: its bodies, of which 8e-9 N·m·s is unbalanced.
MOMENTUM_FLOOR = 1.0
#: Every signal of a run's log, the names criteria may use.
LOG_SIGNALS = ("time", *LOGGED_OUTPUTS, *SEQUENCER_OUTPUTS, *DERIVED_SIGNALS)


def check_criteria_signals(config: SarosConfig) -> None:
    """Every criterion's signal and reference are logged signals and its
    components exist in them, before the run (not after it)."""
    # The log's documented columns give each signal's width (until one
    # signal registry holds both).
    from saros_drake.outputs.log_files import LOG_COLUMNS

    for index, criterion in enumerate(config.scenario.criteria):
        for field_name in ("signal", "reference"):
            name = getattr(criterion, field_name)
            if (name or field_name == "signal") and name not in LOG_SIGNALS:
                raise ConfigError(
                    f"scenario {config.scenario.name!r}: scenario.criteria[{index}]."
                    f"{field_name} = {name!r} is not a logged signal (one of "
                    f"{', '.join(LOG_SIGNALS)})"
                )
            if not name:
                continue
            width = len(LOG_COLUMNS[name])
            for position, component in enumerate(criterion.components):
                if not 0 <= component < width:
                    raise ConfigError(
                        f"scenario {config.scenario.name!r}: scenario.criteria[{index}]."
                        f"components[{position}] = {component!r} is not a component of "
                        f"{field_name} {name!r} (it has {width}: 0..{width - 1})"
                    )


def check_compare_with(config: SarosConfig) -> None:
    """Raises ConfigError, naming the field, if the scenario ``config`` is
    compared with cannot be resolved (before the run, not after it)."""
    other = config.scenario.compare_with
    if other:
        try:
            resolve_scenario(other)
        except ConfigError as error:
            raise ConfigError(
                f"scenario {config.scenario.name!r}: scenario.compare_with: {error}"
            ) from None


def checked_config(
    scenario: "str | Path | SarosConfig", duration: float | None = None
) -> SarosConfig:
    """Everything :func:`run_scenario` checks before any simulated time
    passes: ``scenario`` resolved, shortened to ``duration`` (s) if given and
    validated as shortened, its criteria's signals and its ``compare_with``.

    Raises:
        ConfigError: naming the field.
    """
    config = resolve_scenario(scenario)
    if duration is not None:
        config = resolve_scenario(shortened(config, duration))
    check_criteria_signals(config)
    check_compare_with(config)
    return config


def list_scenarios() -> list[str]:
    """The names of the shipped scenarios, in test-plan order."""
    names = [path.stem for path in SCENARIO_DIR.glob("*.yaml")]
    return sorted(names, key=lambda name: (not name.startswith("test"), name))


def resolve_scenario(scenario: "str | Path | SarosConfig") -> SarosConfig:
    """A shipped name, a YAML path or a config object, as a validated copy.

    Raises:
        ConfigError: for an unknown name or a bad file, naming it.
    """
    if isinstance(scenario, SarosConfig):
        return validate_config(
            copy.deepcopy(scenario), source=f"scenario {scenario.scenario.name!r}"
        )
    text = str(scenario)
    shipped = SCENARIO_DIR / f"{text}.yaml"
    if shipped.is_file():
        return load_config(shipped)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return load_config(path)
    raise ConfigError(
        f"unknown scenario {text!r}: not a shipped scenario ({', '.join(list_scenarios())}) "
        "and not a YAML file"
    )


@dataclass(frozen=True)
class CriterionResult:
    """A criterion with what was measured."""

    name: str
    description: str
    signal: str
    metric: str
    comparison: str
    threshold: float
    measured: float
    passed: bool
    #: False when the run stopped before the criterion's window ended: then
    #: nothing is measured (NaN) and it does not pass, nor does it fail.
    evaluated: bool = True


@dataclass
class ScenarioResult:
    """What a run produced.

    Attributes:
        config: the validated configuration that ran.
        log: signal name -> array; ``time`` is (N,), every other signal
            (N, size) with one row per log sample.
        criteria: each criterion with its measured value.
        passed: whether every criterion passed.
        switch_times: the times (s) at which a command changed.
        wall_time: seconds the simulation and the assembly of its log took.
        started_at, finished_at: local wall-clock time of the run's start
            and end (for the test protocol).
        sim_time: the simulated time the run reached (s): the scenario's
            duration unless it stopped early.
        stopped: why it stopped before the scenario's end: INTERRUPTED,
            ABORTED or ERROR; empty when it ran to the end. Criteria whose
            window it did not reach are then not evaluated.
        error: what went wrong, for the protocol: why it stopped early, or
            (a run that reached its end) what its drive reported, such as
            ``saros hil``'s open loop; ``passed`` is then False.
    """

    config: SarosConfig
    log: dict[str, np.ndarray]
    criteria: list[CriterionResult]
    passed: bool
    switch_times: np.ndarray
    wall_time: float
    started_at: datetime.datetime
    finished_at: datetime.datetime
    sim_time: float
    stopped: str = ""
    error: str = ""
    #: The attitude torque as applied (τ_act,W, N·m), every sample in time
    #: order: (times (M,), torques (M, 3)), each row held from the time
    #: before it (see :func:`held_torque_integral`); the log's own samples
    #: of it miss the controller ticks between them.
    applied_torque_W: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second, of what was simulated."""
        return self.sim_time / max(self.wall_time, 1e-9)


@dataclass(frozen=True)
class ScenarioDiagram:
    """A scenario's diagram: the SAROS systems (``saros``, from ``add``), the
    sequencer on their inputs, one logger whose rows ``columns`` names, and
    ``torque_logger``, the attitude torque as applied (``actuator_torque_W``)
    at every controller tick, whatever the log's period."""

    diagram: Diagram
    saros: Saros
    sequencer: ScenarioSequencer
    logger: VectorLogSink
    columns: dict[str, slice]
    torque_logger: VectorLogSink


def build_scenario_diagram(
    config: SarosConfig, meshcat: Meshcat | None = None, *, add=add_saros
) -> ScenarioDiagram:
    """The SAROS diagram (``add(builder, config, meshcat)``, by default
    :func:`add_saros`) with the scenario's sequencer on its inputs and a
    logger on every logged signal."""
    builder = DiagramBuilder()
    saros = add(builder, config, meshcat)
    config = saros.config
    sequencer = builder.AddNamedSystem(
        "sequencer",
        ScenarioSequencer(
            config.scenario.events,
            initial_attitude_command=config.initial_state.attitude,
            initial_target_W=saros.handle_position_W,
        ),
    )
    for name in COMMANDS:
        builder.Connect(sequencer.GetOutputPort(name), saros.inputs[name])
    # One logger on one multiplexed vector: a sample then costs one publish
    # event. The monitor's derived signals are logged as the record of what
    # they are computed from, and computed for the whole log at once after
    # the run (ChaserMonitor.derived_signals, the code its ports use).
    sources = [
        (name, saros.outputs[name])
        for name in LOGGED_OUTPUTS
        if name not in MONITOR_DERIVED_SIGNALS
    ]
    sources.append((MONITOR_RECORD, saros.monitor.GetOutputPort("inputs_record")))
    sources += [(name, sequencer.GetOutputPort(port)) for name, port in SEQUENCER_OUTPUTS.items()]
    mux = builder.AddNamedSystem("log_mux", Multiplexer([port.size() for _, port in sources]))
    columns, start = {}, 0
    for index, (name, port) in enumerate(sources):
        builder.Connect(port, mux.get_input_port(index))
        columns[name] = slice(start, start + port.size())
        start += port.size()
    logger = LogVectorOutput(mux.get_output_port(), builder, config.scenario.log_period)
    logger.set_name("log")
    # The momentum balance integrates the attitude torque over every hold;
    # a log coarser than the controller does not see every tick's torque.
    # At the ticks, which already end integrator steps, this costs no step.
    torque_logger = LogVectorOutput(
        saros.outputs["actuator_torque_W"], builder, config.attitude_control.period
    )
    torque_logger.set_name("applied attitude torque")
    return ScenarioDiagram(builder.Build(), saros, sequencer, logger, columns, torque_logger)


def _advance_batch(progress, stop):
    """The default drive: AdvanceTo in one-second chunks, reporting progress
    after each, and ending after the one in which ``stop`` asks."""

    def drive(simulator: Simulator, scenario: ScenarioDiagram, duration: float) -> None:
        t = 0.0
        while t < duration:
            t = min(duration, t + _PROGRESS_STEP)
            simulator.AdvanceTo(t)
            if progress is not None:
                progress(t, duration)
            if stop is not None and stop():
                return

    return drive


def shortened(config: SarosConfig, duration: float) -> SarosConfig:
    """A copy of ``config`` that ends at ``duration`` (s) at the latest:
    events and criteria beyond it are dropped (a criterion without an end
    is then judged at the new end)."""
    config = copy.deepcopy(config)
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration must be a finite number > 0 s, got {duration!r}")
    if config.scenario.duration <= duration:
        return config
    config.scenario.duration = float(duration)
    config.scenario.events = [e for e in config.scenario.events if e.time <= duration]
    config.scenario.criteria = [
        c
        for c in config.scenario.criteria
        if c.start <= duration and (c.end is None or c.end <= duration)
    ]
    return config


def execute_scenario(
    config: SarosConfig,
    *,
    drive,
    add=add_saros,
    realtime_rate: float = 0.0,
    meshcat: Meshcat | None = None,
    stop: Callable[[], str] | None = None,
) -> tuple[ScenarioResult, ScenarioDiagram]:
    """Builds the scenario's diagram and runs it once (see :func:`simulate`).
    ``config`` must be resolved and valid."""
    scenario = build_scenario_diagram(config, meshcat, add=add)
    return simulate(
        scenario, drive=drive, realtime_rate=realtime_rate, meshcat=meshcat, stop=stop
    ), scenario


def simulate(
    scenario: ScenarioDiagram,
    *,
    drive,
    prepare: Callable[[object], None] | None = None,
    realtime_rate: float = 0.0,
    meshcat: Meshcat | None = None,
    stop: Callable[[], str] | None = None,
) -> ScenarioResult:
    """Runs a built scenario once, from a new context, lets ``drive(simulator,
    scenario, duration)`` advance it, and judges the log. A diagram can run
    any number of times so; every run starts from the same defaults and is
    the same, bit for bit, as a run of a newly built diagram.

    ``prepare(root_context)``, when given, may change the new context after
    the configured initial state is written into it and before the run
    initializes: a study's dispersions of the plant's parameters and
    initial state (``Saros.set_mass_properties``).

    A drive may end the run before the scenario's end; the result then holds
    what was simulated, says why in ``stopped`` and ``error``, and leaves
    the criteria whose window was not reached not evaluated. It is
    INTERRUPTED if ``stop()`` (polled by the drive; it returns why, such as
    ``"SIGINT"``, or "" to go on) asks by then; ERROR if the drive raised
    RuntimeError, ValueError or SystemExit (Drake reports some failures so);
    ABORTED otherwise, with the reason the drive returns (a str).
    """
    saros = scenario.saros
    config = saros.config
    # A new Simulator (and its context and integrator) per run: nothing of
    # an earlier run (a step size, a log) carries over.
    simulator = Simulator(scenario.diagram)
    ApplySimulatorConfig(simulator_config(config, realtime_rate), simulator)
    context = simulator.get_mutable_context()
    saros.set_initial_state(context)
    if prepare is not None:
        prepare(context)
    duration = config.scenario.duration
    started_at = datetime.datetime.now().astimezone()
    start = time.perf_counter()
    simulator.Initialize()
    if meshcat is not None:
        meshcat.StartRecording()
    stopped = ""
    try:
        error = drive(simulator, scenario, duration) or ""
    except (RuntimeError, ValueError, SystemExit) as failure:
        stopped, error = ERROR, " ".join(str(failure).split())
    sim_time = context.get_time()
    if not stopped and sim_time < duration - _TIME_TOLERANCE:
        reason = stop() if stop is not None else ""
        if reason:
            stopped, error = INTERRUPTED, f"interrupted ({reason})"
        else:
            stopped, error = ABORTED, error or "its drive returned early"
    if stopped:
        error = f"simulation stopped at t = {sim_time:.6g} s of {duration:g} s: {error}"
    if meshcat is not None:
        meshcat.StopRecording()
    # The log is part of the run's cost: its monitor signals are derived
    # from the recorded inputs here.
    log = _collect_log(scenario, context)
    _add_joint_signals(log, config)
    _add_reach(log)
    applied_torque_W = _applied_torque_record(log, scenario.torque_logger.FindLog(context))
    log.update(physics_checks(log, *applied_torque_W, M_BBo_B=saros.mass_properties(context)))
    wall_time = time.perf_counter() - start
    finished_at = datetime.datetime.now().astimezone()

    criteria = [
        evaluate_criterion(criterion, log, duration, sim_time=sim_time)
        for criterion in config.scenario.criteria
    ]
    return ScenarioResult(
        config=config,
        log=log,
        criteria=criteria,
        passed=not error and all(c.passed for c in criteria),
        switch_times=scenario.sequencer.switch_times,
        wall_time=wall_time,
        started_at=started_at,
        finished_at=finished_at,
        sim_time=sim_time,
        stopped=stopped,
        error=error,
        applied_torque_W=applied_torque_W,
    )


def run_scenario(
    scenario: "str | Path | SarosConfig",
    *,
    realtime_rate: float = 0.0,
    meshcat: Meshcat | None = None,
    progress: Callable[[float, float], None] | None = None,
    duration: float | None = None,
    stop: Callable[[], str] | None = None,
) -> ScenarioResult:
    """Runs a scenario to its end and judges it by its criteria.

    Args:
        scenario: a shipped name (see :func:`list_scenarios`), a YAML path or
            a :class:`SarosConfig`.
        realtime_rate: 0 runs as fast as possible; 1.0 paces to wall time
            (Drake's approximate pacing; ``saros hil`` paces itself).
        meshcat: draw the run live in this Meshcat (and record it there).
        progress: called as ``progress(sim_time, duration)`` about once per
            simulated second.
        duration: end the run earlier than the scenario does (s), see
            :func:`shortened`.
        stop: polled after every simulated second; when it returns a reason
            (not "") the run ends there, INTERRUPTED (see
            :func:`execute_scenario`). ``saros run`` stops so on SIGINT.

    Raises:
        ConfigError: before any simulated time passes, for a bad scenario.
    """
    config = checked_config(scenario, duration)
    if not (realtime_rate >= 0.0 and np.isfinite(realtime_rate)):
        raise ConfigError(f"realtime_rate must be a finite number >= 0, got {realtime_rate!r}")
    result, _ = execute_scenario(
        config,
        drive=_advance_batch(progress, stop),
        realtime_rate=realtime_rate,
        meshcat=meshcat,
        stop=stop,
    )
    return result


def _collect_log(scenario: ScenarioDiagram, root_context) -> dict[str, np.ndarray]:
    data = scenario.logger.FindLog(root_context)
    samples = data.data().T
    log = {"time": data.sample_times().copy()}
    for name, rows in scenario.columns.items():
        if name != MONITOR_RECORD:
            log[name] = samples[:, rows].copy()
    monitor = scenario.saros.monitor
    derived = monitor.derived_signals(
        samples[:, scenario.columns[MONITOR_RECORD]],
        monitor.mass_properties(monitor.GetMyContextFromRoot(root_context)),
    )
    start = 0
    for name, width in MONITOR_DERIVED_SIGNALS.items():
        log[name] = derived[:, start : start + width]
        start += width
    for scalar in ("distance_error", "target_reachable", "satellite_control_on", "robot_on"):
        log[scalar] = log[scalar][:, 0]
    return log


def _add_joint_signals(log: dict[str, np.ndarray], config: SarosConfig) -> None:
    """Adds how much of its ruckig limit each joint used, the plant's
    (|θ̇|/v_max, |θ̈|/a_max) and ruckig's reference's (|θ̇_d|/v_max,
    |θ̈_d|/a_max, |Δθ̈_d/Δt|/j_max; 1.0 = at the limit), and the tracking
    errors θ - θ_d, θ̇ - θ̇_d."""
    limits = config.joint_trajectory
    v_max, a_max = np.asarray(limits.max_velocity), np.asarray(limits.max_acceleration)
    log["joint_velocity_limit_ratio"] = np.abs(log["joint_velocities"]) / v_max
    log["joint_acceleration_limit_ratio"] = np.abs(log["joint_accelerations"]) / a_max
    log["ruckig_velocity_limit_ratio"] = np.abs(log["desired_joint_velocities"]) / v_max
    log["ruckig_acceleration_limit_ratio"] = np.abs(log["desired_joint_accelerations"]) / a_max
    # θ̈_d is the plan at the sample's time (the generator's polynomial
    # between its samples): its difference over any log interval is the
    # plan's mean jerk there.
    jerk = np.zeros_like(log["desired_joint_accelerations"])
    jerk[1:] = np.diff(log["desired_joint_accelerations"], axis=0) / np.diff(log["time"])[:, None]
    log["ruckig_jerk_limit_ratio"] = np.abs(jerk) / np.asarray(limits.max_jerk)
    log["joint_position_error"] = log["joint_positions"] - log["desired_joint_positions"]
    log["joint_velocity_error"] = log["joint_velocities"] - log["desired_joint_velocities"]


def _add_reach(log: dict[str, np.ndarray]) -> None:
    """Adds ``reach_error``: the end effector's distance to the workspace
    point closest to the target, at the current satellite pose (0 when it is
    where inverse kinematics sends it)."""
    p_WS = log["satellite_position_W"]
    geometry = ArmGeometry()
    reach_error = np.empty(len(log["time"]))
    for k, (angles, p, p_WT, p_WE) in enumerate(
        zip(
            log["attitude_angles"],
            p_WS,
            log["target_position_W"],
            log["end_effector_position_W"],
            strict=True,
        )
    ):
        R_WS = rotation_from_attitude_angles(angles)
        p_AT = target_in_arm_frame_unchecked(R_WS, p, p_WT)
        closest_W = p + R_WS @ (p_SA + closest_reachable_point(p_AT, geometry))
        reach_error[k] = np.linalg.norm(p_WE - closest_W)
    log["reach_error"] = reach_error


@functools.cache
def _chaser_plant():
    """A plant of the chaser alone, independent of the run's (the target is
    welded to W and holds no momentum); built once, it has no state."""
    return make_chaser_plant()


def held_torque_integral(times: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """∫_0^t τ dt (N·m·s) at each of ``times`` (s, in order, the first at 0)
    of a torque held between samples, where row j of ``torque`` is the torque
    applied from ``times[j-1]`` to ``times[j]``; row 0 weighs nothing.

    That is what every sample of the attitude torque holds, also one at
    exactly a controller tick t_k: it shows the torque of [t_k - T, t_k),
    not the one the tick computes, because Drake's Simulator dispatches the
    publish events of t_k at the end of the step that reaches t_k and the
    discrete updates of t_k at the start of the next step. Measured: with a
    log at T/2 the sample at t_k equals the one at t_k - T/2, and the sample
    at t = 0 holds the initial zero although the control is on from t = 0.
    """
    impulse = np.zeros(np.shape(torque))
    impulse[1:] = np.cumsum(torque[1:] * np.diff(times)[:, None], axis=0)
    return impulse


def _applied_torque_record(log: dict[str, np.ndarray], ticks) -> tuple[np.ndarray, np.ndarray]:
    """Every sample of the applied attitude torque, in time order: the
    controller ticks (``ticks``, a VectorLog) and the log's own samples
    (which add the hold from the last tick to the end of the run)."""
    times = np.concatenate([ticks.sample_times(), log["time"]])
    order = np.argsort(times, kind="stable")
    return times[order], np.concatenate([ticks.data().T, log["actuator_torque_W"]])[order]


def physics_checks(
    log: dict[str, np.ndarray],
    torque_times: np.ndarray,
    torque_W: np.ndarray,
    *,
    M_BBo_B: list | None = None,
) -> dict[str, np.ndarray]:
    """What a run's log says of its own physics, recomputed with an
    independent plant of the chaser from the logged ``plant_state``.

    Args:
        log: a run's log (``time``, ``plant_state``, ``ensemble_com_W``,
            ``satellite_angular_velocity``, ``satellite_angular_acceleration_W``,
            ``actuator_torque_W``, ``robot_torque_on_satellite``).
        torque_times, torque_W: the attitude torque as applied, in W, held
            between samples as :func:`held_torque_integral` takes it; its
            times must include every log time and every controller tick.
        M_BBo_B: the spatial inertias of the run's bodies (satellite, link0,
            link1, link2; ``Saros.mass_properties``), when they are not the
            model's defaults (a study's dispersions).

    Returns:
        ``angular_momentum_W``: h, the chaser's angular momentum about W's
        origin, in W (N·m·s); ``actuator_impulse_W``: ∫_0^t τ_act,W dt
        (N·m·s); and the checks of :data:`PHYSICS_CHECKS`:

        - ``momentum_balance_residual``: |h - h(0) - ∫τ_act,W dt| relative to
          the momentum the satellite and the arm carry, max over the run of
          |h_S| + |h - h_S| (h_S the satellite body's, about the same point;
          this is |h| when they turn together and twice |h_S| in the phantom
          limb test, where h stays 0), or :data:`MOMENTUM_FLOOR` if larger.
          The attitude torque is the only external load: dh/dt = τ_act,W.
        - ``com_drift``: ‖p_WCcm(t) - p_WCcm(0)‖ (m).
        - ``robot_torque_consistency``: the satellite's Euler equation about
          its CoM, I_S α_S + ω_S × I_S ω_S - τ_act,S - τ_robot,S (N·m, in S).
    """
    plant, chaser = _chaser_plant()
    satellite = chaser.satellite
    context = plant.CreateDefaultContext()
    if M_BBo_B is not None:
        for body, M in zip(chaser.bodies, M_BBo_B, strict=True):
            body.SetSpatialInertiaInBodyFrame(context, M)
    states = log["plant_state"]
    count = len(states)
    h_W, R_WS = np.empty((count, 3)), np.empty((count, 3, 3))
    for k, state in enumerate(states):
        plant.SetPositionsAndVelocities(context, state)
        h_W[k] = plant.CalcSpatialMomentumInWorldAboutPoint(
            context, [chaser.model_instance], np.zeros(3)
        ).rotational()
        R_WS[k] = plant.EvalBodyPoseInWorld(context, satellite).rotation().matrix()

    M_SSo_S = satellite.CalcSpatialInertiaInBodyFrame(context)
    p_SoScm_S = M_SSo_S.get_com()
    I_SScm_S = M_SSo_S.Shift(p_SoScm_S).CalcRotationalInertia().CopyToFullMatrix3()
    q_start = satellite.floating_positions_start() + 4  # after [qw qx qy qz]
    v_start = plant.num_positions() + satellite.floating_velocities_start_in_v()
    p_WSo = states[:, q_start : q_start + 3]
    w_WS_W, v_WSo_W = states[:, v_start : v_start + 3], states[:, v_start + 3 : v_start + 6]
    p_SoScm_W = R_WS @ p_SoScm_S
    h_S_W = (R_WS @ I_SScm_S @ R_WS.transpose(0, 2, 1) @ w_WS_W[:, :, None])[:, :, 0]
    h_S_W += M_SSo_S.get_mass() * np.cross(p_WSo + p_SoScm_W, v_WSo_W + np.cross(w_WS_W, p_SoScm_W))
    carried = np.linalg.norm(h_S_W, axis=1) + np.linalg.norm(h_W - h_S_W, axis=1)
    scale = max(float(carried.max(initial=0.0)), MOMENTUM_FLOOR)

    impulse_W = held_torque_integral(torque_times, torque_W)
    impulse_W = impulse_W[np.searchsorted(torque_times, log["time"])]
    residual = np.linalg.norm(h_W - h_W[0] - impulse_W, axis=1) / scale

    com = log["ensemble_com_W"]
    # α, the arm's load and τ_act,W of one sample come from the same context
    # (before a tick's update). The logged actuator_torque is not τ_act,S
    # there: it is τ_act,W in S at the tick, and the satellite has turned
    # since (3.4e-3 N·m apart in Simulation 5).
    R_SW = R_WS.transpose(0, 2, 1)
    alpha_WS_S = (R_SW @ log["satellite_angular_acceleration_W"][:, :, None])[:, :, 0]
    tau_act_S = (R_SW @ log["actuator_torque_W"][:, :, None])[:, :, 0]
    w_WS_S = log["satellite_angular_velocity"]
    euler = (
        alpha_WS_S @ I_SScm_S.T
        + np.cross(w_WS_S, w_WS_S @ I_SScm_S.T)
        - tau_act_S
        - log["robot_torque_on_satellite"]
    )
    return {
        "angular_momentum_W": h_W,
        "actuator_impulse_W": impulse_W,
        "momentum_balance_residual": residual,
        "com_drift": np.linalg.norm(com - com[0], axis=1),
        "robot_torque_consistency": euler,
    }


def evaluate_criterion(
    criterion, log: dict[str, np.ndarray], duration: float, *, sim_time: float | None = None
) -> CriterionResult:
    """Measures one criterion on a log (see :class:`saros_drake.config.Criterion`)
    of a run of ``duration`` (s) that reached ``sim_time`` (s; default: its
    end): a window that ends after ``sim_time`` is not evaluated."""
    if criterion.signal not in log:
        raise ConfigError(
            f"criterion {criterion.name!r}: unknown signal {criterion.signal!r} "
            f"(logged: {', '.join(sorted(log))})"
        )
    values = np.asarray(log[criterion.signal], dtype=float)
    reference = None
    if criterion.reference:
        if criterion.reference not in log:
            raise ConfigError(
                f"criterion {criterion.name!r}: unknown reference {criterion.reference!r}"
            )
        reference = np.asarray(log[criterion.reference], dtype=float).reshape(len(log["time"]), -1)
    values = values.reshape(len(log["time"]), -1)
    if criterion.components:
        values = values[:, criterion.components]
        if reference is not None:
            reference = reference[:, criterion.components]
    end = duration if criterion.end is None else criterion.end
    if sim_time is not None and end > sim_time + _TIME_TOLERANCE:
        return CriterionResult(
            name=criterion.name,
            description=criterion.description,
            signal=criterion.signal,
            metric=criterion.metric,
            comparison=criterion.comparison,
            threshold=float(criterion.threshold),
            measured=math.nan,
            passed=False,
            evaluated=False,
        )
    time_s = log["time"]
    window = (time_s >= criterion.start - _TIME_TOLERANCE) & (time_s <= end + _TIME_TOLERANCE)
    metric = criterion.metric
    if not window.any():
        # Only a log that ends early, judged without ``sim_time``, has no
        # samples in a window validate_config accepted: nothing measured,
        # nothing passed.
        measured = math.nan
    elif metric == "overshoot":
        measured = _overshoot(values[window], reference[window])
    else:
        x = values[window] if reference is None else values[window] - reference[window]
        measured = _measure(metric, x, criterion.name)
    passed = (
        measured <= criterion.threshold
        if criterion.comparison == "<="
        else measured >= criterion.threshold
    )
    return CriterionResult(
        name=criterion.name,
        description=criterion.description,
        signal=criterion.signal,
        metric=metric,
        comparison=criterion.comparison,
        threshold=float(criterion.threshold),
        measured=measured,
        passed=bool(passed and np.isfinite(measured)),
    )


def _overshoot(x: np.ndarray, reference: np.ndarray) -> float:
    """The largest fraction by which a component passes its final reference,
    relative to its step from the window's first sample."""
    step = reference[-1] - x[0]
    worst = 0.0
    for index in np.flatnonzero(np.abs(step) > 1e-12):
        beyond = (x[:, index] - reference[-1, index]) * np.sign(step[index])
        worst = max(worst, float(np.max(beyond)) / abs(step[index]))
    return worst


def _measure(metric: str, x: np.ndarray, name: str) -> float:
    if metric == "max_abs":
        measured = np.max(np.abs(x))
    elif metric == "final_abs":
        measured = np.max(np.abs(x[-1]))
    elif metric == "max_change":
        measured = np.max(np.abs(x - x[0]))
    elif metric == "final_change":
        measured = np.max(np.abs(x[-1] - x[0]))
    elif metric == "max_norm":
        measured = np.max(np.linalg.norm(x, axis=1))
    elif metric == "final_norm":
        measured = np.linalg.norm(x[-1])
    elif metric == "max_norm_change":
        measured = np.max(np.linalg.norm(x - x[0], axis=1))
    else:  # validate_config rejects anything else
        raise ConfigError(f"criterion {name!r}: unknown metric {metric!r}")
    return float(measured)
