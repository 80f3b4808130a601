"""A scenario's run: its diagram (SAROS, the sequencer, the loggers), the
simulation driven to its end or stopped, and its result judged."""

import copy
import datetime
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

from saros_drake.config import ConfigError, SarosConfig
from saros_drake.diagram import Saros, add_saros, simulator_config
from saros_drake.scenarios.catalog import resolve_scenario
from saros_drake.scenarios.criteria import (
    TIME_TOLERANCE,
    CriterionResult,
    check_criteria_signals,
    evaluate_criterion,
)
from saros_drake.scenarios.log import (
    LOGGED_OUTPUTS,
    MONITOR_RECORD,
    SEQUENCER_OUTPUTS,
    add_joint_signals,
    add_reach,
    collect_log,
)
from saros_drake.scenarios.physics import applied_torque_record, build_model, physics_checks
from saros_drake.systems.monitors import RECORDED_SIGNALS
from saros_drake.systems.sequencer import COMMANDS, ScenarioSequencer, scenario_sequencer

# Simulated seconds between progress reports, and between the polls of
# ``stop``: a signal handler only sets a flag, the run stops here.
_PROGRESS_STEP = 1.0

#: Why a run ended before its scenario's end (``ScenarioResult.stopped``):
#: its ``stop`` asked (``saros``: SIGINT, SIGTERM) ...
INTERRUPTED = "INTERRUPTED"
#: ... its drive ended it by its own policy (``saros hil``: deadline misses) ...
ABORTED = "ABORTED"
#: ... or the simulation raised.
ERROR = "ERROR"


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


def add_sequencer(builder: DiagramBuilder, saros: Saros) -> ScenarioSequencer:
    """The scenario's sequencer (``saros.config.scenario.events``), named
    "sequencer", on the SAROS inputs it commands."""
    sequencer = builder.AddNamedSystem(
        "sequencer", scenario_sequencer(saros.config, saros.handle_position_W)
    )
    for name in COMMANDS:
        builder.Connect(sequencer.GetOutputPort(name), saros.inputs[name])
    return sequencer


def build_scenario_diagram(
    config: SarosConfig, meshcat: Meshcat | None = None, *, add=add_saros
) -> ScenarioDiagram:
    """The SAROS diagram (``add(builder, config, meshcat)``, by default
    :func:`add_saros`) with the scenario's sequencer on its inputs and a
    logger on every logged signal."""
    builder = DiagramBuilder()
    saros = add(builder, config, meshcat)
    config = saros.config
    sequencer = add_sequencer(builder, saros)
    # The physics checks' own model of the chaser, which every run's log
    # is judged with, is part of building too.
    build_model()
    # One logger on one multiplexed vector: a sample then costs one publish
    # event. The monitor's signals are logged as the record of what they
    # are computed from, and computed for the whole log at once after the
    # run (ChaserMonitor.satellite_signals and derived_signals).
    sources = [
        (name, saros.outputs[name]) for name in LOGGED_OUTPUTS if name not in RECORDED_SIGNALS
    ]
    sources.append((MONITOR_RECORD, saros.monitor.GetOutputPort("inputs_record")))
    sources += [(name, sequencer.GetOutputPort(name)) for name in SEQUENCER_OUTPUTS]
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


def advance_batches(progress, stop):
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
    if not stopped and sim_time < duration - TIME_TOLERANCE:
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
    log = collect_log(scenario, context)
    add_joint_signals(log, config)
    add_reach(log)
    applied_torque_W = applied_torque_record(log, scenario.torque_logger.FindLog(context))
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
        realtime_rate: > 0 paces the run at this rate (1.0: wall time;
            Drake's approximate pacing; ``saros hil`` paces itself); 0 keeps
            the scenario's ``simulator.target_realtime_rate`` (default 0: as
            fast as possible).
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
        drive=advance_batches(progress, stop),
        realtime_rate=realtime_rate,
        meshcat=meshcat,
        stop=stop,
    )
    return result
