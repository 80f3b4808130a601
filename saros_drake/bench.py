"""``saros bench``: simulated seconds per wall second, and where the time goes."""

import contextlib
import functools
import time
from collections import defaultdict

from saros_drake.scenarios import list_scenarios, resolve_scenario, run_scenario
from saros_drake.systems.attitude_pid import AttitudePid
from saros_drake.systems.joint_trajectory import JointTrajectoryGenerator
from saros_drake.systems.monitors import ChaserMonitor
from saros_drake.systems.sequencer import ScenarioSequencer

# The Python callbacks of the diagram's systems, by label.
_CALLBACKS = {
    "attitude PID": (AttitudePid, ("_update", "_calc_spatial_force", "_calc_torque_S")),
    "ruckig trajectory": (JointTrajectoryGenerator, ("_update", "_calc_desired_state")),
    "monitors": (ChaserMonitor, ("_calc_signals", "_calc_satellite_state")),
    "sequencer": (ScenarioSequencer, ("_row",)),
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


def bench_scenarios(names: list[str] | None = None, *, profile: bool = True) -> list[dict]:
    """Runs each scenario (batch, no visualization) and prints its speed.

    Returns one dict per scenario: name, simulated (s), wall (s), speed
    (simulated s per wall s), com_drift (m), and with ``profile`` the share
    of wall time of each Python system and of the rest (plant, integrator,
    Drake's C++ systems) in a second, instrumented run.
    """
    rows = []
    names = names or list_scenarios()
    print(f"{'scenario':<12} {'simulated':>10} {'wall':>8} {'speed':>8}  CoM drift")
    for name in names:
        config = resolve_scenario(name)
        result = run_scenario(config)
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
            f"{name:<12} {row['simulated']:9g}s {row['wall']:7.2f}s {row['speed']:7.0f}x  "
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
