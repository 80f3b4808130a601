"""Cooperative control, judged on what the satellite did: the attitude error
of the same reach with and without the arm's predicted reaction fed to the
attitude controller, the torque budget's retiming, and the planner's
recovery from ruckig's non-optimal profiles."""

import dataclasses

import numpy as np
import pytest

from saros_drake import ConfigError, SarosConfig, run_scenario
from saros_drake.config import JointTrajectoryConfig
from saros_drake.scenarios import execute_scenario, resolve_scenario
from saros_drake.systems.joint_trajectory import JointTrajectoryGenerator

ROBOT_ON = 2.0  # s, the reach of test6 starts here


def _peak_attitude_error(log, start=ROBOT_ON):
    error = np.abs(log["attitude_angles"] - log["attitude_command"])
    return float(error[log["time"] >= start].max())


def _impulse(log, start=ROBOT_ON):
    """∫|τ| dt and ∫τ² dt of the attitude torque as applied (held in W)."""
    time = log["time"]
    keep = time[:-1] >= start
    torque = log["actuator_torque_W"][:-1][keep]
    dt = np.diff(time)[keep]
    return float(np.sum(np.abs(torque).sum(axis=1) * dt)), float(
        np.sum((torque**2).sum(axis=1) * dt)
    )


def _test6(**attitude_control) -> SarosConfig:
    config = resolve_scenario("test6")
    config.attitude_control = dataclasses.replace(config.attitude_control, **attitude_control)
    config.scenario.criteria = []
    return config


@pytest.fixture(scope="module")
def feedback_alone():
    return run_scenario("test6").log


def test_cooperative_reach_disturbs_the_attitude_30_times_less(feedback_alone):
    """Measured: 4.0e-3 rad with feedback alone, 9.3e-6 rad cooperative
    (437×); the shipped scenario passes its own criteria too."""
    cooperative = run_scenario("test6_cooperative")
    assert cooperative.passed, [c for c in cooperative.criteria if not c.passed]
    alone, together = _peak_attitude_error(feedback_alone), _peak_attitude_error(cooperative.log)
    assert 3e-3 < alone < 6e-3
    assert together <= 2e-4
    assert alone / together >= 100.0
    # The reach itself is the same: the arm ends on the handle either way.
    assert cooperative.log["distance_error"][-1] < 1e-5
    # Cancelling the reaction as it happens costs what the reaction itself
    # integrates to; feedback alone lets the attitude wander and spends less
    # (measured: 9.64 against 8.39 N·m·s of ∫|τ|, 11.0 against 3.3 N²m²s).
    spent_alone, _ = _impulse(feedback_alone)
    spent_together, _ = _impulse(cooperative.log)
    reaction = cooperative.log["robot_torque_on_satellite"]
    time = cooperative.log["time"]
    keep = time[:-1] >= ROBOT_ON
    reaction_impulse = np.sum(np.abs(reaction[:-1][keep]).sum(axis=1) * np.diff(time)[keep])
    assert spent_together <= 1.05 * reaction_impulse
    assert spent_together <= 1.2 * spent_alone


def _reach_time(log):
    """From the robot's switch-on to the last sample 1 mm or more away."""
    far = np.flatnonzero(log["distance_error"] > 1e-3)
    return float(log["time"][far[-1] + 1] - ROBOT_ON)


def test_holding_the_attitude_costs_the_arms_momentum_and_a_slower_arm_pays_it(
    feedback_alone,
):
    """Why cancelling costs more effort than feedback alone at the same arm
    limits, and what buys it back.

    Holding the satellite still, the actuator must supply all the angular
    momentum the arm takes up and then give back: ∫|τ| is the total variation
    of that momentum. Feedback alone lets the free satellite take about a
    fifth of it (its inertia against the ensemble's; the arm's torque on a
    free satellite integrates to 7.2 N·m·s over 2-10 s, on a held one to
    9.1) and corrects the attitude it leaves. Measured: 9.64 against 8.39
    N·m·s (1.15×), no limit of the arm changed. The momentum scales with
    the arm's speed, so a cooperative arm 15 % slower spends what feedback
    alone spends (8.59, 1.02×), keeps the 480× smaller attitude error, and
    still reaches the handle 1.4 s sooner (7.5 s against 8.9 s): with the
    satellite held, dynamic correction no longer chases a target that the
    attitude error moves.
    """
    spent_alone, _ = _impulse(feedback_alone)
    full_speed = run_scenario(_test6(cooperative=True)).log
    assert 1.08 < _impulse(full_speed)[0] / spent_alone < 1.2

    config = _test6(cooperative=True)
    config.joint_trajectory.max_velocity = [0.85 * v for v in config.joint_trajectory.max_velocity]
    slower = run_scenario(config).log
    assert _impulse(slower)[0] <= 1.05 * spent_alone
    assert _peak_attitude_error(slower) <= 2e-4
    assert _reach_time(slower) < _reach_time(feedback_alone) - 1.0
    assert slower["distance_error"][-1] < 1e-5


def test_impulse_over_the_period_beats_a_sample_at_its_start(feedback_alone):
    """The mean of the coming period (what ruckig's plan knows) against the
    value at the period's start. Measured: 9.3e-6 and 2.8e-4 rad (30×; 100×
    while the plan was made anew every period, whose correction pulses a
    sample at the period's start caught worst)."""
    impulse = _peak_attitude_error(run_scenario(_test6(cooperative=True)).log)
    start = _peak_attitude_error(
        run_scenario(_test6(cooperative=True, feedforward_sampling="start")).log
    )
    assert impulse * 10.0 < start < _peak_attitude_error(feedback_alone)


@pytest.mark.parametrize("model_error", [0.1, -0.1])
def test_a_10_percent_wrong_model_still_helps_5_times(feedback_alone, model_error):
    """Measured: 4.3e-4 and 4.4e-4 rad (9×)."""
    log = run_scenario(_test6(cooperative=True, feedforward_model_error=model_error)).log
    assert _peak_attitude_error(feedback_alone) / _peak_attitude_error(log) >= 5.0


def test_a_fast_reach_is_slowed_down_so_the_actuator_never_saturates():
    """Limits 4× (v), 16× (a), 64× (j) and a 5 N·m actuator: cancelling that
    reach would need several times the actuator; the move is retimed
    (measured s = 0.30: 5.9 s instead of 4.6 s) and the torque stays below
    the budget (0.8 × 5 N·m), while feedback alone lets the attitude go."""

    def fast(config):
        config.joint_trajectory.max_velocity = [0.4] * 3
        config.joint_trajectory.max_acceleration = [0.8] * 3
        config.joint_trajectory.max_jerk = [6.4] * 3
        config.attitude_control.torque_limit = [5.0] * 3
        return config

    cooperative = run_scenario(fast(_test6(cooperative=True))).log
    alone = run_scenario(fast(_test6())).log
    scale = cooperative["trajectory_time_scale"]
    assert 0.2 < scale.min() < 0.5 and scale[-1] == 1.0
    assert np.abs(cooperative["actuator_torque"]).max() <= 0.8 * 5.0
    assert (alone["trajectory_time_scale"] == 1.0).all()

    assert _reach_time(cooperative) > 1.1 * _reach_time(alone)
    assert cooperative["distance_error"][-1] < 1e-4
    assert _peak_attitude_error(alone) > 100.0 * _peak_attitude_error(cooperative)


def test_cooperative_with_the_robot_off_changes_nothing():
    plain = run_scenario("test2").log
    config = resolve_scenario("test2")
    config.attitude_control.cooperative = True
    together = run_scenario(config).log
    np.testing.assert_array_equal(together["compensation_torque_W"], 0.0)
    np.testing.assert_allclose(together["attitude_angles"], plain["attitude_angles"], atol=1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("feedforward_model_error", float("nan")),
        ("feedforward_model_error", -1.0),
        ("feedforward_model_error", 1.5),
        ("feedforward_torque_budget", 0.0),
        ("feedforward_sampling", "middle"),
    ],
)
def test_bad_cooperative_settings_name_the_field(field, value):
    config = _test6(cooperative=True)
    setattr(config.attitude_control, field, value)
    with pytest.raises(ConfigError, match=f"attitude_control.{field}"):
        run_scenario(config)


# A state of Simulation 5 where ruckig 0.19.4 returns a valid but much longer
# profile (8.47 s) than the continuation of the plan one period earlier
# (5.87 s − 1/8 s): joint 3 is on its acceleration limit.
_FLIP = dict(
    q=[-0.03063297276478199, -0.0682959157748426, 0.07708333333333332],
    v=[-0.020251810246576015, -0.05903022287830745, 0.08750000000000001],
    a=[0.0, 0.0, 0.05],
    goal=[-0.13811286597694117, -0.3576723805580353, 0.5235791982772238],
    previous_duration=5.869800719915124,
)


def test_a_non_optimal_ruckig_profile_is_replaced():
    generator = JointTrajectoryGenerator(JointTrajectoryConfig(), [0.0, 0.0, 0.0])
    q, v, a, goal = (np.array(_FLIP[name]) for name in ("q", "v", "a", "goal"))
    raw = generator._moves.move(q, v, a, goal, generator._limits)
    assert raw.duration > 8.4  # ruckig's own answer
    moves, limits = generator._moves, generator._limits
    move, replanned = moves.plan(q, v, a, goal, limits, _FLIP["previous_duration"])
    assert replanned
    assert move.duration == pytest.approx(_FLIP["previous_duration"] - 0.125, abs=0.02)
    q1, v1, a1 = moves.step_along(move, goal, 0, limits)
    # The replacement keeps the limits (relaxed by 1e-9 only).
    assert np.all(np.abs(v1) <= 0.1 * (1 + 1e-9)) and np.all(np.abs(a1) <= 0.05 * (1 + 1e-9))
    # Without a previous plan to compare with, nothing is replaced.
    plain, plain_replanned = moves.plan(q, v, a, goal, limits, 0.0)
    assert not plain_replanned and plain.duration == raw.duration


def test_simulation5_replaces_the_flips_it_meets():
    """The shipped run meets ruckig's non-optimal profile at two samples
    (measured) and replaces both; the run still passes."""
    seen = {}

    def drive(simulator, scenario, duration):
        simulator.AdvanceTo(duration)
        generator = scenario.saros.joint_trajectory
        seen["replans"] = generator.replans(generator.GetMyContextFromRoot(simulator.get_context()))

    result, _ = execute_scenario(resolve_scenario("simulation5"), drive=drive)
    assert 1 <= seen["replans"] <= 5
    assert result.passed, [c.name for c in result.criteria if not c.passed]
