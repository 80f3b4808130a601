"""Every shipped scenario runs and meets the report's claims, measured."""

import functools

import numpy as np
import pytest
from pydrake.systems.primitives import LogVectorOutput

from saros_drake import ConfigError, SarosConfig, list_scenarios, run_scenario
from saros_drake.config import Criterion, Event, load_config
from saros_drake.diagram import add_saros
from saros_drake.scenarios import SCENARIO_DIR, execute_scenario, resolve_scenario
from saros_drake.systems.monitors import RECORDED_SIGNALS

EXPECTED = (
    [f"test{i}" for i in range(1, 7)]
    + ["test6_cooperative"]
    + [f"simulation{i}" for i in range(1, 6)]
    + ["simulation5_cooperative"]
)
#: The scenarios whose arm moves: they judge the plant's joints against
#: ruckig's plan, and the plan against its own limits.
ARM_MOVES = ["test4", "test5", "test6", "simulation3", "simulation4", "simulation5"]


@functools.cache
def _run(name):
    return run_scenario(name)


def test_shipped_scenarios_are_the_test_plan_and_the_simulations():
    assert list_scenarios() == EXPECTED
    for name in EXPECTED:
        config = load_config(SCENARIO_DIR / f"{name}.yaml")
        assert config.scenario.name == name
        assert config.scenario.description
        assert config.scenario.criteria


@pytest.mark.parametrize("name", EXPECTED)
def test_scenario_meets_its_criteria(name):
    result = _run(name)
    report = "\n".join(
        f"  {'PASS' if c.passed else 'FAIL'} {c.name}: {c.measured:.12g} {c.comparison} "
        f"{c.threshold:.12g}"
        for c in result.criteria
    )
    print(
        f"\n{name}: {result.config.scenario.duration:g} s simulated in "
        f"{result.wall_time:.2f} s\n{report}"
    )
    assert result.passed, report
    assert len(result.criteria) == len(result.config.scenario.criteria)


@pytest.mark.parametrize("name", ARM_MOVES)
def test_moving_arm_scenarios_judge_the_plant_against_ruckigs_plan(name):
    signals = {c.signal for c in resolve_scenario(name).scenario.criteria}
    assert {
        "joint_velocity_limit_ratio",
        "joint_acceleration_limit_ratio",
        "joint_position_error",
        "joint_velocity_error",
        "ruckig_velocity_limit_ratio",
        "ruckig_acceleration_limit_ratio",
        "ruckig_jerk_limit_ratio",
    } <= signals


@pytest.mark.parametrize("name", EXPECTED)
def test_whole_log_invariants(name):
    """No external force ever acts: the CoM stays put. ruckig's plan keeps
    its limits at the controller's samples (to the C++ reference's
    integration: measured 1.6e-6), the plant's joints within 5 % of them, and
    the actuator saturation holds over every sample."""
    result = _run(name)
    log = result.log
    assert np.max(log["com_drift"]) <= 1e-5
    for ratio in (
        "ruckig_velocity_limit_ratio",
        "ruckig_acceleration_limit_ratio",
        "ruckig_jerk_limit_ratio",
    ):
        assert np.max(log[ratio]) <= 1.0 + 1e-5, ratio
    for ratio in ("joint_velocity_limit_ratio", "joint_acceleration_limit_ratio"):
        assert np.max(log[ratio]) <= 1.05, ratio
    limit = np.asarray(result.config.attitude_control.torque_limit)
    assert np.all(np.abs(log["actuator_torque"]) <= limit)
    low = np.asarray(result.config.joint_trajectory.min_position)
    high = np.asarray(result.config.joint_trajectory.max_position)
    # Between samples the reference is the quintic through the generator's
    # states, which are inside the limits; at a limit it passes it by what
    # RK3 leaves of the quintic's highest terms (joint_reference.STATE_SCALE:
    # the step control does not watch them). Measured: 6.2e-8 rad, joint 3
    # at 0 in Simulation 5, a period before a move ends there (7.5e-9 while
    # ruckig planned anew every period: its correction pulses kept the
    # steps shorter).
    assert np.all(log["desired_joint_positions"] >= low - 1e-7)
    assert np.all(log["desired_joint_positions"] <= high + 1e-7)
    for name_ in log:
        assert np.all(np.isfinite(log[name_])), name_
    # Torque-free with control off: the actuator torque is exactly zero (a
    # sample at the switch still shows the torque held until then).
    off = log["satellite_control_enable"] < 0.5
    held_off = off[1:] & off[:-1]
    assert np.all(log["actuator_torque"][1:][held_off] == 0.0)


def result_log_period(name):
    return _run(name).config.scenario.log_period


def test_log_has_every_documented_signal():
    log = _run("test1").log
    for name in (
        "time",
        "attitude_angles",
        "attitude_command",
        "satellite_angular_velocity",
        "actuator_torque",
        "robot_torque_on_satellite",
        "joint_positions",
        "joint_velocities",
        "joint_accelerations",
        "end_effector_position_W",
        "target_position_W",
        "distance_error",
        "ensemble_com_W",
        "ensemble_inertia_S",
        "satellite_control_enable",
        "robot_enable",
        "joint_position_error",
        "joint_velocity_error",
        "angular_momentum_W",
        "actuator_impulse_W",
        "momentum_balance_residual",
        "com_drift",
        "robot_torque_consistency",
    ):
        assert name in log, name
        assert len(log[name]) == len(log["time"])
    assert log["time"][-1] == pytest.approx(20.0)
    np.testing.assert_allclose(np.diff(log["time"]), result_log_period("test1"), atol=1e-12)


def test_phantom_limb_attitude_moves_while_the_com_stays():
    """Test 4: propulsion off, the arm alone turns the satellite (the report's
    "phantom limb"), and the ensemble's angular momentum stays zero."""
    log = _run("test4").log
    change = np.linalg.norm(log["attitude_angles"][-1] - log["attitude_angles"][0])
    assert change > 0.05  # rad, measured 0.094
    assert np.max(log["com_drift"]) < 5e-7  # m, measured 1.0e-7
    # measured 3.7e-6 N·m·s, while the satellite alone carries up to 6 N·m·s
    assert np.max(np.linalg.norm(log["angular_momentum_W"], axis=1)) < 1e-5


def _drifting_reach(dynamic_correction: bool):
    config = SarosConfig()
    config.initial_state.angular_velocity_S = [0.0, 0.0, 0.004]  # rad/s, a slow yaw drift
    config.joint_trajectory.dynamic_correction = dynamic_correction
    config.scenario.name = f"drifting reach, correction {dynamic_correction}"
    config.scenario.duration = 60.0
    config.scenario.events = [
        Event(time=0.0, satellite_control=False, robot=True, target_position_W=[1.5, 0.4, 2.0])
    ]
    config.scenario.criteria = [
        Criterion(
            name="final distance", signal="distance_error", metric="final_abs", threshold=10.0
        )
    ]
    return run_scenario(config)


def test_dynamic_correction_reduces_the_final_distance_error():
    corrected = _drifting_reach(True).log["distance_error"][-1]
    frozen = _drifting_reach(False).log["distance_error"][-1]
    print(
        f"\nfinal distance error while the satellite drifts: with dynamic correction "
        f"{corrected * 1e3:.3f} mm, without {frozen * 1e3:.1f} mm"
    )
    # The satellite turns 0.24 rad in 60 s: frozen p_AT misses by decimetres.
    assert frozen > 0.1
    assert corrected < 0.02
    assert frozen > 10 * corrected


def _write(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, fragments",
    [
        ("scenario:\n  duraton: 5\n", ["bad.yaml", "duraton"]),
        ("scenario:\n  duration: five\n", ["bad.yaml", "scenario.duration", "five"]),
        ("scenario:\n  duration: .nan\n", ["bad.yaml", "scenario.duration", "nan"]),
        (
            "joint_trajectory:\n  max_velocity: [0.1, -0.1, 0.1]\n",
            ["bad.yaml", "joint_trajectory.max_velocity[1]", "-0.1"],
        ),
        (
            "joint_trajectory:\n  min_position: [0, 0, 0]\n  max_position: [1, -1, 1]\n",
            ["bad.yaml", "min_position[1]", "max_position[1]", "-1"],
        ),
        (
            "scenario:\n  events:\n    - {time: 1, robot: 3}\n",
            ["bad.yaml", "scenario.events[0].robot", "3"],
        ),
        (
            "scenario:\n  events:\n    - {time: 1, target_position_W: [1, .inf, 0]}\n",
            ["bad.yaml", "scenario.events[0].target_position_W[1]", "inf"],
        ),
        (
            "scenario:\n  duration: 10\n  events:\n    - {time: 11}\n",
            ["bad.yaml", "scenario.events[0].time", "11"],
        ),
        (
            "attitude_control:\n  torque_limit: [0, 1, 1]\n",
            ["bad.yaml", "attitude_control.torque_limit[0]", "0"],
        ),
        (
            "scenario:\n  criteria:\n    - {name: x, signal: y, metric: median}\n",
            ["bad.yaml", "scenario.criteria[0].metric", "median"],
        ),
        (
            "scenario:\n  criteria:\n    - {name: x, signal: attitude_angles, metric: overshoot}\n",
            ["bad.yaml", "scenario.criteria[0].metric", "overshoot", "reference"],
        ),
        (
            "initial_state:\n  joint_positions: [0, 4, 0]\n",
            ["bad.yaml", "initial_state.joint_positions[1]", "4"],
        ),
        ("scenario: [\n", ["bad.yaml", "YAML"]),
    ],
)
def test_bad_scenario_files_are_rejected_naming_file_field_and_value(tmp_path, text, fragments):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as raised:
        run_scenario(path)
    message = str(raised.value)
    for fragment in fragments:
        assert fragment in message, message


def test_unknown_scenario_and_missing_file():
    with pytest.raises(ConfigError, match="unknown scenario 'simulation9'"):
        run_scenario("simulation9")
    with pytest.raises(ConfigError, match="no such scenario file"):
        run_scenario("does/not/exist.yaml")


def test_a_criterion_on_an_unknown_signal_is_rejected_before_the_run():
    config = resolve_scenario("test1")
    config.scenario.criteria = [Criterion(name="x", signal="nonsense", threshold=1.0)]
    with pytest.raises(ConfigError, match="nonsense"):
        run_scenario(config)


def test_run_scenario_takes_a_config_and_does_not_change_it():
    config = resolve_scenario("test1")
    config.scenario.duration = 2.0
    before = repr(config)
    result = run_scenario(config)
    assert repr(config) == before
    assert result.log["time"][-1] == pytest.approx(2.0)


def test_runs_are_deterministic():
    config = resolve_scenario("test6")
    config.scenario.duration = 10.0
    first, second = run_scenario(config), run_scenario(config)
    for name in first.log:
        np.testing.assert_array_equal(first.log[name], second.log[name])


def test_logged_monitor_signals_equal_its_ports_sampled_online():
    """The scenario log records the monitor's inputs and derives the
    satellite's attitude and rate, the arm's load, the mass properties and
    the end-effector signals for the whole log after the run; they must
    equal the monitor's own output ports sampled during the run by a logger
    of their own."""
    config = resolve_scenario("test5")  # arm moving, control on and off
    loggers, simulators = {}, []

    def add(builder, config, meshcat):
        saros = add_saros(builder, config, meshcat)
        for name in RECORDED_SIGNALS:
            port = saros.monitor.GetOutputPort(name)
            loggers[name] = LogVectorOutput(port, builder, config.scenario.log_period)
        return saros

    def drive(simulator, scenario, duration):
        simulators.append(simulator)
        simulator.AdvanceTo(duration)

    result, _ = execute_scenario(config, drive=drive, add=add)
    context = simulators[0].get_context()
    for name, logger in loggers.items():
        online = logger.FindLog(context)
        np.testing.assert_array_equal(online.sample_times(), result.log["time"])
        logged = result.log[name].reshape(len(result.log["time"]), -1)
        scale = np.abs(online.data()).max()
        assert scale > 0.0, name
        np.testing.assert_allclose(
            logged, online.data().T, rtol=0, atol=1e-13 * scale, err_msg=name
        )


@pytest.mark.parametrize(
    ("signal", "reference", "components", "named"),
    [
        ("attitude_angles", "", [7], r"components\[0\] = 7 is not a component of signal"),
        ("distance_error", "", [0, 1], r"components\[1\] = 1 is not a component of signal"),
        ("attitude_angles", "distance_error", [2], r"of reference 'distance_error'"),
    ],
)
def test_a_criterion_component_that_does_not_exist_is_refused_before_the_run(
    signal, reference, components, named
):
    config = resolve_scenario("test1")
    config.scenario.criteria[0].signal = signal
    config.scenario.criteria[0].reference = reference
    config.scenario.criteria[0].components = components
    with pytest.raises(ConfigError, match=named):
        run_scenario(config)
