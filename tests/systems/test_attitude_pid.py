"""AttitudePid: one discrete update against hand computations, and a closed loop
against closed-form responses.

Closed loop (test_step_matches_*): a single free rigid body, inertia
diag(450, 500, 550) kg·m², zero gravity, continuous-time plant (RK3, max step
T = the default period, 1/8 s, accuracy 1e-6), driven by the PID's
``spatial_force``; a 10° step about y (J = 500 kg·m²). Measured on drake
1.51.1 (py3.11) and 1.58 (py3.12):

- ki = 0, kp = 45, kd = 280 (ζ = 0.933) and kd = 300 (ζ = 1): the
  sampled pitch equals the exact sampled-data recursion of the 8 Hz
  zero-order hold to 7e-12 rad, and differs from the continuous PD response
  by 0.75 % (ζ = 0.933) and 0.72 % (ζ = 1) of the step. That difference is
  the hold's half-period delay: (T/2) max|θ'| = 0.0625 s × 0.020 rad/s =
  0.73 % of the step. The other two axes stay exactly 0. (At 16 Hz: 0.37 %
  and 0.36 %, half as much.)
- ki = 1 and no integral band: overshoot 11.2 %, 2 % settling 91.9 s, peak
  torque 7.85 N·m. The integral of the error over a step response is
  exactly zero with integral action, so the 6.2 rad·s·(step) that the PD
  part accumulates must come back as overshoot, through the slow pole at
  -0.026 rad/s. With ki = 0.1 the same run gives 1.4 %, 15.6 s and 7.85
  N·m; with the defaults (ki = 0.1 within a 0.5° band) 0.05 %, 16.9 s.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, RotationalInertia, SpatialInertia
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from saros_drake.config import AttitudeControlConfig
from saros_drake.kinematics import attitude_angles, rotation_from_attitude_angles
from saros_drake.systems.attitude_pid import AttitudePid, rotation_vector

BODY = BodyIndex(7)
# Gains for the one-update tests: small enough that most axes do not saturate.
HAND = AttitudeControlConfig(
    period=1.0 / 16.0,
    kp=[4.0, 5.0, 6.0],
    ki=[0.5, 1.0, 2.0],
    kd=[100.0, 200.0, 300.0],
    torque_limit=[20.0, 20.0, 20.0],
    integral_limit=[2.0, 2.0, 2.0],
    integral_band=[4.0, 4.0, 4.0],  # wider than any error: always integrate
)


def _pose(angles) -> RigidTransform:
    return RigidTransform(RotationMatrix(rotation_from_attitude_angles(angles)), [1, 2, 3])


def _log_by_hand(R: np.ndarray) -> np.ndarray:
    """Rotation vector from the trace and the skew part (0 < angle < π)."""
    angle = np.arccos((np.trace(R) - 1.0) / 2.0)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return angle * axis / (2.0 * np.sin(angle))


def _exp(r: np.ndarray) -> np.ndarray:
    """Rodrigues' formula."""
    angle = np.linalg.norm(r)
    k = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]]) / angle
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _system(config=HAND):
    pid = AttitudePid(config, BODY)
    return pid, pid.CreateDefaultContext()


def _fix(pid, context, *, X_WS=None, w=(0, 0, 0), command=(0, 0, 0), enable=1.0, ff=None):
    pid.GetInputPort("X_WS").FixValue(context, X_WS if X_WS is not None else RigidTransform())
    pid.GetInputPort("w_WS_S").FixValue(context, np.asarray(w, float))
    pid.GetInputPort("attitude_command").FixValue(context, np.asarray(command, float))
    pid.GetInputPort("enable").FixValue(context, [enable])
    if ff is not None:
        pid.GetInputPort("feedforward_torque_S").FixValue(context, np.asarray(ff, float))


def _state(integral=(0, 0, 0), enabled=1.0, torque_S=(0, 0, 0), torque_W=(0, 0, 0)):
    """The four discrete state groups as one flat vector (10)."""
    return np.r_[integral, enabled, torque_S, torque_W].astype(float)


def _groups(flat):
    return np.split(np.asarray(flat, dtype=float), np.cumsum(AttitudePid.GROUP_SIZES)[:-1])


def _set_state(context, flat) -> None:
    for group, value in enumerate(_groups(flat)):
        context.SetDiscreteState(group, value)


def _update(pid, context) -> np.ndarray:
    """One periodic discrete update, written back into the context; the new
    state as one flat vector (see _state)."""
    values = pid.EvalUniquePeriodicDiscreteUpdate(context)
    x = np.concatenate([values.get_vector(i).value() for i in range(values.num_groups())])
    _set_state(context, x)
    return x


def _outputs(pid, context):
    return (
        pid.GetOutputPort("torque_S").Eval(context).copy(),
        pid.GetOutputPort("integral").Eval(context).copy(),
        pid.GetOutputPort("spatial_force").Eval(context),
    )


def test_ports_and_state_layout():
    pid, context = _system()
    names = [pid.get_input_port(i).get_name() for i in range(pid.num_input_ports())]
    assert names == [
        "X_WS",
        "w_WS_S",
        "attitude_command",
        "enable",
        "feedforward_torque_S",
        "compensation_torque_S",
    ]
    names = [pid.get_output_port(i).get_name() for i in range(pid.num_output_ports())]
    assert names == ["torque_S", "torque_W", "spatial_force", "integral", "feedback_torque_W"]
    assert context.num_discrete_state_groups() == 4
    assert [context.get_discrete_state(i).size() for i in range(4)] == [3, 1, 3, 3]
    assert pid.period == 1.0 / 16.0
    # The held outputs come from the discrete state alone: no direct
    # feedthrough. The law's own torque of this instant depends on every
    # input but the compensation (which is computed from it).
    feedback = pid.GetOutputPort("feedback_torque_W").get_index()
    compensation = pid.GetInputPort("compensation_torque_S").get_index()
    for i in range(pid.num_input_ports()):
        for j in range(pid.num_output_ports()):
            expected = j == feedback and i != compensation
            assert pid.HasDirectFeedthrough(i, j) == expected, (i, j)
    timing = pid.GetUniquePeriodicDiscreteUpdateAttribute()
    assert (timing.period_sec(), timing.offset_sec()) == (1.0 / 16.0, 0.0)


def test_config_is_copied_not_mutated():
    config = AttitudeControlConfig()
    before = dataclasses.asdict(config)
    pid, context = _system(config)
    config.kp[0] = 1e6  # a later edit must not reach the built system
    assert dataclasses.asdict(AttitudeControlConfig()) == before
    _fix(pid, context, command=(0.1, 0.0, 0.0))
    x = _update(pid, context)
    assert x[4] == pytest.approx(45.0 * 0.1, rel=1e-12)


def test_rotation_vector_is_robust_near_zero_and_pi():
    axis = np.array([2.0, -3.0, 6.0]) / 7.0
    for angle in (1e-12, 1e-7, 0.5, 2.0, np.pi - 1e-7, np.pi - 1e-12):
        r = rotation_vector(RotationMatrix(_exp(angle * axis)))
        assert np.linalg.norm(r - angle * axis) <= 1e-9 * max(angle, 1e-3)
    assert np.array_equal(rotation_vector(RotationMatrix()), np.zeros(3))
    # At exactly π the sign of the axis is arbitrary; the angle is not.
    r = rotation_vector(RotationMatrix(2.0 * np.outer(axis, axis) - np.eye(3)))
    assert np.linalg.norm(r) == pytest.approx(np.pi, abs=1e-12)
    assert abs(abs(r @ axis) - np.pi) < 1e-12


def test_one_update_equals_hand_computation_at_large_angle():
    angles_S = np.array([0.2, -0.1, 0.3])
    angles_C = np.array([0.9, -0.6, 1.2])
    X_WS = _pose(angles_S)
    w = np.array([0.01, -0.02, 0.005])
    integral = np.array([0.3, -0.2, 0.1])
    pid, context = _system()
    _fix(pid, context, X_WS=X_WS, w=w, command=angles_C)
    _set_state(context, _state(integral))

    R_SC = X_WS.rotation().matrix().T @ rotation_from_attitude_angles(angles_C)
    e = _log_by_hand(R_SC)
    # The rotation vector is not the difference of the 1-2-3 angles here.
    assert np.abs(e - (angles_C - angles_S)).max() > 0.1
    assert np.allclose(_exp(e), R_SC, atol=1e-12)
    np.testing.assert_allclose(pid.attitude_error(X_WS, angles_C), e, atol=1e-12)

    torque = np.array([4.0, 5.0, 6.0]) * e + np.array([0.5, 1.0, 2.0]) * integral
    torque -= np.array([100.0, 200.0, 300.0]) * w
    assert np.all(np.abs(torque) < 20.0)  # no axis saturates in this case
    x = _update(pid, context)
    np.testing.assert_allclose(x[4:7], torque, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(x[0:3], integral + e / 16.0, rtol=1e-12, atol=1e-15)
    assert x[3] == 1.0
    np.testing.assert_allclose(x[7:10], X_WS.rotation().matrix() @ torque, atol=1e-12)
    torque_S, integral_out, _ = _outputs(pid, context)
    np.testing.assert_array_equal(torque_S, x[4:7])
    np.testing.assert_array_equal(integral_out, x[0:3])


def test_one_update_with_one_axis_saturated():
    # Same pose and command, but y limited to 0.1 N·m: its demand is -0.27.
    config = dataclasses.replace(HAND, torque_limit=[20.0, 0.1, 20.0])
    angles_C = np.array([0.9, -0.6, 1.2])
    X_WS = _pose([0.2, -0.1, 0.3])
    w = np.array([0.01, -0.02, 0.005])
    integral = np.array([0.3, -0.2, 0.1])
    pid, context = _system(config)
    _fix(pid, context, X_WS=X_WS, w=w, command=angles_C)
    _set_state(context, _state(integral))
    e = _log_by_hand(X_WS.rotation().matrix().T @ rotation_from_attitude_angles(angles_C))
    demand = np.array([4.0, 5.0, 6.0]) * e + np.array([0.5, 1.0, 2.0]) * integral
    demand -= np.array([100.0, 200.0, 300.0]) * w
    assert demand[1] < -0.1 and e[1] < 0.0  # saturated in the direction of e
    x = _update(pid, context)
    np.testing.assert_allclose(x[4:7], [demand[0], -0.1, demand[2]], rtol=1e-12)
    assert x[5] == -0.1
    # x and z integrate; y, saturated towards its error, keeps its integral.
    np.testing.assert_allclose(
        x[0:3],
        [integral[0] + e[0] / 16, integral[1], integral[2] + e[2] / 16],
        rtol=1e-12,
    )


def test_small_angle_error_equals_attitude_angle_difference():
    angles_S = np.array([0.002, -0.001, 0.003])
    delta = np.array([0.001, 0.002, -0.0015])
    pid, context = _system()
    e = pid.attitude_error(_pose(angles_S), angles_S + delta)
    # Second order: |e - Δθ| ≲ |θ| |Δθ| = 1.7e-5 rad; measured 5.0e-6 rad.
    bound = np.linalg.norm(delta) * (np.linalg.norm(angles_S) + np.linalg.norm(delta))
    assert np.linalg.norm(e - delta) < bound
    # ... and exactly the angle for a single-axis command from the identity.
    for axis in range(3):
        command = np.zeros(3)
        command[axis] = 0.3
        np.testing.assert_allclose(
            pid.attitude_error(RigidTransform(), command), command, atol=1e-15
        )


def test_rising_edge_resets_integral_and_disabled_torque_is_zero():
    pid, context = _system()
    command, w = np.array([0.05, -0.04, 0.03]), np.array([0.001, 0.002, -0.001])
    e = _log_by_hand(rotation_from_attitude_angles(command))
    _fix(pid, context, command=command, w=w, enable=0.0)
    _set_state(context, _state([0.5, -0.5, 1.0], 1.0, [3, 2, 1], [3, 2, 1]))
    x = _update(pid, context)
    np.testing.assert_array_equal(x, np.zeros(10))
    torque_S, integral, forces = _outputs(pid, context)
    np.testing.assert_array_equal(torque_S, np.zeros(3))
    np.testing.assert_array_equal(integral, np.zeros(3))
    np.testing.assert_array_equal(forces[0].F_Bq_W.rotational(), np.zeros(3))
    # Disabled for many samples: still exactly zero.
    for _ in range(20):
        np.testing.assert_array_equal(_update(pid, context), np.zeros(10))
    # A stale integral with enable previously off: the rising edge ignores it.
    _set_state(context, _state([0.5, -0.5, 1.0], 0.0))
    pid.GetInputPort("enable").FixValue(context, [1.0])
    x = _update(pid, context)
    kp, kd = np.array([4.0, 5.0, 6.0]), np.array([100.0, 200.0, 300.0])
    np.testing.assert_allclose(x[4:7], kp * e - kd * w, rtol=1e-9)
    np.testing.assert_allclose(x[0:3], e / 16.0, rtol=1e-9)
    # Without an edge (enable stays on) the integral is used and accumulates.
    x2 = _update(pid, context)
    np.testing.assert_allclose(
        x2[4:7], kp * e + np.array([0.5, 1.0, 2.0]) * e / 16 - kd * w, rtol=1e-9
    )
    np.testing.assert_allclose(x2[0:3], 2 * e / 16.0, rtol=1e-9)
    # enable = 0.5 counts as off.
    pid.GetInputPort("enable").FixValue(context, [0.5])
    np.testing.assert_array_equal(_update(pid, context), np.zeros(10))


def test_saturation_and_anti_windup():
    # kp 45, ki 1, kd 280, limit 20 N·m, I ≤ 2 rad·s
    config = AttitudeControlConfig(ki=[1.0, 1.0, 1.0], integral_band=[4.0, 4.0, 4.0])
    r = np.array([-1.2, 0.01, 1.6])  # |r| = 2 rad: x and z demand ±54, ±72 N·m
    command = attitude_angles(_exp(r))
    pid, context = _system(config)
    _fix(pid, context, command=command)
    start = np.array([0.3, 1.99, -0.4])
    _set_state(context, _state(start))
    np.testing.assert_allclose(pid.attitude_error(RigidTransform(), command), r, atol=1e-12)
    for _ in range(200):  # 200 samples of a constant huge error
        x = _update(pid, context)
        np.testing.assert_array_equal(x[[4, 6]], [-20.0, 20.0])  # clipped exactly
        np.testing.assert_array_equal(x[[0, 2]], start[[0, 2]])  # no wind-up
    # y (0.45 + I_y N·m, unsaturated) integrates and stops at the clamp.
    assert x[1] == 2.0
    assert x[5] == pytest.approx(45.0 * 0.01 + 2.0, rel=1e-9)
    # Saturated *against* its error, an axis keeps integrating (unwinding):
    # x error -0.01 rad, but w_x = -0.5 rad/s makes the demand +139.6 N·m.
    pid2, context2 = _system(config)
    _fix(pid2, context2, command=[-0.01, 0, 0], w=[-0.5, 0, 0])
    _set_state(context2, _state([1.0, 0, 0]))
    x = _update(pid2, context2)
    assert x[4] == 20.0
    assert x[0] == pytest.approx(1.0 - 0.01 * config.period, rel=1e-9)


def test_feedforward_unconnected_is_zero_and_connected_adds():
    angles_C = np.array([0.02, -0.01, 0.03])
    w = np.array([0.001, 0.0, -0.002])
    pid, context = _system()
    _fix(pid, context, command=angles_C, w=w)
    assert not pid.GetInputPort("feedforward_torque_S").HasValue(context)
    without = _update(pid, context)
    ff = np.array([1.5, -2.5, 0.25])
    pid2, context2 = _system()
    _fix(pid2, context2, command=angles_C, w=w, ff=ff)
    with_ff = _update(pid2, context2)
    np.testing.assert_allclose(with_ff[4:7] - without[4:7], ff, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(with_ff[0:3], without[0:3])
    pid3, context3 = _system()
    _fix(pid3, context3, command=angles_C, w=w, ff=[0, 0, 0])
    np.testing.assert_array_equal(_update(pid3, context3), without)
    # The feed-forward is saturated with the rest.
    pid4, context4 = _system()
    _fix(pid4, context4, command=angles_C, w=w, ff=[100.0, -100.0, 0.0])
    x = _update(pid4, context4)
    np.testing.assert_array_equal(x[4:6], [20.0, -20.0])


def test_compensation_adds_before_saturation_and_feedback_torque_excludes_it():
    """The cooperative compensation is added like a feed-forward (before the
    saturation); ``feedback_torque_W`` is, at the same instant, what the law
    alone will apply: R_WS sat(demand) without the compensation."""
    X_WS = RigidTransform(RotationMatrix.MakeZRotation(0.4), [1.0, 2.0, 3.0])
    angles_C = np.array([0.02, -0.01, 0.03])
    w = np.array([0.001, 0.0, -0.002])
    pid, context = _system()
    _fix(pid, context, X_WS=X_WS, command=angles_C, w=w)
    feedback_W = pid.GetOutputPort("feedback_torque_W").Eval(context).copy()
    without = _update(pid, context)
    # Without compensation the held torque is exactly the law's own.
    np.testing.assert_allclose(without[7:10], feedback_W, rtol=0, atol=1e-15)
    compensation = np.array([0.5, -1.0, 30.0])
    pid2, context2 = _system()
    _fix(pid2, context2, X_WS=X_WS, command=angles_C, w=w)
    pid2.GetInputPort("compensation_torque_S").FixValue(context2, compensation)
    np.testing.assert_array_equal(
        pid2.GetOutputPort("feedback_torque_W").Eval(context2), feedback_W
    )
    with_compensation = _update(pid2, context2)
    expected_S = np.clip(without[4:7] + compensation, -20.0, 20.0)
    np.testing.assert_allclose(with_compensation[4:7], expected_S, rtol=1e-12, atol=1e-14)
    assert with_compensation[6] == 20.0  # saturated with it
    np.testing.assert_allclose(
        with_compensation[7:10], X_WS.rotation().matrix() @ expected_S, rtol=1e-12, atol=1e-14
    )
    # Disabled: the law demands nothing.
    pid3, context3 = _system()
    _fix(pid3, context3, X_WS=X_WS, command=angles_C, w=w, enable=0.0)
    assert not pid3.GetOutputPort("feedback_torque_W").Eval(context3).any()


def test_spatial_force_is_pure_torque_in_W_at_body_origin():
    X_WS = _pose([0.4, -0.3, 1.1])
    pid, context = _system()
    _fix(pid, context, X_WS=X_WS, command=[0.5, 0.3, 1.3], w=[0.01, 0.02, -0.01])
    _update(pid, context)
    torque_S, _, forces = _outputs(pid, context)
    assert len(forces) == 1
    (force,) = forces
    assert force.body_index == BODY
    np.testing.assert_array_equal(force.p_BoBq_B, np.zeros(3))
    np.testing.assert_array_equal(force.F_Bq_W.translational(), np.zeros(3))
    np.testing.assert_allclose(
        force.F_Bq_W.rotational(), X_WS.rotation().matrix() @ torque_S, atol=1e-13
    )
    assert np.linalg.norm(torque_S) > 1.0
    # Held: a new pose without a sample changes nothing.
    pid.GetInputPort("X_WS").FixValue(context, RigidTransform())
    np.testing.assert_array_equal(
        pid.GetOutputPort("spatial_force").Eval(context)[0].F_Bq_W.rotational(),
        force.F_Bq_W.rotational(),
    )


# --- closed loop on one free rigid body --------------------------------------

J = 500.0  # kg·m², about the y axis of the test body
STEP = np.deg2rad(10.0)
T = AttitudeControlConfig().period  # the default sample period


class _BodyState(LeafSystem):
    """X_WS and w_WS_S of one body, picked from the plant's body outputs."""

    def __init__(self, index: BodyIndex):
        super().__init__()
        self._index = int(index)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self.DeclareAbstractOutputPort(
            "X_WS", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose
        )
        self.DeclareVectorOutputPort("w_WS_S", 3, self._calc_rate)

    def _calc_pose(self, context, output):
        output.set_value(self._poses.Eval(context)[self._index])

    def _calc_rate(self, context, output):
        R_WS = self._poses.Eval(context)[self._index].rotation()
        w_WS_W = self._velocities.Eval(context)[self._index].rotational()
        output.SetFromVector(R_WS.inverse().multiply(w_WS_W))


def _closed_loop_step(config, duration):
    """Pitch (rad), torque_S (N·m) every T for a 10° pitch step from rest."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    body = plant.AddRigidBody(
        "body",
        SpatialInertia.MakeFromCentralInertia(
            100.0, np.zeros(3), RotationalInertia(450.0, J, 550.0)
        ),
    )
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    measure = builder.AddSystem(_BodyState(body.index()))
    builder.Connect(plant.get_body_poses_output_port(), measure.get_input_port(0))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), measure.get_input_port(1))
    pid = builder.AddSystem(AttitudePid(config, body.index()))
    builder.Connect(measure.GetOutputPort("X_WS"), pid.GetInputPort("X_WS"))
    builder.Connect(measure.GetOutputPort("w_WS_S"), pid.GetInputPort("w_WS_S"))
    command = builder.AddSystem(ConstantVectorSource([0.0, STEP, 0.0]))
    builder.Connect(command.get_output_port(), pid.GetInputPort("attitude_command"))
    enable = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(enable.get_output_port(), pid.GetInputPort("enable"))
    builder.Connect(
        pid.GetOutputPort("spatial_force"), plant.get_applied_spatial_force_input_port()
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta3",
            max_step_size=T,
            accuracy=1e-6,
            use_error_control=True,
        ),
        simulator,
    )
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    pid_context = pid.GetMyContextFromRoot(context)
    simulator.Initialize()
    angles, torques = [], []
    for k in range(round(duration / T) + 1):
        simulator.AdvanceTo(k * T)
        R_WS = plant.EvalBodyPoseInWorld(plant_context, body).rotation().matrix()
        angles.append(attitude_angles(R_WS))
        torques.append(pid.GetOutputPort("torque_S").Eval(pid_context).copy())
    return np.arange(len(angles)) * T, np.array(angles), np.array(torques)


def _pd_response(t, kp, kd):
    """θ(t) of J θ'' = kp (θc - θ) - kd θ' from rest, θc = STEP."""
    wn = np.sqrt(kp / J)
    zeta = kd / (2.0 * np.sqrt(kp * J))
    if zeta < 1.0:
        wd = wn * np.sqrt(1.0 - zeta**2)
        shape = np.cos(wd * t) + zeta / np.sqrt(1.0 - zeta**2) * np.sin(wd * t)
        return STEP * (1.0 - np.exp(-zeta * wn * t) * shape)
    assert zeta == pytest.approx(1.0)
    return STEP * (1.0 - np.exp(-wn * t) * (1.0 + wn * t))


def _sampled_pd_response(n, kp, kd):
    """The exact response when the torque is held over each period T."""
    theta, rate, out = 0.0, 0.0, [0.0]
    for _ in range(n):
        torque = kp * (STEP - theta) - kd * rate
        theta += T * rate + T * T * torque / (2.0 * J)
        rate += T * torque / J
        out.append(theta)
    return np.array(out)


@pytest.mark.parametrize("kd", [280.0, 300.0], ids=["zeta_0.933", "critical"])
def test_step_matches_closed_form_pd_response(kd):
    config = AttitudeControlConfig(ki=[0.0] * 3, kd=[kd] * 3)
    t, angles, torques = _closed_loop_step(config, duration=60.0)
    pitch = angles[:, 1]
    np.testing.assert_array_equal(angles[:, [0, 2]], 0.0)  # a single-axis motion
    # Exact against the sampled-data recursion (measured 4e-13 rad).
    np.testing.assert_allclose(pitch, _sampled_pd_response(len(t) - 1, 45.0, kd), atol=1e-9)
    # Against the continuous PD: the hold delays the torque by T/2 on
    # average, so θ lags by about (T/2) max|θ'|.
    rate = np.gradient(pitch, t)
    lag = T / 2.0 * np.abs(rate).max()
    deviation = np.abs(pitch - _pd_response(t, 45.0, kd)).max()
    print(f"kd {kd}: deviation from the continuous PD {deviation / STEP:.2%} of the step")
    assert deviation == pytest.approx(lag, rel=0.1)
    assert deviation < 0.01 * STEP
    assert np.abs(torques).max() == pytest.approx(45.0 * STEP, rel=1e-12)


def _step_metrics(config):
    t, angles, torques = _closed_loop_step(config, duration=120.0)
    pitch = angles[:, 1]
    overshoot = max(0.0, pitch.max() - STEP) / STEP
    outside = np.nonzero(np.abs(pitch - STEP) > 0.02 * STEP)[0]
    settling = t[outside[-1] + 1] if len(outside) else 0.0
    # Settled only if the log ends inside the band.
    settled = len(outside) == 0 or outside[-1] + 1 < len(t)
    return settling, overshoot, np.abs(torques).max(axis=0), settled


def test_default_gains_settle_a_10_degree_step():
    """Measured with ki = 1 and no integral band: settling 91.9 s, overshoot
    11.2 % -> fails; with the defaults (ki = 0.1, band 0.5°) it passes."""
    config = AttitudeControlConfig()
    settling, overshoot, peak, settled = _step_metrics(config)
    summary = (
        f"defaults kp {config.kp[1]} ki {config.ki[1]} kd {config.kd[1]}: 2 % settling "
        f"{settling:.2f} s, overshoot {overshoot:.1%}, peak torque {peak.max():.2f} N·m"
    )
    assert settled, summary
    assert settling < 60.0, summary
    assert overshoot < 0.10, summary
    assert np.all(peak <= np.array(config.torque_limit)), summary


def test_integral_band_keeps_large_errors_out_of_the_integral():
    config = AttitudeControlConfig(integral_band=[0.01, 0.01, 0.01])
    pid, context = _system(config)
    # 0.2 rad about x (outside the band), 0.005 rad about y (inside).
    _fix(pid, context, command=[0.2, 0.005, 0.0])
    _set_state(context, _state(np.zeros(3), enabled=1.0))
    x = _update(pid, context)
    error = pid.attitude_error(RigidTransform(), [0.2, 0.005, 0.0])
    assert x[0] == 0.0
    assert x[1] == pytest.approx(error[1] * config.period, rel=1e-12)
