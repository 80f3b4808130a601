"""Studies on the local pool: grid, Monte Carlo, the dispersions' physics,
the table on disk, resume after SIGKILL, a dying worker, Ctrl-C."""

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from study_helpers import study_command, wait_for_rows

from saros_drake.config import apply_overrides
from saros_drake.scenarios import advance_batches, build_scenario_diagram, run_scenario, simulate
from saros_drake.study import LocalPool, load_study, run_study
from saros_drake.study.dispersions import (
    context_preparation,
    dispersed_mass_properties,
    draw,
    nominal_mass_properties,
)
from saros_drake.study.objectives import measure
from saros_drake.study.worker import run_case, run_config

SAROS = Path(sys.executable).with_name("saros")
# Test 6 to 12 s: the reach is done (at 10.9 s), a run takes ~0.1 s.
SHORT = 12.0


def write_study(tmp_path: Path, name: str, **data) -> Path:
    study = {"name": name, "scenario": "test6", "duration": SHORT, **data}
    study.setdefault(
        "objectives",
        [
            {"kind": "peak_attitude_error", "start": 2.0},
            {"kind": "actuator_energy"},
            {"kind": "actuator_impulse"},
            {"kind": "reach_time", "bound": 1.0e-2},
            {"kind": "final_distance_error"},
            {"kind": "peak_robot_torque"},
        ],
    )
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def read_table(out_dir: Path) -> dict[int, dict]:
    with open(out_dir / "results.csv", encoding="utf-8", newline="") as file:
        return {int(row["run_id"]): row for row in csv.DictReader(file)}


MONTE_CARLO = {
    "mode": "monte_carlo",
    "runs": 6,
    "seed": 3,
    "design": [{"path": "attitude_control.cooperative", "values": [False, True]}],
    "dispersions": [
        {"mass": "satellite", "uniform": [-0.05, 0.05]},
        {"inertia": "satellite", "uniform": [-0.1, 0.1]},
        {"com": "satellite", "uniform": [-0.01, 0.01]},
        {"mass": "link2", "normal": 0.05},
        {"field": "initial_state.angular_velocity_S", "normal": 1.0e-4},
    ],
}


@pytest.fixture(scope="module")
def monte_carlo(tmp_path_factory):
    """A Monte Carlo of 12 runs through the installed command."""
    folder = tmp_path_factory.mktemp("mc")
    study = write_study(folder, "mc", **MONTE_CARLO)
    out = folder / "out"
    done = subprocess.run(
        [str(SAROS), "study", str(study), "--out", str(out), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return study, out, done


def test_grid_rows_are_the_runs_saros_run_makes(tmp_path):
    """Each grid point's row equals, bit for bit, what `run_scenario` measures
    with the same overrides (the objectives computed by hand too)."""
    study = write_study(
        tmp_path,
        "grid",
        mode="grid",
        design=[
            {"path": "attitude_control.cooperative", "values": [False, True]},
            {"path": "joint_trajectory.max_velocity", "values": [0.8, 1.25], "relative": True},
        ],
    )
    spec = load_study(study)
    result = run_study(spec, tmp_path / "out", LocalPool(2), progress=False)
    assert [row["run_id"] for row in result.rows] == [0, 1, 2, 3]
    assert not result.failed
    table = read_table(tmp_path / "out")
    base = spec.base_config()
    for run_id, (cooperative, factor) in enumerate(
        [(False, 0.8), (False, 1.25), (True, 0.8), (True, 1.25)]
    ):
        v_max = [factor * v for v in base.joint_trajectory.max_velocity]
        config = apply_overrides(
            base,
            [
                f"attitude_control.cooperative={str(cooperative).lower()}",
                f"joint_trajectory.max_velocity={v_max}",
            ],
        )
        direct = run_scenario(config)
        row = table[run_id]
        assert row["attitude_control.cooperative"] == str(cooperative).lower()
        for objective in spec.objectives:
            assert float(row[objective.name]) == measure(objective, direct), objective.name
        # Two objectives from the log by hand.
        error = direct.log["attitude_angles"] - direct.log["attitude_command"]
        window = direct.log["time"] >= 2.0 - 1e-9
        assert float(row["peak_attitude_error"]) == np.abs(error[window]).max()
        assert float(row["final_distance_error"]) == direct.log["distance_error"][-1]
        assert row["passed"] == str(direct.passed).lower()
    # Cooperative control cuts the attitude error (the report's hypothesis).
    assert float(table[2]["peak_attitude_error"]) < 0.1 * float(table[0]["peak_attitude_error"])
    # Files: Parquet equal to the CSV, the figure, the summary.
    parquet = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [row["actuator_energy"] for row in parquet] == [
        float(table[i]["actuator_energy"]) for i in range(4)
    ]
    assert (tmp_path / "out" / "pareto.png").stat().st_size > 10_000
    summary = (tmp_path / "out" / "study.md").read_text()
    assert "Pareto-optimal runs" in summary and "saros run test6 --duration 12.0" in summary


def test_energy_objectives_integrate_the_held_torque():
    """∫|τ|² dt and ∫|τ| dt by the torque as applied (held between the
    controller's ticks), against a fine sum of the log's own samples at the
    controller's period."""
    result = run_scenario("test6", duration=SHORT)
    from saros_drake.study.spec import Objective

    energy = measure(Objective("e", "actuator_energy"), result)
    impulse = measure(Objective("i", "actuator_impulse"), result)
    times, torque = result.applied_torque_W
    # The log samples at the control period: each tick's torque held T.
    period = result.config.attitude_control.period
    ticks = np.arange(period, SHORT + 1e-9, period)
    held = np.array([torque[np.searchsorted(times, t, side="left")] for t in ticks])
    assert energy == pytest.approx(np.sum(np.sum(held**2, axis=1)) * period, rel=1e-9)
    assert impulse == pytest.approx(np.sum(np.linalg.norm(held, axis=1)) * period, rel=1e-9)
    assert energy > 0 and impulse > 0


def test_monte_carlo_table_and_draws(monte_carlo):
    study, out, done = monte_carlo
    spec = load_study(study)
    table = read_table(out)
    assert sorted(table) == list(range(12))
    assert all(row["status"] == "ok" and row["attempts"] == "1" for row in table.values())
    # Draws: inside their bounds, different per run, the run's own stream.
    masses = np.array([float(row["mass.satellite"]) for row in table.values()])
    assert np.all(np.abs(masses) <= 0.05) and len(set(masses)) == 12
    rates = np.array([float(row["initial_state.angular_velocity_S[2]"]) for row in table.values()])
    assert np.all(np.abs(rates) <= 3e-4)
    for run_id, row in table.items():
        drawn = draw(spec, run_id)
        assert float(row["com.satellite[1]"]) == drawn["com.satellite"][1]
    # Every run's physics checks hold with its dispersed plant: momentum,
    # ensemble CoM at rest (the dispersion adds no linear momentum), the
    # satellite's Euler equation about its moved CoM.
    for row in table.values():
        assert float(row["criterion: momentum balance"]) < 1e-6
        assert float(row["criterion: ensemble CoM fixed"]) < 1e-5
        assert float(row["criterion: robot torque consistency"]) < 1e-12
    assert "12 of 12 runs" in done.stdout


def test_a_reused_diagram_runs_as_a_new_one(monte_carlo):
    """The pool's workers reuse one diagram per config: their rows equal
    runs of a newly built diagram, bit for bit."""
    study, out, _ = monte_carlo
    spec = load_study(study)
    table = read_table(out)
    for run_id in (0, 7):
        case = {"run_id": run_id, "design": {"attitude_control.cooperative": run_id >= 6}}
        config, draws = run_config(spec, case)
        scenario = build_scenario_diagram(config)
        prepare = context_preparation(spec, scenario.saros, draws, config)
        result = simulate(scenario, drive=advance_batches(None, None), prepare=prepare)
        for objective in spec.objectives:
            assert float(table[run_id][objective.name]) == measure(objective, result)


def test_the_dispersed_inertia_reaches_the_plant(tmp_path):
    """A satellite inertia dispersion: the ensemble inertia the monitor logs
    at t = 0 differs from the nominal one by exactly the drawn change of the
    cube's principal moments (316.67 kg·m² each), and the satellite's
    response to the same arm motion changes."""
    study = write_study(
        tmp_path,
        "inertia",
        mode="monte_carlo",
        runs=1,
        dispersions=[{"inertia": "satellite", "uniform": [-0.2, 0.2]}],
    )
    spec = load_study(study)
    case = {"run_id": 0, "design": {}}
    config, draws = run_config(spec, case)
    scenario = build_scenario_diagram(config)
    dispersed = simulate(
        scenario,
        drive=advance_batches(None, None),
        prepare=context_preparation(spec, scenario.saros, draws, config),
    )
    nominal = simulate(scenario, drive=advance_batches(None, None))
    x = draws["inertia.satellite"]
    I_cube = nominal_mass_properties()[0].CalcRotationalInertia().CopyToFullMatrix3()[0, 0]
    change = dispersed.log["ensemble_inertia_S"][0] - nominal.log["ensemble_inertia_S"][0]
    np.testing.assert_allclose(change.reshape(3, 3), np.diag(I_cube * x), atol=1e-9)
    masses = dispersed_mass_properties(spec, draws)
    assert masses[0].get_mass() == nominal_mass_properties()[0].get_mass()
    assert not np.array_equal(dispersed.log["attitude_angles"], nominal.log["attitude_angles"])
    assert dispersed.passed == nominal.passed


def test_sigkill_and_rerun_keeps_every_run_once(tmp_path):
    """SIGKILL of `saros study` after some rows, the same command again: the
    table has every run exactly once, the rows from before unchanged."""
    study = write_study(tmp_path, "kill", **{**MONTE_CARLO, "runs": 10})
    out = tmp_path / "out"
    command = study_command(study, out, "--workers", "2")
    process = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    csv_path = out / "results.csv"
    wait_for_rows(csv_path, 4)
    os.killpg(process.pid, signal.SIGKILL)  # the study and its workers, at once
    process.wait(timeout=30)
    before = read_table(out)
    assert 4 <= len(before) < 20
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    after = read_table(out)
    lines = csv_path.read_text().splitlines()
    assert len(lines) == 1 + 20  # no run twice
    assert sorted(after) == list(range(20))
    for run_id, row in before.items():
        assert after[run_id] == row


def test_a_worker_killed_mid_run_is_replaced_and_its_run_retried(tmp_path):
    study = write_study(tmp_path, "die", **{**MONTE_CARLO, "runs": 8})
    out = tmp_path / "out"
    process = subprocess.Popen(
        study_command(study, out, "--workers", "2"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    csv_path = out / "results.csv"
    wait_for_rows(csv_path, 2)
    children = _children(process.pid)
    assert len(children) == 2, children
    os.kill(children[0], signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    table = read_table(out)
    assert sorted(table) == list(range(16))
    assert all(row["status"] == "ok" for row in table.values())
    # The killed worker's run, run again by its replacement.
    assert [row["attempts"] for row in table.values()].count("2") == 1


def _children(pid: int) -> list[int]:
    children = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                children.append(int(entry.name))
    return sorted(children)


def test_ctrl_c_stops_after_the_runs_in_flight(tmp_path):
    study = write_study(tmp_path, "stop", **{**MONTE_CARLO, "runs": 20})
    out = tmp_path / "out"
    command = study_command(study, out, "--workers", "2")
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv_path = out / "results.csv"
    wait_for_rows(csv_path, 2)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    table = read_table(out)
    assert 2 <= len(table) < 40
    assert "INTERRUPTED (SIGINT)" in (out / "study.md").read_text()
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert sorted(read_table(out)) == list(range(40))


def test_show_study_prints_a_study_that_runs(tmp_path):
    shown = subprocess.run([str(SAROS), "show-study"], capture_output=True, text=True, timeout=60)
    assert shown.returncode == 0
    path = tmp_path / "mine.yaml"
    path.write_text(shown.stdout)
    spec = load_study(path)
    assert spec.mode == "monte_carlo" and 24 <= spec.total_runs <= 60
    # One of its runs, here (the whole study is the notebook's and the README's).
    row = run_case(spec, {"run_id": 0, "design": {"attitude_control.cooperative": True}})
    assert row["status"] == "ok" and row["passed"] is True
