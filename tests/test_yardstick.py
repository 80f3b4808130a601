"""The speed yardstick (``saros bench --yardstick``): the plain loop of
saros_drake.yardstick, pinocchio's ABA and scipy's RK23 around our
controllers, is also an independent closed-loop check of the diagram.

At fine tolerances both integrate the same equations: the plant's (Drake's
MultibodyPlant against pinocchio's ABA on a model read from the plant's
parameters), the servo's reference (Drake's LinearSystem integrating the
polynomials against their closed form), the servo, its torque limit and the
attitude torque held in W. A wrong sign, inertia or frame in either breaks
the agreement by orders of magnitude more than the bounds below (tried: the
loop's last link 1 % heavier leaves 2e-4 rad on the joints and 2.2e-5 rad/s
on w over the 10 s, 10⁴ times their bounds).
"""

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from saros_drake.bench import run_state_logged
from saros_drake.scenarios import SCENARIO_DIR, resolve_scenario, run_scenario
from saros_drake.scenarios.runner import shortened

pytest.importorskip("pinocchio")
pytest.importorskip("scipy")

from saros_drake.yardstick import run_loop  # noqa: E402

SAROS = Path(sys.executable).with_name("saros")


def _rotation_angles(wxyz_a: np.ndarray, wxyz_b: np.ndarray) -> np.ndarray:
    """The angle (rad) between the rotations of two rows of unit quaternions:
    4 asin(|a ∓ b| / 2), the sign that makes it the shorter (not arccos of
    the dot product, which loses half the digits near 0)."""
    a = wxyz_a / np.linalg.norm(wxyz_a, axis=1, keepdims=True)
    b = wxyz_b / np.linalg.norm(wxyz_b, axis=1, keepdims=True)
    chord = np.minimum(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
    return 4.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))


@pytest.mark.parametrize("name", ["test6", "test6_cooperative"])
def test_loop_and_diagram_agree_at_fine_tolerances(name):
    # The reach of Test 6 from the switch-on (2 s) through its fastest
    # motion; measured over the whole 90 s: 1.8e-9 rad on the joints,
    # 1.5e-8 rad/s on their rates, 4e-11 on the quaternion.
    config = shortened(resolve_scenario(name), 10.0)
    fine = copy.deepcopy(config)
    fine.simulator.accuracy = 1e-10
    diagram = run_scenario(fine)
    assert not diagram.stopped, diagram.error
    states = np.asarray(diagram.log["plant_state"])
    times = np.asarray(diagram.log["time"])
    loop = run_loop(config, tolerance=1e-10)
    np.testing.assert_array_equal(loop.times[: len(times)], times)
    other = loop.plant_states[: len(times)]
    assert np.max(np.abs(states[:, 7:10] - other[:, 7:10])) < 2e-8  # θ (rad)
    assert np.max(np.abs(states[:, 16:19] - other[:, 16:19])) < 2e-7  # θ̇ (rad/s)
    assert np.max(_rotation_angles(states[:, :4], other[:, :4])) < 1e-9  # R_WS (rad)
    assert np.max(np.abs(states[:, 10:13] - other[:, 10:13])) < 1e-9  # w_WS_W (rad/s)
    assert np.max(np.abs(states[:, 4:7] - other[:, 4:7])) < 1e-9  # p_WS (m)
    # The arm moved and the satellite turned (4e-3 rad under feedback alone,
    # 1e-5 rad cooperative): the agreement is not that of two resting states.
    assert np.ptp(states[:, 7:10], axis=0).max() > 0.4
    turned = _rotation_angles(states[:1, :4].repeat(len(states), 0), states[:, :4])
    assert np.max(turned) > 5e-6


def test_loop_at_its_tolerance_follows_the_shipped_run():
    # The loop agrees with our log to 1e-5 rad. At the shipped
    # accuracy (3e-6) the diagram is 3.6e-5 rad from a 1e-10 run on the
    # joints during the reach, the loop at 1e-6 7.5e-6: the diagram's gap is
    # a replanning decision of the generator taken at another sample
    # (BUILD_NOTES, "The yardstick loop"), not its integration error. So
    # both are checked against the fine run.
    config = shortened(resolve_scenario("test6"), 10.0)
    loop = run_loop(config)
    fine = run_loop(config, tolerance=1e-10)
    shipped = np.asarray(run_scenario(config).log["plant_state"])
    assert np.max(np.abs(loop.plant_states[:, 7:10] - fine.plant_states[:, 7:10])) < 2e-5
    assert np.max(np.abs(shipped[:, 7:10] - fine.plant_states[:, 7:10])) < 1e-4
    assert 0 < loop.steps < loop.evaluations


def test_saros_bench_yardstick_prints_the_loop_and_the_state_logged_diagram():
    done = subprocess.run(
        [str(SAROS), "bench", "test1", "--repeats", "1", "--no-profile", "--yardstick"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[1].split()[0] == "test1"
    fields = lines[2].split()
    assert fields[0] == "loop" and fields[1] == "20s", lines[2]
    assert float(fields[3].rstrip("x")) == pytest.approx(
        20.0 / float(fields[2].rstrip("s")), rel=0.05
    )
    assert "pinocchio + scipy RK23, the same controllers" in lines[2]
    assert "the diagram runs" in lines[2]
    fields = lines[3].split()
    assert fields[:3] == ["state", "log", "20s"], lines[3]
    assert float(fields[4].rstrip("x")) == pytest.approx(
        20.0 / float(fields[3].rstrip("s")), rel=0.05
    )
    assert "logging only the plant state" in lines[3] and "the loop's speed" in lines[3]


def test_the_state_logged_diagram_is_the_same_simulation_as_saros_run():
    # The speed comparison it stands for needs the same run, not only the
    # same diagram: bit for bit the same states at the same times.
    config = shortened(resolve_scenario("test6"), 10.0)
    logged = run_state_logged(config)
    result = run_scenario(config)
    np.testing.assert_array_equal(logged.times, result.log["time"])
    np.testing.assert_array_equal(logged.plant_states, result.log["plant_state"])
    assert 0 < logged.steps < logged.evaluations
    assert logged.speed == pytest.approx(10.0 / logged.wall_time)


def test_saros_bench_yardstick_refuses_a_scenario_the_loop_cannot_run_before_any_run(tmp_path):
    # Two controller periods: refused with one line before test1 (listed
    # first, fine) or this one runs.
    scenario = tmp_path / "two_periods.yaml"
    text = (SCENARIO_DIR / "test1.yaml").read_text()
    scenario.write_text(text + "attitude_control:\n  period: 0.25\n")
    done = subprocess.run(
        [str(SAROS), "bench", "test1", str(scenario), "--yardstick", "--no-profile"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        "saros bench: error: the yardstick loop needs one controller period: "
        "attitude_control.period = 0.25, joint_trajectory.period = 0.125"
    )
    assert done.stdout == ""


@pytest.mark.parametrize("what", ["hil", "study"])
def test_saros_bench_yardstick_is_for_scenarios(what):
    done = subprocess.run(
        [str(SAROS), "bench", what, "--yardstick"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"saros bench: error: --yardstick: only with scenarios, got {what!r}"
    )
    assert done.stdout == ""


def test_bench_names_what_the_yardstick_lacks(monkeypatch):
    from saros_drake import bench, yardstick

    monkeypatch.setattr(yardstick, "available", lambda: "the yardstick loop needs scipy: ...")
    with pytest.raises(ValueError, match=r"^--yardstick: the yardstick loop needs scipy"):
        bench.bench_scenarios(["test1"], repeats=1, yardstick=True)


def test_loop_refuses_two_controller_periods():
    config = resolve_scenario("test1")
    config.attitude_control.period = 0.25
    with pytest.raises(ValueError, match="attitude_control.period = 0.25"):
        run_loop(config)


@pytest.mark.parametrize(
    "tolerance, message",
    [
        (-1.0, "tolerance must be positive, got -1.0"),
        (float("nan"), "tolerance must be finite, got nan"),
        ("1e-6", "tolerance must be a number, got '1e-6'"),
    ],
)
def test_loop_refuses_a_bad_tolerance_before_it_runs(tolerance, message):
    with pytest.raises((TypeError, ValueError), match=f"^{message}$".replace(".", r"\.")):
        run_loop(resolve_scenario("test1"), tolerance=tolerance)


def test_loop_refuses_what_is_not_a_config():
    with pytest.raises(TypeError, match="^config must be a SarosConfig, got 'test1'$"):
        run_loop("test1")
