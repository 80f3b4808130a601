"""`mode: optimize`: NSGA-II over PID gains, ruckig limits and cooperative
control finds designs that dominate the shipped Test 6; a killed search
continues; a run is reproduced from the study alone."""

import csv
import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml
from study_helpers import study_command, wait_for_rows

from saros_drake.scenarios import run_scenario
from saros_drake.study import LocalPool, load_study, run_study
from saros_drake.study.objectives import measure
from saros_drake.study.report import pareto_mask

SAROS = Path(sys.executable).with_name("saros")

OPTIMIZE = {
    "name": "search",
    "scenario": "test6",
    "duration": 30.0,
    "mode": "optimize",
    "seed": 2,
    "trials": 18,  # 3 generations
    "population": 6,
    "design": [
        {"path": "attitude_control.cooperative", "values": [False, True]},
        {"path": "attitude_control.kp", "low": 0.5, "high": 2.0, "relative": True},
        {"path": "joint_trajectory.max_velocity", "low": 0.7, "high": 1.4, "relative": True},
    ],
    "objectives": [
        {"kind": "peak_attitude_error", "start": 2.0},
        {"kind": "reach_time", "bound": 1.0e-3},
    ],
}


def _write(tmp_path: Path, **change) -> Path:
    path = tmp_path / "search.yaml"
    path.write_text(yaml.safe_dump({**OPTIMIZE, **change}, sort_keys=False))
    return path


def test_the_pareto_set_dominates_the_shipped_design(tmp_path):
    spec = load_study(_write(tmp_path))
    result = run_study(spec, tmp_path / "out", LocalPool(2), progress=False)
    assert len(result.rows) == 18 and not result.failed
    assert [row["run_id"] for row in result.rows] == list(range(18))
    base = run_scenario(spec.base_config())
    assert base.passed
    base_values = np.array([measure(objective, base) for objective in spec.objectives])
    names = [objective.name for objective in spec.objectives]
    front = np.array([[row[name] for name in names] for row in result.pareto])
    dominating = [
        row
        for row, values in zip(result.pareto, front, strict=True)
        if np.all(values <= base_values) and np.any(values < base_values)
    ]
    assert dominating, (base_values, front)
    # Cooperative control is what does it (the report's hypothesis).
    assert all(row["attitude_control.cooperative"] is True for row in dominating)
    # The front is the non-dominated set of the feasible runs.
    feasible = [row for row in result.rows if row["passed"]]
    values = np.array([[row[name] for name in names] for row in feasible])
    assert sorted(r["run_id"] for r in result.pareto) == sorted(
        row["run_id"] for row, keep in zip(feasible, pareto_mask(values), strict=True) if keep
    )
    # One of them, run again from its reproduce command: the same numbers.
    summary = (tmp_path / "out" / "study.md").read_text()
    chosen = dominating[0]
    line = next(
        line for line in summary.splitlines() if line.startswith(f"- run {chosen['run_id']}:")
    )
    command = line.split("`")[1]
    assert command.startswith("saros run test6 --duration 30.0 --set ")
    out = tmp_path / "again"
    done = subprocess.run(
        [str(SAROS), *shlex.split(command)[1:], "--out", str(out), "--no-replay"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    log = np.load(out / "log.npz")
    error = np.abs(log["attitude_angles"] - log["attitude_command"])[log["time"] >= 2.0 - 1e-9]
    assert error.max() == chosen["peak_attitude_error"]


def test_a_killed_search_continues(tmp_path):
    path = _write(tmp_path, trials=12)
    out = tmp_path / "out"
    command = study_command(path, out, "--workers", "2")
    process = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    table = out / "results.csv"
    wait_for_rows(table, 3)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    with open(table, encoding="utf-8", newline="") as file:
        ids = [int(row["run_id"]) for row in csv.DictReader(file)]
    assert sorted(ids) == list(range(12))  # every trial once
    import optuna

    study = optuna.load_study(
        study_name=f"{load_study(path).name}-{load_study(path).fingerprint}",
        storage=f"sqlite:///{out / 'optuna.db'}",
    )
    states = [trial.state.name for trial in study.get_trials()]
    assert states.count("COMPLETE") == 12 and len(states) == 12


def test_rerun_writes_the_runs_outputs(tmp_path):
    """`--rerun ID` of a Monte Carlo run with Context dispersions: the run's
    protocol, log and figures, and its numbers are the table's."""
    path = tmp_path / "mc.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "mc",
                "scenario": "test6",
                # Not 30 s: with the satellite's inertia dispersed, the arm
                # still follows the handle as the attitude settles, and at
                # 30 s both runs miss the arm-at-rest bound (1.1e-4 and
                # 1.3e-4 rad/s against 1e-4); at 45 s they are at 6e-7 and
                # 1.2e-6, so study.md has Pareto-optimal runs to list.
                "duration": 45.0,
                "mode": "monte_carlo",
                "runs": 2,
                "dispersions": [{"inertia": "satellite", "uniform": [-0.1, 0.1]}],
                "objectives": [{"kind": "final_distance_error"}],
            }
        )
    )
    out = tmp_path / "out"
    first = subprocess.run(
        study_command(path, out, "--workers", "1"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert first.returncode == 0, first.stderr
    assert f"saros study {path} --rerun " in (out / "study.md").read_text()
    again = subprocess.run(
        [str(SAROS), "study", str(path), "--out", str(out), "--rerun", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode in (0, 1), again.stderr
    run_dir = out / "run-1"
    assert (run_dir / "protocol.md").exists() and (run_dir / "log.csv").exists()
    with open(out / "results.csv", encoding="utf-8", newline="") as file:
        row = [r for r in csv.DictReader(file) if r["run_id"] == "1"][0]
    log = np.load(run_dir / "log.npz")
    assert log["distance_error"][-1] == float(row["final_distance_error"])
