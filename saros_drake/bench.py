"""``saros bench``: simulated seconds per wall second, and where the time goes."""

import contextlib
import functools
import time
from collections import defaultdict

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from saros_drake import yardstick as plain_loop
from saros_drake.config import SarosConfig
from saros_drake.diagram import add_saros, make_simulator
from saros_drake.scenarios import list_scenarios, resolve_scenario, run_scenario
from saros_drake.scenarios.runner import add_sequencer, advance_batches
from saros_drake.systems.attitude_pid import AttitudePid
from saros_drake.systems.joint_trajectory import JointTrajectoryGenerator
from saros_drake.systems.monitors import ChaserMonitor

# The Python callbacks of the diagram's systems, by label.
_CALLBACKS = {
    "attitude PID": (AttitudePid, ("_update",)),
    "ruckig trajectory": (JointTrajectoryGenerator, ("_update", "_calc_plan")),
    "monitors": (
        ChaserMonitor,
        (
            "_calc_attitude_angles",
            "_calc_satellite_rate",
            "_calc_record",
            "satellite_signals",
            "derived_signals",
        ),
    ),
}


@contextlib.contextmanager
def _timed_callbacks():
    """Patches the systems' callbacks (before the diagram is built, so the
    bound methods it captures are the timed ones) to add up the exclusive
    wall time of each system: a callback's time less what the callbacks it
    triggered (for example an input evaluation) took."""
    totals: dict[str, float] = defaultdict(float)
    nested: list[float] = []
    originals = []

    def timed(function, label):
        @functools.wraps(function)
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            nested.append(0.0)
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                totals[label] += elapsed - nested.pop()
                if nested:
                    nested[-1] += elapsed

        return wrapper

    for label, (cls, names) in _CALLBACKS.items():
        for name in names:
            original = getattr(cls, name)
            originals.append((cls, name, original))
            setattr(cls, name, timed(original, label))
    try:
        yield totals
    finally:
        for cls, name, original in originals:
            setattr(cls, name, original)


def run_state_logged(config: SarosConfig) -> plain_loop.TimedRun:
    """``config`` (a resolved scenario) on the SAROS diagram and its
    sequencer, as ``saros run`` builds them, with one logger on the plant's
    state instead of the run's log: no monitor record, no signals derived
    from it, no physics checks. The same simulation as
    :func:`~saros_drake.scenarios.run_scenario`'s (the same events, so the
    same steps and states), doing at the samples what the loop does."""
    builder = DiagramBuilder()
    saros = add_saros(builder, config)
    config = saros.config
    add_sequencer(builder, saros)
    # At the run's log period (the controller's in every shipped scenario,
    # the loop's samples): publish events end integrator steps, so the
    # same times give the same steps as saros run's.
    logger = LogVectorOutput(saros.outputs["plant_state"], builder, config.scenario.log_period)
    simulator = make_simulator(builder.Build(), saros)
    context = simulator.get_mutable_context()
    duration = config.scenario.duration
    start = time.perf_counter()
    simulator.Initialize()
    # saros run's drive (AdvanceTo a second at a time); it reads nothing of
    # the scenario diagram it is handed.
    advance_batches(None, None)(simulator, None, duration)
    log = logger.FindLog(context)
    times, states = log.sample_times().copy(), log.data().T.copy()
    wall = time.perf_counter() - start
    integrator = simulator.get_integrator()
    return plain_loop.TimedRun(
        duration,
        wall,
        integrator.get_num_steps_taken(),
        integrator.get_num_derivative_evaluations(),
        times,
        states,
    )


def _counts(run: plain_loop.TimedRun) -> str:
    return f"{run.steps} steps, {run.evaluations} evaluations"


def _timed_row(row: dict, key: str, label: str, run: plain_loop.TimedRun, text: str) -> None:
    """Adds ``run``'s figures to ``row`` under ``key``_… and prints its line."""
    row.update(
        {
            f"{key}_wall": run.wall_time,
            f"{key}_speed": run.speed,
            f"{key}_steps": run.steps,
            f"{key}_evaluations": run.evaluations,
        }
    )
    print(f"{'  ' + label:<12} {run.simulated:9g}s {run.wall_time:7.3f}s {run.speed:7.0f}x  {text}")


def bench_scenarios(
    names: list[str] | None = None,
    *,
    profile: bool = True,
    repeats: int = 3,
    yardstick: bool = False,
) -> list[dict]:
    """Runs each scenario (batch, no visualization) and prints its speed.

    The speed is that of the fastest of ``repeats`` identical runs: on a
    shared machine other work only ever slows a run down, so the fastest is
    the one closest to what the code itself costs.

    Returns one dict per scenario: name, simulated (s), wall (s, the fastest
    run), speed (simulated s per wall s), com_drift (m), and with ``profile``
    the share of wall time of each Python system and of the rest (plant,
    integrator, Drake's C++ systems) in one more, instrumented run.

    With ``yardstick``, each diagram run is followed by a run of the same
    scenario as the plain loop of :mod:`saros_drake.yardstick` (pinocchio,
    scipy's RK23, the same controllers) and by one of the diagram logging
    what the loop logs (:func:`run_state_logged`), so that all three see
    the same minutes of this machine; the row then also holds loop_wall
    (s, the fastest), loop_speed, loop_steps, loop_evaluations, and
    state_logged_wall (s, the fastest), state_logged_speed,
    state_logged_steps and state_logged_evaluations.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a whole number >= 1, got {repeats!r}")
    if yardstick:
        missing = plain_loop.available()
        if missing:
            raise ValueError(f"--yardstick: {missing}")
    rows = []
    names = names or list_scenarios()
    # Every scenario resolved (and, with the yardstick, checked for the
    # loop) before the first run: a bad one is refused before any runs.
    configs = [resolve_scenario(name) for name in names]
    if yardstick:
        for config in configs:
            plain_loop.check(config)
    print(f"{'scenario':<12} {'simulated':>10} {'wall':>8} {'speed':>8}  CoM drift")
    for name, config in zip(names, configs, strict=True):
        results, loops, state_logged = [], [], []
        for _ in range(repeats):
            results.append(run_scenario(config))
            if yardstick:
                loops.append(plain_loop.run_loop(config))
                state_logged.append(run_state_logged(config))
        result = min(results, key=lambda run: run.wall_time)
        com = result.log["ensemble_com_W"]
        drift = float(((com - com[0]) ** 2).sum(axis=1).max() ** 0.5)
        row = {
            "name": name,
            "simulated": config.scenario.duration,
            "wall": result.wall_time,
            "speed": config.scenario.duration / result.wall_time,
            "com_drift": drift,
        }
        print(
            f"{name:<12} {row['simulated']:9g}s {row['wall']:7.3f}s {row['speed']:7.0f}x  "
            f"{drift:.1e} m"
        )
        if loops:
            fastest = min(loops, key=lambda run: run.wall_time)
            lean = min(state_logged, key=lambda run: run.wall_time)
            _timed_row(
                row,
                "loop",
                "loop",
                fastest,
                f"pinocchio + scipy RK23, the same controllers ({_counts(fastest)}); the "
                f"diagram runs {fastest.wall_time / row['wall']:.2f}x its speed",
            )
            _timed_row(
                row,
                "state_logged",
                "state log",
                lean,
                "the same diagram logging only the plant state, as the loop does "
                f"({_counts(lean)}); it runs {fastest.wall_time / lean.wall_time:.2f}x the "
                "loop's speed",
            )
        if profile:
            with _timed_callbacks() as totals:
                timed = run_scenario(config)
            shares = {label: totals[label] / timed.wall_time for label in _CALLBACKS}
            shares["plant + integrator + C++"] = 1.0 - sum(shares.values())
            print(
                "             time: "
                + ", ".join(f"{label} {share:.0%}" for label, share in shares.items())
            )
            row["shares"] = shares
        rows.append(row)
    return rows


def _stress_ng() -> str:
    """The path of ``stress-ng`` (Debian's package), installed with apt-get
    when missing. RuntimeError if it cannot be had."""
    import shutil
    import subprocess

    path = shutil.which("stress-ng")
    if path:
        return path
    print("stress-ng is missing: apt-get update && apt-get install -y stress-ng", flush=True)
    for command in (["apt-get", "update"], ["apt-get", "install", "-y", "stress-ng"]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(
                f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip()[-300:]}"
            )
    path = shutil.which("stress-ng")
    if not path:
        raise RuntimeError("stress-ng is not on PATH after apt-get install")
    return path


@contextlib.contextmanager
def _busy_core(enabled: bool):
    """``stress-ng --cpu 1`` (one core busy) while the block runs."""
    import subprocess

    if not enabled:
        yield
        return
    stress = subprocess.Popen(
        [_stress_ng(), "--cpu", "1", "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        yield
    finally:
        stress.terminate()
        stress.wait()


def _bare_loop(duration: float, rate: float):
    """The inline pacing with nothing to simulate, at the same priority as
    the HIL loop: a 152-byte datagram to a socket nobody reads, for
    comparison (what this machine allows a loop that does nothing else)."""
    from saros_drake.hil.realtime import DeadlineMonitor, run_paced
    from saros_drake.hil.sender import SIMULATION_PRIORITY
    from saros_drake.hil.sockets import UdpSender, free_udp_port

    sender = UdpSender(("127.0.0.1", free_udp_port()))
    payload = bytes(152)
    monitor = DeadlineMonitor(1.0 / rate, 1.0 / rate, "warn", 1)
    try:
        timing = run_paced(
            lambda t: None,
            lambda: sender.send(payload),
            duration,
            monitor,
            sent_at=lambda: sender.last_sent_at,
            priority=SIMULATION_PRIORITY,
        )
    finally:
        sender.close()
    sent = monitor.record.as_arrays()["sent"]
    return timing, _most_in_window(sent)


def _most_in_window(times, window: float = 0.020) -> int:
    """The most datagrams sent within any ``window`` s (send times, s, sorted)."""
    import numpy as np

    times = np.asarray(times)
    if len(times) == 0:
        return 0
    return int((np.searchsorted(times, times + window, side="left") - np.arange(len(times))).max())


@contextlib.contextmanager
def _emulator():
    """``saros epos-mock`` in its own process on a free loopback port;
    yields its "HOST:PORT" (it answers to the address it hears from)."""
    import subprocess
    import sys

    from saros_drake.hil.sockets import free_udp_port

    address = f"127.0.0.1:{free_udp_port()}"
    mock = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "saros_drake.hil.epos_mock",
            "--listen",
            address,
            "--quiet",
            "--log",
            "/dev/null",
        ],
        stdout=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)  # let the emulator bind
        yield address
    finally:
        mock.terminate()
        mock.wait(timeout=10)


def _hil_run(duration: float, sender: str, *, scenario: str = "test6"):
    """``scenario`` for ``duration`` s (longer than the scenario: its end
    is moved, nothing else) against the emulator; (HilResult, most in 20 ms)."""
    from saros_drake.hil.run import hil_config, run_hil
    from saros_drake.scenarios import resolve_scenario

    config = resolve_scenario(scenario)
    config.scenario.duration = max(config.scenario.duration, float(duration))
    config.hil.sender = sender
    with _emulator() as epos:
        hil = run_hil(hil_config(config, duration=duration, epos_address=epos))
    record = hil.record
    return hil, _most_in_window(record.out_time[: record.n_out])


_ROW = "{:<47} {:>7} {:>7} {:>7} {:>8} {:>8} {:>6} {:>8}"


def _print_row(name: str, timing, most: int) -> None:
    print(
        _ROW.format(
            name,
            f"{timing.realtime_factor:.4f}",
            f"{timing.lateness_p50 * 1e3:.3f}",
            f"{timing.lateness_p99 * 1e3:.3f}",
            f"{timing.lateness_max * 1e3:.2f}",
            f"{timing.missed_fraction:.3%}",
            most,
            f"{timing.compute_p50 * 1e3:.3f}",
        ),
        flush=True,
    )


def bench_hil(duration: float = 60.0, *, inline: bool = True) -> list[dict]:
    """``saros bench hil``: Test 6 for ``duration`` s at real-time rate 1.0
    against ``saros epos-mock`` in its own process, idle and with one core
    busy (``stress-ng --cpu 1``), each beside a bare 250 Hz loop measured in
    the same minutes; with ``inline`` also with the inline sender
    (``hil.sender: inline``, the loop before the sender process).

    The targets (issue 11): idle at most 0.05 % missed and lateness p99 at
    most 0.5 ms; one core busy at most 0.5 % and 1 ms; never more than 6
    datagrams in 20 ms.
    """
    rows = []
    print(_ROW.format("run", "RTF", "p50 ms", "p99 ms", "max ms", "missed", "/20ms", "compute"))
    for busy in (False, True):
        label = "one core busy" if busy else "idle"
        with _busy_core(busy):
            runs = [(f"bare 250 Hz loop, {label}", *_bare_loop(duration, 250.0))]
            _print_row(*runs[-1])
            for sender in ("process", "inline") if inline else ("process",):
                hil, most = _hil_run(duration, sender)
                runs.append((f"saros hil test6, {sender} sender, {label}", hil.timing, most))
                _print_row(*runs[-1])
        for name, timing, most in runs:
            rows.append({"run": name, "timing": timing, "most_in_20ms": most})
        granted = runs[1][1].realtime
        print(f"  ({label}: {granted})", flush=True)
    return rows


def soak_hil(duration: float = 600.0) -> dict:
    """``saros bench hil --soak S``: one ``saros hil`` run of Test 6 lasting
    ``duration`` s against the emulator with ``stress-ng --cpu 1`` running;
    it passes when it does not abort (the default policy: 100 consecutive
    misses, as KUKA RSI)."""
    print(f"soak: saros hil test6 for {duration:g} s, stress-ng --cpu 1 running", flush=True)
    print(_ROW.format("run", "RTF", "p50 ms", "p99 ms", "max ms", "missed", "/20ms", "compute"))
    with _busy_core(True):
        hil, most = _hil_run(duration, "process")
    timing = hil.timing
    _print_row(f"soak {duration:g} s, one core busy", timing, most)
    print("\n".join(f"  {line}" for line in hil.summary_lines()))
    verdict = "ABORTED" if timing.aborted else "did not abort"
    print(
        f"soak: {verdict}; {timing.cycles_missed} of {timing.cycles_sent + timing.cycles_missed} "
        f"cycles missed, {timing.late_cycles} later than the limit, at most {most} datagrams "
        "in 20 ms",
        flush=True,
    )
    return {"timing": timing, "most_in_20ms": most, "aborted": timing.aborted}
