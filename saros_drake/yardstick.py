"""The speed yardstick: a scenario as the plain loop a user might write
without a Drake diagram (``saros bench --yardstick``).

Issue #10 asks that the diagram not be slower than what a user writes in an
afternoon: pinocchio's ABA for the chaser, scipy's RK23 (rtol = atol =
1e-6) between the controllers' samples, and the same controllers. This
module is that loop, kept in the repository so that the two run in the same
minutes (this VM's speed moves by more than most changes do).

"The same controllers" are ours, unchanged: the attitude PID and the joint
trajectory generator are driven by hand at every sample (their inputs fixed,
their periodic update evaluated, the result written back), in contexts of
their own, as the diagram's discrete updates are; the scenario's commands
come from its sequencer at the sample's time. Between samples the loop
integrates, in numpy, what the diagram's C++ systems do at every integrator
stage: the plant (pinocchio's ABA on a model read from the plant's own
parameters), the servo's reference (the generator's Taylor rows evaluated
in closed form, where the diagram integrates them in a LinearSystem), the
servo's PID with its integral, the feed-forward, the torque limit, and the
attitude torque held in W. It logs the plant's state at every sample and
computes none of the diagram's physics checks (momentum, CoM drift, torque
consistency), so it does less per sample than ``saros run``.

Only the loop's time is measured: from the initial state to the scenario's
end. ``saros run``'s wall time runs from ``Initialize`` to the assembled log,
its physics checks included (≈ 1 % of Simulation 5's); building the model
and the controllers is counted in neither.

The loop needs pinocchio (``pin``) and scipy, which the package itself does
not: they come with the ``yardstick`` extra (and the ``test`` extra).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from saros_drake.config import SarosConfig, validate_config
from saros_drake.diagram import add_chaser_and_target, make_joint_trajectory, set_initial_state
from saros_drake.kinematics import instance_of, positive_number
from saros_drake.systems import joint_reference
from saros_drake.systems.attitude_pid import AttitudePid
from saros_drake.systems.sequencer import scenario_sequencer

#: scipy's RK23 tolerances of the issue's loop (relative and absolute).
TOLERANCE = 1e-6
_NUM_JOINTS = 3


def available() -> str:
    """Why the loop cannot run here (one line), or "" when it can."""
    missing = []
    for module, package in (("pinocchio", "pin"), ("scipy", "scipy")):
        try:
            __import__(module)
        except ImportError:
            missing.append(package)
    if missing:
        return (
            f"the yardstick loop needs {' and '.join(missing)}: "
            "pip install 'saros-drake[yardstick]'"
        )
    return ""


@dataclass(frozen=True)
class TimedRun:
    """One timed run that logs the plant's state at the samples and nothing
    else: the loop's (:func:`run_loop`), or the diagram's that logs the same
    (``saros_drake.bench.run_state_logged``)."""

    #: Simulated time (s) and the run's wall time (s).
    simulated: float
    wall_time: float
    #: Integrator steps and right-hand-side (derivative) evaluations.
    steps: int
    evaluations: int
    #: Sample times (s) and the plant's state there in Drake's layout
    #: [quaternion wxyz; p_WS; θ; w_WS_W; v_WS_W; θ̇] (one row per sample).
    times: np.ndarray
    plant_states: np.ndarray

    @property
    def speed(self) -> float:
        return self.simulated / self.wall_time


class _Chaser:
    """pinocchio's model of the chaser, read from a finalized Drake plant's
    parameters: the free-flying satellite (its body origin is its CoM) and
    the three revolute joints, in the plant's order."""

    def __init__(self, plant, chaser):
        import pinocchio as pin

        context = plant.CreateDefaultContext()
        model = pin.Model()
        model.gravity = pin.Motion.Zero()  # the chaser is in free fall
        parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "satellite")
        bodies = list(chaser.bodies)
        self._append(pin, model, parent, bodies[0], context)
        for joint, body in zip(chaser.joints, bodies[1:], strict=True):
            X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
            X_BM = joint.frame_on_child().GetFixedPoseInBodyFrame()
            if not X_BM.IsExactlyIdentity():
                raise ValueError(f"{joint.name()}: a child frame offset is not supported")
            parent = model.addJoint(
                parent,
                pin.JointModelRevoluteUnaligned(np.asarray(joint.revolute_axis(), float)),
                pin.SE3(X_PF.rotation().matrix(), X_PF.translation()),
                joint.name(),
            )
            self._append(pin, model, parent, body, context)
        self.model, self.data = model, model.createData()
        self.aba = pin.aba
        # R of a unit quaternion (x, y, z, w): pinocchio's, the cheapest
        # at hand (≈ 2.1 µs, numpy on floats ≈ 3.2).
        self.rotation = lambda xyzw: pin.Quaternion(xyzw).toRotationMatrix()

    @staticmethod
    def _append(pin, model, joint_id, body, context):
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(context)
        p_BoBcm_B = M_BBo_B.get_com()
        # pinocchio's inertia is about the CoM.
        I_BBcm_B = M_BBo_B.Shift(p_BoBcm_B).CalcRotationalInertia().CopyToFullMatrix3()
        model.appendBodyToJoint(
            joint_id, pin.Inertia(M_BBo_B.get_mass(), p_BoBcm_B, I_BBcm_B), pin.SE3.Identity()
        )


def _quaternion_rate(x, y, z, w, wx, wy, wz):
    """dq/dt = q ⊗ (0, ω_S) / 2 for q = (x, y, z, w) and the body rate ω_S."""
    return (
        0.5 * (w * wx + y * wz - z * wy),
        0.5 * (w * wy + z * wx - x * wz),
        0.5 * (w * wz + x * wy - y * wx),
        -0.5 * (x * wx + y * wy + z * wz),
    )


def check(config: SarosConfig) -> SarosConfig:
    """A validated copy of ``config`` if the loop can run it, else one
    ValueError naming what it cannot (TypeError if it is not a SarosConfig):
    the loop restarts RK23 at every sample, so both controllers must share
    one period and the scenario must last a whole number of them."""
    config = validate_config(copy.deepcopy(instance_of(config, SarosConfig, "config")))
    period = config.joint_trajectory.period
    if config.attitude_control.period != period:
        raise ValueError(
            "the yardstick loop needs one controller period: attitude_control.period = "
            f"{config.attitude_control.period!r}, joint_trajectory.period = {period!r}"
        )
    duration = config.scenario.duration
    if abs(round(duration / period) * period - duration) > 1e-9 * duration:
        raise ValueError(
            f"the yardstick loop needs scenario.duration = {duration!r} s to be a whole "
            f"number of controller periods ({period!r} s)"
        )
    return config


def run_loop(config: SarosConfig, tolerance: float = TOLERANCE) -> TimedRun:
    """Runs ``config`` (a resolved scenario) as the plain loop, RK23 at
    rtol = atol = ``tolerance``.

    Raises:
        TypeError, ValueError: as :func:`check` says, or ``tolerance`` is
            not a finite number > 0; before the loop runs.
    """
    from scipy.integrate import RK23

    config = check(config)
    tolerance = positive_number(tolerance, "tolerance")
    period = float(config.joint_trajectory.period)
    duration = float(config.scenario.duration)
    samples = round(duration / period)

    # Set-up, not timed: the plant only for its parameters, the initial
    # state and the target's handle; the controllers as the diagram builds them.
    builder = DiagramBuilder()
    plant, _, chaser, target = add_chaser_and_target(builder, config)
    plant.Finalize()
    plant_context = plant.CreateDefaultContext()
    set_initial_state(plant, chaser, config.initial_state, plant_context)
    handle_W = target.handle.CalcPoseInWorld(plant_context).translation()
    x0 = plant.GetPositionsAndVelocities(plant_context)
    arm = _Chaser(plant, chaser)

    pid = AttitudePid(config.attitude_control, chaser.satellite.index())
    generator = make_joint_trajectory(config)
    sequencer = scenario_sequencer(config, handle_W)
    cooperative = config.attitude_control.cooperative
    pid_context, generator_context = pid.CreateDefaultContext(), generator.CreateDefaultContext()
    sequencer_context = sequencer.CreateDefaultContext()
    commands = [
        sequencer.GetOutputPort(name).Eval
        for name in (
            "satellite_control_enable",
            "attitude_command",
            "robot_enable",
            "target_position_W",
        )
    ]
    zeros = np.zeros(3)
    X_WS_held = RigidTransform()

    def held_inputs(system, context, values):
        """The ports' fixed values, written in place at every sample (a new
        FixValue costs several times as much): the abstract X_WS's, then the
        vectors'."""
        fixed = [
            system.GetInputPort(name).FixValue(context, value).GetMutableData()
            for name, value in values
        ]
        return fixed[0], [data.get_mutable_value() for data in fixed[1:]]

    pid_X_WS, pid_vectors = held_inputs(
        pid,
        pid_context,
        (
            ("X_WS", X_WS_held),
            ("w_WS_S", zeros),
            ("attitude_command", zeros),
            ("enable", [0.0]),
            ("compensation_torque_S", zeros),
        ),
    )
    generator_X_WS, generator_vectors = held_inputs(
        generator,
        generator_context,
        (
            ("X_WS", X_WS_held),
            ("target_position_W", zeros),
            ("w_WS_S", zeros),
            ("feedback_torque_W", zeros),
            ("enable", [0.0]),
            ("attitude_control_enable", [1.0]),
        ),
    )
    feedback_torque_W = pid.GetOutputPort("feedback_torque_W").Eval
    torque_W_output = pid.GetOutputPort("torque_W").Eval
    compensation_S = generator.GetOutputPort("compensation_torque_S").Eval
    reference_output = generator.GetOutputPort("reference_input").Eval
    # The generator's reference_state input stays unconnected: it then hands
    # out the Taylor rows themselves (joint_reference.reference_inputs), which
    # the loop evaluates in closed form.
    servo = config.joint_servo
    kp, ki, kd = (np.asarray(getattr(servo, name), float) for name in ("kp", "ki", "kd"))
    torque_limit = np.asarray(servo.torque_limit, float)
    n = _NUM_JOINTS
    rows = joint_reference.POSITION_DEGREE + 1
    torque_rows = joint_reference.TORQUE_DEGREE + 1
    inverse_factorials = np.array([1.0 / math.factorial(i) for i in range(rows)])
    model, data, aba, rotation = arm.model, arm.data, arm.aba, arm.rotation

    # The loop's state: pinocchio's q = [p_WS; quaternion xyzw; θ] and
    # v = [v_S; w_S; θ̇] (the free flyer's velocities in S), then the servo's
    # integral of θ_d − θ.
    wxyz, p_WS, theta = x0[0:4], x0[4:7], x0[7:10]
    R_SW = rotation(np.append(wxyz[1:], wxyz[0])).T
    y = np.concatenate(
        [p_WS, wxyz[1:], wxyz[:1], theta, R_SW @ x0[13:16], R_SW @ x0[10:13], x0[16:19], zeros]
    )
    states = np.empty((samples + 1, 19))
    steps = evaluations = 0
    step_size = None
    generalized = np.zeros(9)
    wall_start = time.perf_counter()
    for k in range(samples + 1):
        t = k * period
        # The quaternion back on the unit sphere at every sample.
        y[3:7] /= math.sqrt(y[3:7] @ y[3:7])
        x, yq, z, w = y[3:7].tolist()
        R_WS = rotation(y[3:7])
        w_S = y[13:16].copy()
        states[k, :4] = (w, x, yq, z)
        states[k, 4:7] = y[0:3]
        states[k, 7:10] = y[7:10]
        states[k, 10:13] = R_WS @ w_S
        states[k, 13:16] = R_WS @ y[10:13]
        states[k, 16:19] = y[16:19]
        if k == samples:
            break
        # The sample: both controllers see the state at t, before either
        # update (as Drake evaluates a diagram's discrete updates).
        X_WS = RigidTransform(RotationMatrix(R_WS), y[0:3])
        sequencer_context.SetTime(t)
        control, attitude_command, robot, target_W = (
            command(sequencer_context) for command in commands
        )
        pid_X_WS.set_value(X_WS)
        for vector, value in zip(pid_vectors[:3], (w_S, attitude_command, control), strict=True):
            vector.SetFromVector(value)
        generator_X_WS.set_value(X_WS)
        for vector, value in zip(
            generator_vectors[:4],
            (target_W, w_S, feedback_torque_W(pid_context), robot),
            strict=True,
        ):
            vector.SetFromVector(value)
        if cooperative:
            generator_vectors[4].SetFromVector(control)
            pid_vectors[3].SetFromVector(compensation_S(generator_context))
        pid_context.SetTime(t)
        generator_context.SetTime(t)
        pid_next = pid.EvalUniquePeriodicDiscreteUpdate(pid_context).Clone()
        generator_next = generator.EvalUniquePeriodicDiscreteUpdate(generator_context).Clone()
        pid_context.SetDiscreteState(pid_next)
        generator_context.SetDiscreteState(generator_next)

        # The period: what the diagram's C++ systems do at every stage.
        # The reference's polynomials in τ = s − t, as coefficients of τ^i:
        # θ_d, θ̇_d and the feed-forward τ_ff side by side.
        taylor = reference_output(generator_context)
        position = taylor[: rows * n].reshape(rows, n)
        polynomials = np.zeros((rows, 3 * n))
        polynomials[:, :n] = position * inverse_factorials[:, None]
        polynomials[:-1, n : 2 * n] = position[1:] * inverse_factorials[:-1, None]
        polynomials[:torque_rows, 2 * n :] = (
            taylor[rows * n :].reshape(torque_rows, n) * inverse_factorials[:torque_rows, None]
        )

        torque_W_held = torque_W_output(pid_context).copy()

        def derivatives(s, y, t=t, polynomials=polynomials, torque_W_held=torque_W_held):
            tau = s - t
            tau2 = tau * tau
            reference = np.dot(
                (1.0, tau, tau2, tau2 * tau, tau2 * tau2, tau2 * tau2 * tau), polynomials
            )
            error = reference[:n] - y[7:10]
            joint_torque = (
                kp * error
                + ki * y[19:22]
                + kd * (reference[n : 2 * n] - y[16:19])
                + reference[2 * n :]
            )
            R = rotation(y[3:7])
            # The torque held in W, on the satellite as it turns.
            generalized[3:6] = R.T @ torque_W_held
            generalized[6:9] = np.minimum(np.maximum(joint_torque, -torque_limit), torque_limit)
            derivative = np.empty(22)
            derivative[0:3] = R @ y[10:13]
            derivative[3:7] = _quaternion_rate(*y[3:7].tolist(), *y[13:16].tolist())
            derivative[7:10] = y[16:19]
            derivative[10:19] = aba(model, data, y[0:10], y[10:19], generalized)
            derivative[19:22] = error
            return derivative

        solver = RK23(
            derivatives,
            t,
            y,
            t + period,
            rtol=tolerance,
            atol=tolerance,
            first_step=None if step_size is None else min(step_size, period),
        )
        while solver.status == "running":
            solver.step()
            steps += 1
        if solver.status != "finished":
            raise RuntimeError(f"RK23 failed at t = {solver.t!r} s: {solver.message}")
        evaluations += solver.nfev
        step_size = solver.h_abs
        y = solver.y.copy()
    wall = time.perf_counter() - wall_start
    return TimedRun(duration, wall, steps, evaluations, np.arange(samples + 1) * period, states)
