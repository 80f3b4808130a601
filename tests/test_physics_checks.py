"""Every run checks its own physics, and the checks catch a broken model.

Each run's log carries, recomputed after the run with a model of the
chaser of its own from the logged ``plant_state`` (``scenarios.physics_checks``):

- ``momentum_balance_residual``: |h - h(0) - ∫τ_act,W dt| relative to the
  momentum the bodies carry (at least 1 N·m·s);
- ``com_drift``: ‖p_WCcm(t) - p_WCcm(0)‖ (m);
- ``robot_torque_consistency``: the satellite's Euler equation about its CoM
  with the arm's torque on it (N·m, in S).

Measured here (first 20 s of each; the shipped runs in full are in the
scenarios' YAML comments) and the negative controls, which must break the
bounds (1e-6, 1e-5 m, 1e-12 N·m) by far:

| run, 20 s | momentum | CoM (m) | consistency (N·m) | robot torque (N·m) |
|---|---|---|---|---|
| test2 (slew, h up to 15 N·m·s) | 9.7e-9 | 6.1e-9 | 4.4e-15 | 1.8 |
| test4 (control off) | 3.2e-7 | 5.6e-8 | 1.8e-15 | 2.2 |
| test6 (reach, control on) | 6.8e-7 | 3.3e-8 | 8.9e-16 | 1.9 |
| test6, τ_act,W × 1.01 before integration | 7.6e-3 | | | |
| test6, robot torque's sign flipped | | | 3.8 (= 2 × 1.9) | |
| test6, a 0.01 N·m torque on the satellite | 6.6e-2 | 3.2e-8 | 9.8e-3 | |
| test4, the same torque | 1.8e-2 | 5.6e-8 | 9.8e-3 | |

The leak is a pure torque: the CoM does not notice it, the other two do.
"""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.primitives import ConstantValueSource

from saros_drake import list_scenarios
from saros_drake.diagram import add_saros
from saros_drake.kinematics import rotation_from_attitude_angles
from saros_drake.scenarios import (
    PHYSICS_CHECKS,
    evaluate_criterion,
    execute_scenario,
    held_torque_integral,
    physics_checks,
    resolve_scenario,
    run_scenario,
    shortened,
)

DURATION = 20.0  # s of each shipped scenario, as the table above
PERIOD = 1.0 / 8.0  # the default controller period (s)
BOUNDS = {"momentum_balance_residual": 1e-6, "com_drift": 1e-5, "robot_torque_consistency": 1e-12}


def _run(name, duration=DURATION, **scenario_fields):
    config = resolve_scenario(name)
    for field_name, value in scenario_fields.items():
        setattr(config.scenario, field_name, value)
    return run_scenario(config, duration=duration)


def _criterion(config, signal):
    (criterion,) = [c for c in config.scenario.criteria if c.signal == signal]
    return criterion


def _largest(log, name):
    return float(np.max(np.abs(log[name])))


def test_every_shipped_scenario_judges_the_three_checks_at_the_same_bounds():
    for name in list_scenarios():
        config = resolve_scenario(name)
        for signal, bound in BOUNDS.items():
            criterion = _criterion(config, signal)
            assert (criterion.metric, criterion.threshold) == ("max_abs", bound), (name, signal)
            assert (criterion.start, criterion.end) == (0.0, None), (name, signal)


@pytest.mark.parametrize("name", ["test2", "test4", "test6"])
def test_shipped_scenarios_pass_their_physics_checks(name):
    result = _run(name)
    measured = {signal: _largest(result.log, signal) for signal in PHYSICS_CHECKS}
    print(f"\n{name}, {DURATION:g} s: " + ", ".join(f"{k} {v:.2g}" for k, v in measured.items()))
    for signal, bound in BOUNDS.items():
        assert measured[signal] <= bound, signal
        (judged,) = [c for c in result.criteria if c.signal == signal]
        assert judged.passed and judged.measured == measured[signal]
    # Not vacuous: the arm loads the satellite, and the momentum moves (test2
    # slews, test6 reaches with control on) or stays 0 while the arm turns
    # the satellite (test4, control off).
    assert _largest(result.log, "robot_torque_on_satellite") > 0.5
    h = np.linalg.norm(result.log["angular_momentum_W"], axis=1).max()
    if name == "test4":
        assert h < 1e-5, h
    else:
        assert h > 1.0, h


def test_the_angular_momentum_of_a_rigid_spin_is_the_ensemble_inertia_times_its_rate():
    """At t = 0 the arm is at rest on a spinning satellite: the chaser turns
    as one rigid body, so its h about W's origin is I_C w + m p_WCcm × v_WCcm
    with the monitor's ensemble inertia and CoM, against the checks' own h
    from the logged state (both from the chain of poses that
    tests/test_chain.py checks against the plant's; the momenta are checked
    against Drake's below)."""
    config = resolve_scenario("test1")
    config.initial_state.attitude = [0.3, -0.2, 0.5]
    config.initial_state.angular_velocity_S = [0.01, -0.02, 0.03]
    config.scenario.criteria = []
    log = run_scenario(config, duration=1.0).log
    R_WS = rotation_from_attitude_angles(log["attitude_angles"][0])
    w_WS_W = R_WS @ log["satellite_angular_velocity"][0]
    I_C_W = R_WS @ log["ensemble_inertia_S"][0].reshape(3, 3) @ R_WS.T
    p_WCcm = log["ensemble_com_W"][0]
    v_WCcm = np.cross(w_WS_W, p_WCcm - log["satellite_position_W"][0])
    expected = I_C_W @ w_WS_W + 580.0 * np.cross(p_WCcm, v_WCcm)  # 580 kg: the spec's mass
    np.testing.assert_allclose(log["angular_momentum_W"][0], expected, rtol=0, atol=1e-13)
    assert np.linalg.norm(expected) > 10.0


def test_held_torque_integral_integrates_the_hold_before_each_sample():
    times = np.array([0.0, 0.5, 0.75, 1.0, 2.0])
    torque = np.array([[9.0], [1.0], [2.0], [2.0], [-1.0]])  # row 0: before the run
    np.testing.assert_allclose(
        held_torque_integral(times, torque)[:, 0], [0.0, 0.5, 1.0, 1.5, 0.5], rtol=0, atol=1e-15
    )


def test_a_sample_at_a_controller_tick_holds_the_torque_before_its_update():
    """The premise of held_torque_integral, measured: with a log at T/2 the
    sample at each tick equals the one half a period before it (the torque
    held since the previous tick), not the one after it; at t = 0 the log
    shows the initial zero although control is on from t = 0."""
    log = _run("test6", 4.0, log_period=PERIOD / 2).log
    torque = log["actuator_torque_W"]
    assert np.all(torque[0] == 0.0) and np.any(torque[1] != 0.0)
    at_ticks, before, after = torque[2:-1:2], torque[1:-2:2], torque[3::2]
    np.testing.assert_array_equal(at_ticks, before)
    assert np.all(np.any(at_ticks != after, axis=1))


@pytest.mark.parametrize("log_period", [PERIOD / 2, PERIOD, 2 * PERIOD, 3 * PERIOD, 0.1])
def test_the_momentum_balance_holds_for_any_log_period(log_period):
    """The run records the applied torque at every controller tick, so the
    balance is as tight for a log finer than, equal to, coarser than or out
    of step with the controller; integrating a coarse log's own samples
    misses the holds between them."""
    log = _run("test6", 8.0, log_period=log_period).log
    residual = log["momentum_balance_residual"].max()
    own_samples_only = physics_checks(log, log["time"], log["actuator_torque_W"])
    naive = own_samples_only["momentum_balance_residual"].max()
    print(f"\nlog period {log_period:g} s: {residual:.2g} (the log's samples alone: {naive:.2g})")
    assert residual <= 1e-6  # measured 5.6e-7 (T/2) to 7.2e-7 (0.1 s)
    if log_period <= PERIOD and PERIOD % log_period == 0.0:
        # Every tick is a log sample: the log alone holds the same record.
        np.testing.assert_allclose(
            own_samples_only["actuator_impulse_W"], log["actuator_impulse_W"], rtol=0, atol=1e-14
        )
    else:
        assert naive > 1e-2  # measured 1.3e-2 (0.1 s) to 4.5e-2 (3T)


@pytest.fixture(scope="module")
def reach():
    return _run("test6")


def test_a_leak_in_the_integrated_torque_breaks_the_momentum_bound(reach):
    log = reach.log
    criterion = _criterion(reach.config, "momentum_balance_residual")
    # The default log samples every tick: its own samples are the record.
    leaked = physics_checks(log, log["time"], 1.01 * log["actuator_torque_W"])
    measured = leaked["momentum_balance_residual"].max()
    assert measured > 1e3 * criterion.threshold, measured  # measured 7.6e-3
    judged = evaluate_criterion(criterion, {**log, **leaked}, DURATION)
    assert not judged.passed


def test_a_flipped_reaction_sign_breaks_the_torque_consistency(reach):
    log = reach.log
    tau_robot = log["robot_torque_on_satellite"]
    flipped = {**log, "robot_torque_on_satellite": -tau_robot}
    checks = physics_checks(flipped, log["time"], log["actuator_torque_W"])
    # The residual becomes twice the arm's torque: of its own size.
    np.testing.assert_allclose(checks["robot_torque_consistency"], 2.0 * tau_robot, atol=1e-12)
    assert _largest(checks, "robot_torque_consistency") > 3.0  # 2 × 1.9 N·m
    criterion = _criterion(reach.config, "robot_torque_consistency")
    assert not evaluate_criterion(criterion, {**log, **checks}, DURATION).passed


def _add_leaking_saros(builder, config, meshcat):
    """SAROS with an unaccounted 0.01 N·m torque about W's z on the satellite."""
    saros = add_saros(builder, config, meshcat)
    leak = ExternallyAppliedSpatialForce()
    leak.body_index = saros.chaser.satellite.index()
    leak.p_BoBq_B = np.zeros(3)
    leak.F_Bq_W = SpatialForce(tau=[0.0, 0.0, 0.01], f=np.zeros(3))
    source = builder.AddNamedSystem("leak", ConstantValueSource(AbstractValue.Make([leak])))
    builder.Connect(source.get_output_port(), saros.plant.get_applied_spatial_force_input_port())
    return saros


@pytest.mark.parametrize("name, least", [("test6", 0.05), ("test4", 0.01)])
def test_an_unaccounted_torque_on_the_satellite_breaks_two_checks_not_the_com(name, least):
    config = shortened(resolve_scenario(name), DURATION)
    result, _ = execute_scenario(
        config,
        drive=lambda simulator, _, duration: simulator.AdvanceTo(duration),
        add=_add_leaking_saros,
    )
    log = result.log
    failed = {c.signal for c in result.criteria if not c.passed}
    assert {"momentum_balance_residual", "robot_torque_consistency"} <= failed
    # 0.01 N·m for 20 s against the few N·m·s the bodies carry; the torque
    # itself in the satellite's Euler equation; a pure torque moves no CoM.
    assert log["momentum_balance_residual"].max() > least  # 6.6e-2 and 1.8e-2
    assert 0.0095 < _largest(log, "robot_torque_consistency") <= 0.01 + 1e-12
    assert log["com_drift"].max() <= BOUNDS["com_drift"]


def test_nothing_moving_is_an_exact_zero():
    """test1: nothing acts, h stays exactly 0, and the residual is judged
    against MOMENTUM_FLOOR rather than divided by zero."""
    log = _run("test1").log
    for signal in (*PHYSICS_CHECKS, "angular_momentum_W", "actuator_impulse_W"):
        assert np.all(log[signal] == 0.0), signal


def test_the_logged_joint_acceleration_is_the_derivative_of_the_joint_rate():
    """θ̈ (the plant's generalized accelerations) against a central finite
    difference of θ̇, logged at 1/256 s over the first 20 s of test6's reach.
    Needs a servo that follows a smooth plan: measured correlation 0.999998
    or more per joint, RMS difference 1.8e-5 to 3.9e-5 rad/s² (θ̈ itself
    7.5e-3 to 2.0e-2 RMS). The generator before the plan's polynomial
    reference (7e7501f) stepped the servo's reference at 8 Hz, and θ̈ jumped
    with it: correlation 0.957, RMS difference 1.5e-2 rad/s²."""
    log = _run("test6", log_period=1.0 / 256.0).log
    t, rate, acceleration = log["time"], log["joint_velocities"], log["joint_accelerations"]
    difference = (rate[2:] - rate[:-2]) / (t[2:] - t[:-2])[:, None]
    acceleration = acceleration[1:-1]
    for joint in range(3):
        correlation = np.corrcoef(difference[:, joint], acceleration[:, joint])[0, 1]
        rms = np.sqrt(np.mean((difference[:, joint] - acceleration[:, joint]) ** 2))
        print(f"\njoint {joint + 1}: correlation {correlation:.6f}, RMS difference {rms:.2g}")
        assert correlation > 0.99
        assert rms < 4e-4  # rad/s², 10 times the worst measured


def test_angular_momenta_equal_the_plants_spatial_momentum():
    """The checks' momenta, vectorised over a log's rows, against Drake's
    spatial momentum of a plant with the same bodies, row by row: the
    ensemble's and the satellite's own, with a study's dispersed inertias."""
    from pydrake.multibody.tree import SpatialInertia

    from saros_drake.model import make_chaser_plant
    from saros_drake.scenarios.physics import angular_momenta

    plant, chaser = make_chaser_plant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    M_BBo_B = []
    for body in chaser.bodies:
        M = body.default_spatial_inertia()
        p_BoBcm_B = M.get_com() + rng.uniform(-0.05, 0.05, 3)
        I_BBcm_B = M.Shift(M.get_com()).CalcRotationalInertia()
        dispersed = SpatialInertia.MakeFromCentralInertia(
            M.get_mass() * 1.07, p_BoBcm_B, I_BBcm_B * 0.93
        )
        body.SetSpatialInertiaInBodyFrame(context, dispersed)
        M_BBo_B.append(dispersed)
    states = np.tile(plant.GetPositionsAndVelocities(context), (20, 1))
    quaternions = rng.normal(size=(20, 4))
    states[:, :4] = quaternions / np.linalg.norm(quaternions, axis=1)[:, None]
    states[:, 4:10] = rng.uniform(-2.0, 2.0, size=(20, 6))
    states[:, 10:] = rng.uniform(-0.3, 0.3, size=(20, 9))
    h_B_W = angular_momenta(states, M_BBo_B)
    satellite = chaser.satellite
    for state, h in zip(states, h_B_W, strict=True):
        plant.SetPositionsAndVelocities(context, state)
        truth = plant.CalcSpatialMomentumInWorldAboutPoint(
            context, [chaser.model_instance], np.zeros(3)
        ).rotational()
        np.testing.assert_allclose(h.sum(axis=0), truth, atol=1e-12 * np.abs(truth).max())
        X_WS = plant.EvalBodyPoseInWorld(context, satellite)
        L_WSo_W = M_BBo_B[0].ReExpress(X_WS.rotation()) * plant.EvalBodySpatialVelocityInWorld(
            context, satellite
        )
        L_WWo_W = L_WSo_W.Shift(-X_WS.translation())
        np.testing.assert_allclose(h[0], L_WWo_W.rotational(), atol=1e-12 * np.abs(truth).max())
