"""``saros bench study``: a Monte Carlo of Test 6 runs with mass and
inertia dispersions, on one worker and on every core: runs per hour with all
overheads (process start, diagram builds, the table on disk), the parallel
efficiency, and each worker's resident memory at the start and the end."""

import os
import sys
import tempfile
import time
from pathlib import Path

#: The issue's targets (2-core machine).
TARGET_RUNS_PER_HOUR = 18_000
TARGET_EFFICIENCY = 0.85


def bench_spec(runs: int):
    from saros_drake.study import study_from_data

    return study_from_data(
        {
            "name": "bench_test6",
            "scenario": "test6",
            "mode": "monte_carlo",
            "runs": runs,
            "seed": 7,
            "dispersions": [
                {"mass": "satellite", "uniform": [-0.05, 0.05]},
                {"inertia": "satellite", "uniform": [-0.05, 0.05]},
                {"mass": "link0", "uniform": [-0.05, 0.05]},
                {"mass": "link1", "uniform": [-0.05, 0.05]},
                {"mass": "link2", "uniform": [-0.05, 0.05]},
            ],
            "objectives": [
                {"kind": "peak_attitude_error", "start": 2.0},
                {"kind": "actuator_energy"},
                {"kind": "reach_time"},
            ],
        },
        source="saros bench study",
    )


def _measure(runs: int, workers: int):
    from saros_drake.study import LocalPool, run_study

    pool = LocalPool(workers)
    with tempfile.TemporaryDirectory(prefix="saros-bench-study-") as folder:
        start = time.perf_counter()
        result = run_study(bench_spec(runs), Path(folder) / "study", pool, progress=False)
        wall = time.perf_counter() - start
    return runs / wall * 3600.0, wall, len(result.failed), pool.memory


def bench_study(runs: int = 2000, stream=sys.stdout) -> int:
    cores = os.cpu_count() or 1
    single = max(4, runs // (4 * cores))
    print(
        f"saros bench study: Monte Carlo of Test 6 (90 s, mass and inertia dispersions), "
        f"{single} runs on 1 worker, then {runs} on {cores}",
        file=stream,
        flush=True,
    )
    rate1, wall1, failed1, _ = _measure(single, 1)
    print(f"  1 worker : {single:6d} runs in {wall1:7.1f} s: {rate1:8.0f} runs/hour", file=stream)
    rate, wall, failed, memory = _measure(runs, cores)
    efficiency = rate / (cores * rate1)
    print(
        f"  {cores} workers: {runs:6d} runs in {wall:7.1f} s: {rate:8.0f} runs/hour "
        f"(target >= {TARGET_RUNS_PER_HOUR}), {failed} failed",
        file=stream,
    )
    print(
        f"  parallel efficiency 1 -> {cores} workers: {efficiency:.0%} "
        f"(target >= {TARGET_EFFICIENCY:.0%})",
        file=stream,
    )
    for pid, (first, last) in sorted(memory.items()):
        print(
            f"  worker {pid}: resident {first / 1024:.0f} MB after its first run, "
            f"{last / 1024:.0f} MB after its last ({(last - first) / 1024:+.1f} MB)",
            file=stream,
        )
    return 0 if failed == 0 and failed1 == 0 else 1
