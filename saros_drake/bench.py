"""``saros bench``: simulated seconds per wall second, and where the time goes."""

import contextlib
import functools
import time
from collections import defaultdict

from saros_drake.scenarios import list_scenarios, resolve_scenario, run_scenario
from saros_drake.systems.attitude_pid import AttitudePid
from saros_drake.systems.joint_trajectory import JointTrajectoryGenerator
from saros_drake.systems.monitors import ChaserMonitor

# The Python callbacks of the diagram's systems, by label.
_CALLBACKS = {
    "attitude PID": (AttitudePid, ("_update",)),
    "ruckig trajectory": (JointTrajectoryGenerator, ("_update", "_calc_plan")),
    "monitors": (ChaserMonitor, ("_calc_satellite_state", "_calc_record", "derived_signals")),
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


def bench_scenarios(
    names: list[str] | None = None, *, profile: bool = True, repeats: int = 3
) -> list[dict]:
    """Runs each scenario (batch, no visualization) and prints its speed.

    The speed is that of the fastest of ``repeats`` identical runs: on a
    shared machine other work only ever slows a run down, so the fastest is
    the one closest to what the code itself costs.

    Returns one dict per scenario: name, simulated (s), wall (s, the fastest
    run), speed (simulated s per wall s), com_drift (m), and with ``profile``
    the share of wall time of each Python system and of the rest (plant,
    integrator, Drake's C++ systems) in one more, instrumented run.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a whole number >= 1, got {repeats!r}")
    rows = []
    names = names or list_scenarios()
    print(f"{'scenario':<12} {'simulated':>10} {'wall':>8} {'speed':>8}  CoM drift")
    for name in names:
        config = resolve_scenario(name)
        results = [run_scenario(config) for _ in range(repeats)]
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


@contextlib.contextmanager
def _busy_core(enabled: bool):
    """A second process spinning on one core while the benchmark runs."""
    import subprocess
    import sys

    if not enabled:
        yield
        return
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield
    finally:
        spinner.kill()
        spinner.wait()


def _bare_loop(duration: float, rate: float):
    """The same pacing with nothing to simulate: a 152-byte datagram to a
    socket nobody reads, for comparison with the full HIL loop."""
    from saros_drake.hil.realtime import DeadlineMonitor, run_paced
    from saros_drake.hil.sockets import UdpSender, free_udp_port

    sender = UdpSender(("127.0.0.1", free_udp_port()))
    payload = bytes(152)
    monitor = DeadlineMonitor(1.0 / rate, 1.0 / rate, "warn", 1)
    try:
        return run_paced(
            lambda t: None,
            lambda: sender.send(payload),
            duration,
            monitor,
            sent_at=lambda: sender.last_sent_at,
        )
    finally:
        sender.close()


def bench_hil(duration: float = 60.0) -> list[dict]:
    """``saros bench hil``: Test 6 for ``duration`` s at real-time rate 1.0
    against ``saros epos-mock`` in its own process, idle and with one core
    busy, and a bare 250 Hz loop measured the same way."""
    import subprocess
    import sys

    from saros_drake.hil.run import run_hil
    from saros_drake.hil.sockets import free_udp_port

    rows = []
    print(f"{'run':<34} {'RTF':>7} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'missed':>8}")
    for busy in (False, True):
        label = "one core busy" if busy else "idle"
        with _busy_core(busy):
            bare = _bare_loop(duration, 250.0)
            epos, listen = free_udp_port(), free_udp_port()
            mock = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "saros_drake.hil.epos_mock",
                    "--listen",
                    f"127.0.0.1:{epos}",
                    "--reply",
                    f"127.0.0.1:{listen}",
                    "--quiet",
                    "--log",
                    "/dev/null",
                ],
                stdout=subprocess.DEVNULL,
            )
            try:
                time.sleep(0.5)  # let the emulator bind
                hil = run_hil(
                    "test6",
                    epos=f"127.0.0.1:{epos}",
                    listen=f"127.0.0.1:{listen}",
                    duration=duration,
                )
            finally:
                mock.terminate()
                mock.wait(timeout=10)
        for name, timing in (
            (f"bare 250 Hz loop, {label}", bare),
            (f"saros hil test6 vs epos-mock, {label}", hil.timing),
        ):
            print(
                f"{name:<34} {timing.realtime_factor:7.4f} {timing.lateness_p50 * 1e3:7.3f} "
                f"{timing.lateness_p99 * 1e3:7.3f} {timing.lateness_max * 1e3:7.3f} "
                f"{timing.missed_fraction:8.3%}"
            )
            rows.append({"run": name, "timing": timing})
    return rows
