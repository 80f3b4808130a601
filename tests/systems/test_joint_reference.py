"""The servo's C++ reference: held Taylor rows in, the polynomials out, and
the feed-forwards' model checked against Drake's own forward dynamics."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from saros_drake.arm_dynamics import ArmDynamics
from saros_drake.model import make_chaser_plant
from saros_drake.systems import joint_reference
from saros_drake.systems.joint_reference import (
    POSITION_DEGREE,
    TORQUE_DEGREE,
    hermite_matrix,
    make_joint_reference,
    output_sizes,
    reference_inputs,
    taylor_weights,
)

T = 1.0 / 8.0
N = 3


def _blocks(system, context):
    y = system.get_output_port().Eval(context)
    return np.split(y, np.cumsum(output_sizes(N))[:-1])


def test_hermite_matrix_meets_both_ends():
    rng = np.random.default_rng(3)
    ends = rng.normal(size=(6, N))  # [p0; v0; a0; p1; v1; a1]
    taylor = hermite_matrix(T) @ ends
    for d in range(3):
        rows = POSITION_DEGREE + 1 - d
        np.testing.assert_allclose(taylor_weights(0.0, rows) @ taylor[d:], ends[d], atol=1e-13)
        np.testing.assert_allclose(taylor_weights(T, rows) @ taylor[d:], ends[3 + d], atol=1e-11)


def _steps_for(position, torque, monkeypatch, scale):
    monkeypatch.setattr(joint_reference, "STATE_SCALE", scale)
    system = make_joint_reference(N)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, reference_inputs(position, torque, np.zeros(24)))
    simulator = Simulator(system, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-5)
    simulator.get_mutable_integrator().set_maximum_step_size(T)
    simulator.AdvanceTo(10 * T)
    return simulator.get_integrator().get_num_steps_taken()


def test_reference_state_does_not_set_the_step(monkeypatch):
    """Unscaled, the integrator's error estimate of the reference's own
    states forces steps far below the period; scaled, it does not."""
    rng = np.random.default_rng(5)
    start = np.array([[0.2, 0.1, 0.3], [0.05, -0.02, 0.08], [0.01, 0.04, -0.05]])
    end = start + rng.uniform(-1, 1, size=(3, N)) * [[0.012], [0.006], [0.012]]
    position = hermite_matrix(T) @ np.vstack([start, end])
    torque = np.zeros((TORQUE_DEGREE + 1, N))
    scaled = _steps_for(position, torque, monkeypatch, joint_reference.STATE_SCALE)
    unscaled = _steps_for(position, torque, monkeypatch, 1.0)
    assert unscaled > 3 * scaled, (scaled, unscaled)


def test_output_is_the_held_polynomials_over_two_periods():
    """Two periods of random quintics (continuous at the joint between them)
    and cubic torques: the output at any time equals the closed form, the
    state read back at the sample carries the next period, and the
    reference's state does not drive the integrator's step (STATE_SCALE)."""
    rng = np.random.default_rng(11)
    system = make_joint_reference(N)
    context = system.CreateDefaultContext()
    simulator = Simulator(system, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-5)
    simulator.get_mutable_integrator().set_maximum_step_size(T)
    system.get_input_port().FixValue(context, np.zeros(joint_reference.input_size(N)))
    # A plan at ruckig's default limits: |v| <= 0.1, |a| <= 0.05, |j| <= 0.1.
    start = rng.uniform(-1, 1, size=(3, N)) * [[1.0], [0.1], [0.05]]
    t0 = 0.0
    for _ in range(2):
        jerk = rng.uniform(-0.1, 0.1, N)
        a1 = start[2] + jerk * T
        v1 = start[1] + (start[2] + a1) / 2.0 * T
        p1 = start[0] + start[1] * T + (2.0 * start[2] + a1) / 6.0 * T * T
        end = np.vstack([p1, v1, a1])
        position = hermite_matrix(T) @ np.vstack([start, end])
        torque = rng.normal(size=(TORQUE_DEGREE + 1, N))
        z = _blocks(system, context)[-1]
        system.get_input_port().FixValue(context, reference_inputs(position, torque, z))
        for tau in (0.0, 0.3 * T, T):
            simulator.AdvanceTo(t0 + tau)
            desired, q, v, a, tau_ff, _ = _blocks(system, context)
            expected = [
                taylor_weights(tau, POSITION_DEGREE + 1 - d) @ position[d:] for d in range(3)
            ]
            # RK3 integrates the chain exactly up to its cubic terms; what
            # is left is far below the servo's 1 mrad (measured: 2e-12 rad,
            # 4e-11 rad/s).
            np.testing.assert_allclose(desired, np.concatenate(expected[:2]), atol=1e-10)
            for got, want in zip((q, v, a), expected, strict=True):
                np.testing.assert_allclose(got, want, atol=1e-10)
            np.testing.assert_allclose(
                tau_ff, taylor_weights(tau, TORQUE_DEGREE + 1) @ torque, atol=1e-9
            )
        t0 += T
        start = end


def _drake_accelerations(X_WS, theta, theta_dot):
    """v̇(τ_j, τ_W) of Drake's own chaser plant at this state (satellite not
    turning, its CoM moving: the CoM's velocity does not matter)."""
    plant, chaser = make_chaser_plant()
    context = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(context, chaser.satellite, X_WS)
    for joint, angle in zip(chaser.joints, theta, strict=True):
        joint.set_angle(context, angle)
    plant.SetVelocities(context, np.concatenate([np.zeros(3), [0.3, -0.1, 0.2], theta_dot]))
    plant.get_actuation_input_port().FixValue(context, np.zeros(3))

    def accelerations(tau_j, tau_W):
        u = np.concatenate([tau_W, np.zeros(3), tau_j])
        plant.get_applied_generalized_force_input_port().FixValue(context, u)
        return plant.get_generalized_acceleration_output_port().Eval(context)

    return accelerations


@pytest.mark.parametrize("seed", range(5))
def test_arm_load_maps_agree_with_drake_forward_dynamics(seed):
    """τ_j from the maps gives Drake's plant exactly the asked θ̈; the
    compensation torque holds the satellite (ẇ = 0) when it does not turn,
    and with a rate only the rigid ensemble's own gyroscopic term is left."""
    rng = np.random.default_rng(seed)
    model = ArmDynamics()
    X_WS = RigidTransform(RollPitchYaw(*rng.uniform(-1, 1, 3)), rng.normal(size=3))
    theta = rng.uniform([-3, -0.4, 0.1], [3, 3, 3])
    theta_dot = rng.normal(size=3) * 0.1
    theta_ddot = rng.normal(size=3) * 0.05
    tau_W = rng.normal(size=3)
    maps = model.load_maps(X_WS, np.zeros(3), theta, theta_dot)
    accelerations = _drake_accelerations(X_WS, theta, theta_dot)
    vdot = accelerations(maps.joint_torques(theta_ddot, tau_W), tau_W)
    np.testing.assert_allclose(vdot[6:9], theta_ddot, atol=1e-12)
    compensation = maps.reaction_torque_W(theta_ddot)
    vdot = accelerations(maps.joint_torques(theta_ddot, compensation), compensation)
    np.testing.assert_allclose(vdot[0:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(vdot[6:9], theta_ddot, atol=1e-12)
    # The arm at rest relative to the satellite: nothing to cancel.
    rest = model.load_maps(X_WS, rng.normal(size=3) * 0.05, theta, np.zeros(3))
    np.testing.assert_allclose(rest.reaction_torque_W(np.zeros(3)), 0.0, atol=1e-13)


def test_arm_load_maps_parts_are_the_whole_maps_parts():
    """Asked for one part, the maps hold exactly that part of the whole (the
    same arithmetic), and the other part's use says which flag left it out."""
    model = ArmDynamics()
    args = (
        RigidTransform(RollPitchYaw(0.2, -0.1, 0.4), [0.5, 0.0, -1.0]),
        np.array([0.02, -0.01, 0.03]),
        np.array([0.4, 0.7, 1.1]),
        np.array([0.03, 0.05, -0.02]),
    )
    whole = model.load_maps(*args)
    joints = model.load_maps(*args, reaction=False)
    reaction = model.load_maps(*args, joints=False)
    for name in ("joint_inertia", "joint_bias", "joint_per_torque_W"):
        np.testing.assert_array_equal(getattr(joints, name), getattr(whole, name))
        assert getattr(reaction, name) is None
    for name in ("reaction_inertia", "reaction_bias"):
        np.testing.assert_array_equal(getattr(reaction, name), getattr(whole, name))
        assert getattr(joints, name) is None
    with pytest.raises(ValueError, match="reaction=False"):
        joints.reaction_torque_W(np.zeros(3))
    with pytest.raises(ValueError, match="joints=False"):
        reaction.joint_torques(np.zeros(3), np.zeros(3))


def test_model_error_scales_the_model_and_nothing_else():
    X_WS = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.0, 0.0, 0.0])
    args = (
        X_WS,
        np.array([0.01, 0.0, 0.02]),
        np.array([0.3, 0.6, 1.2]),
        np.array([0.05, -0.02, 0.1]),
    )
    exact, heavy = ArmDynamics().load_maps(*args), ArmDynamics(0.1).load_maps(*args)
    for name in ("joint_inertia", "joint_bias", "reaction_inertia", "reaction_bias"):
        np.testing.assert_allclose(
            getattr(heavy, name), 1.1 * getattr(exact, name), rtol=1e-12, atol=1e-12
        )
    # How a torque on the satellite reaches the joints does not depend on scale.
    np.testing.assert_allclose(heavy.joint_per_torque_W, exact.joint_per_torque_W, atol=1e-14)


def test_sizes():
    assert joint_reference.state_size(N) == (POSITION_DEGREE + TORQUE_DEGREE) * N
    assert joint_reference.input_size(N) == (POSITION_DEGREE + TORQUE_DEGREE + 2) * N
    system = make_joint_reference(N)
    assert system.get_output_port().size() == sum(output_sizes(N))
