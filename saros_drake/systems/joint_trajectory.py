"""The joint trajectory generator: the target vector p_AT, the report's inverse
kinematics (Eq. 2.1-2.3), then one jerk-limited ruckig step per period.

The joint target is clamped into the joint limits here; the ruckig step
itself, how it keeps those limits (ruckig's community version ignores them),
and how it treats ruckig's non-optimal profiles and errors are the job of
:mod:`saros_drake.systems.ruckig_moves` (see its module docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import ValueProducer
from ruckig import ControlInterface

from saros_drake.arm_dynamics import ArmDynamics
from saros_drake.config import FEEDFORWARD_SAMPLINGS, JointTrajectoryConfig
from saros_drake.kinematics import (
    ORTHONORMAL_TOLERANCE,
    ArmGeometry,
    as_finite_vector,
    forward_kinematics,
    inverse_kinematics_unchecked,
    target_in_arm_frame_unchecked,
)
from saros_drake.systems import goal_drift, joint_reference
from saros_drake.systems.leaf import DiscreteLeafSystem
from saros_drake.systems.ruckig_moves import Limits, RuckigMoves

#: Joints of the TRR arm.
NUM_JOINTS = 3

# The report's link lengths (Table 2.1); ArmGeometry is frozen, so sharing
# one default instance is safe.
_DEFAULT_GEOMETRY = ArmGeometry()
# Satellite rate (rad/s) and attitude torque (N·m) below which an arm at rest
# gets no feed-forward (see _period_loads).
_HOLD_RATE = 1e-3
_HOLD_TORQUE = 0.1
# Joint rate (rad/s) and acceleration (rad/s²) below which a reference
# state counts as quiet for the same purpose (see _quiet).
_HOLD_VELOCITY = 1e-3
_HOLD_ACCELERATION = 1e-5
# A drift of the goal from the move's goal beyond this (rad, on a joint)
# during a move is the move's: ruckig replans towards the goal of the
# moment. Below it the move keeps its goal and what drifted is left to the
# low-pass at the move's end: 0.5 mrad at the arm's reach of ~1.5 m is
# ~0.75 mm of the hand, inside the reach's 1 mm, so the move's end is still
# the reach's. Measured on Test 6 (drifts by 0.023 rad over its reach):
# 1,536 integrator steps (2,951 with a plan every period) and within 1 mm
# of the handle 8.9 s after the switch-on, as with a plan every period
# (with 2 mrad here: 1,413 steps, 9.9 s).
_HOLD_DISTANCE = 5e-4
# The drift (rad, on a joint) the low-pass follows while the move rests:
# its lag, ~4 ġ / ω at the start of a steady drift ġ (1.3 mrad for a goal
# set drifting at 1 mrad/s), must stay inside it, or the move takes over
# and replans every period.
_DRIFT_DISTANCE = 2e-3
# Samples of a move's predicted reaction torque when its peak is checked
# against the torque budget.
_BUDGET_SAMPLES = 33
# Zero three-vector (rest, an unconnected input), shared and read-only.
_ZEROS = np.zeros(NUM_JOINTS)
_ZEROS.flags.writeable = False
_NO_CORRECTION = np.zeros((goal_drift.ORDER + 1) * NUM_JOINTS)
_NO_CORRECTION.flags.writeable = False
# The move_plan group without a plan: origin, elapsed periods (-1: none),
# relaxed (see JointTrajectoryGenerator._follow_plan).
_NO_PLAN = np.array([0.0] * 3 * NUM_JOINTS + [-1.0, 0.0])
_NO_PLAN.flags.writeable = False


def _at_rest(state) -> bool:
    """Whether a kinematic state (q, v, a) is exactly at rest (Python's any
    on a list: cheaper than numpy's on three numbers)."""
    return not (any(state[1].tolist()) or any(state[2].tolist()))


def _limit_vector(config: JointTrajectoryConfig, name: str, *, positive: bool) -> np.ndarray:
    where = f"JointTrajectoryConfig.{name}"
    array = as_finite_vector(getattr(config, name), where, NUM_JOINTS).copy()
    for index, value in enumerate(array):
        if positive and value <= 0.0:
            raise ValueError(f"{where}[{index}] must be > 0, got {value!r}")
    return array


@dataclass(frozen=True)
class _Plan:
    """What one sample decides (the generator's plan cache): the discrete
    state groups that change at the sample, as (group index, value) pairs
    (the others keep their values), and the reaction torque the attitude
    controller is to cancel over the period."""

    groups: list
    compensation_S: np.ndarray


class JointTrajectoryGenerator(DiscreteLeafSystem):
    """Desired joint states that move the end effector to a target point.

    Every ``config.period`` (offset 0), when enabled: p_AT =
    target_in_arm_frame(X_WS, p_WT) from the current pose (or the p_AT frozen
    at the rising edge of ``enable`` when ``config.dynamic_correction`` is
    False), the inverse kinematics with workspace projection (on the torsion
    axis θ1 stays at its current desired value), the joint target clamped
    into the joint limits, then one period of a ruckig trajectory (position
    interface, target velocity and acceleration 0) from the planned state
    held in the Context. When disabled, or when an input it needs is not
    finite (or X_WS is not a proper rotation), it brakes to rest within the
    same limits (velocity interface, target velocity 0); a bad input is
    counted, never raised. The ruckig steps are those of
    :class:`~saros_drake.systems.ruckig_moves.RuckigMoves`, whose module
    docstring says how the position limits are kept.

    With dynamic correction the goal moves every period (the satellite
    turns under the arm's reaction). ruckig's move heads for the goal of
    the period it starts in and keeps it while the goal drifts less than
    ``_HOLD_DISTANCE`` from it; a larger drift replans the move towards
    the goal of the moment. Once the move rests on its goal, the drift
    reaches the reference through the low-pass of
    :mod:`~saros_drake.systems.goal_drift` (its module docstring says why
    not a new plan every period), whose offset moves into the move's goal
    at every period, which changes nothing the reference does. A drift the
    low-pass would follow faster than a joint limit allows, or beyond
    ``_DRIFT_DISTANCE``, is the move's again. The reference stays inside
    the joint limits.

    Between samples the servo follows the plan through the C++ reference of
    :mod:`saros_drake.systems.joint_reference`: at every sample this system
    writes that reference's input, the quintic from the planned state at
    t_k to the one at t_k + T, and the feed-forward torque polynomial the
    model (:class:`~saros_drake.arm_dynamics.ArmDynamics`) gives along it.

    Cooperative control (``cooperative``): the ``compensation_torque_S``
    output is the arm's reaction torque on the satellite that the planned
    motion will cause over the coming period, as the attitude controller
    must apply it to cancel it (its mean over the period, or with
    ``feedforward_sampling`` = "start" its value at the period's start). A
    move from rest whose predicted reaction would need more than
    ``torque_budget`` (N·m per axis of S) is retimed: ruckig's limits are
    scaled (velocity by s, acceleration s², jerk s³) for that move so that
    its peak stays within the budget.

    Input ports:

    * ``target_position_W`` (3, m, in W): the target point p_WT.
    * ``X_WS`` (abstract RigidTransform): the measured satellite pose in W.
    * ``w_WS_S`` (3, rad/s, in S): the measured satellite angular velocity
      (optional: zero when unconnected).
    * ``feedback_torque_W`` (3, N·m, in W): the attitude torque the
      attitude controller's own law applies over the coming period, read at
      the same sample (optional: zero when unconnected). With cooperative
      control the compensation is added to it.
    * ``enable`` (1): > 0.5 switches the robot on.
    * ``attitude_control_enable`` (1): > 0.5 while the attitude controller
      runs, so that a compensation is applied (optional: on when
      unconnected); with it off there is nothing to cooperate with.
    * ``reference_state`` (the reference's state size): the C++ reference's
      state z, read at the samples (optional: zero when unconnected, so that
      ``reference_input`` is then the polynomials' Taylor rows themselves).

    Output ports:

    * ``desired_positions`` (3, rad), ``desired_velocities`` (3, rad/s),
      ``desired_accelerations`` (3, rad/s²): the planned state at the end of
      the current period (from the discrete state).
    * ``reference_input`` (the reference's input size): the held input of
      the C++ reference (from the discrete state).
    * ``compensation_torque_S`` (3, N·m, in S): the torque to cancel over the
      period that starts now (computed from the inputs at a sample; the
      attitude controller samples it at the same instant). Zero unless
      ``cooperative``.
    * ``compensation_torque_W`` (3, N·m, in W): the same torque of the
      current period, as held (from the discrete state: cheap to log).
    * ``time_scale`` (1): the retiming factor s of the current move (1 =
      ruckig's limits).
    * ``p_AT`` (3, m, in A): the target vector of the last update that ran
      the inverse kinematics.
    * ``target_reachable`` (1): 1.0 when that target was inside the workspace
      and its joint solution inside the joint limits, else 0.0.
    * ``rejected_inputs`` (1): the count below.
    * ``replans`` (1): the count below.

    Discrete state (one group each, in this order):

    * ``q_d`` (3, rad), ``v_d`` (3, rad/s), ``a_d`` (3, rad/s²): the planned
      kinematic state at the end of the current period (the move's plus
      the drift's low-pass), the state of record of the reference.
    * ``p_AT`` (3, m, in A): the target vector last used; with
      ``dynamic_correction`` False it is the value frozen at the rising edge
      of ``enable`` (recomputed at every rising edge).
    * ``enabled`` (1): 1.0 while the robot is on with a valid target; it
      stays 0.0 through a rejected rising edge, so the next period retries.
    * ``target_reachable`` (1): as the output port.
    * ``rejected_inputs`` (1): number of periods in which an input the
      update needed (``enable``; ``target_position_W`` and ``X_WS`` when they
      are read) was rejected.
    * ``reference_input``: as the output port.
    * ``compensation_W`` (3, N·m, in W): the compensation of the current
      period, as the ``compensation_torque_W`` output.
    * ``time_scale`` (1): s, back to 1 when a move ends at rest.
    * ``plan_duration`` (1, s): the time the plan computed at the last sample
      needed to reach its goal from the start of the period (0 at rest).
    * ``replans`` (1): samples at which ruckig's profile was not the
      continuation of the previous one and a plan from limits relaxed by
      1e-9 was taken instead (:mod:`~saros_drake.systems.ruckig_moves`,
      "Non-optimal profiles").
    * ``move`` (9): ruckig's own state at the end of the current period
      (q, then v, then a of each joint), the state of record of the ruckig
      loop.
    * ``move_goal`` (3, rad): the goal the move heads for.
    * ``correction`` (15): the drift's low-pass's state at the end of the
      current period (:class:`~saros_drake.systems.goal_drift.GoalDriftFilter`;
      zero without a drift).
    * ``move_plan`` (11): the plan the move follows: the state it was
      planned from (q, v, a), the periods since (-1: no plan), and 1.0 if
      it is the relaxed plan that replaced a non-optimal profile.

    Initially q_d = ``initial_positions``, v_d = a_d = 0, p_AT = the end
    effector there, not enabled, reachable 1.0, no rejected inputs, the
    reference holding q_d, no compensation, s = 1, the move at rest on
    q_d with that as its goal, no correction.

    The system holds no ruckig object: each update builds its inputs from
    the discrete state and calls the offline ``calculate`` through its
    immutable :class:`~saros_drake.systems.ruckig_moves.RuckigMoves`, so two
    contexts (or clones) of one system give identical results in any
    interleaving.
    """

    def __init__(
        self,
        config: JointTrajectoryConfig,
        initial_positions,
        geometry: ArmGeometry = _DEFAULT_GEOMETRY,
        *,
        dynamics: ArmDynamics | None = None,
        servo_feedforward: bool = True,
        cooperative: bool = False,
        feedforward_sampling: str = "impulse",
        torque_budget=None,
    ):
        super().__init__()
        period = float(config.period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"JointTrajectoryConfig.period must be > 0 s, got {period!r}")
        self._period = period
        self._limits = Limits(
            _limit_vector(config, "max_velocity", positive=True),
            _limit_vector(config, "max_acceleration", positive=True),
            _limit_vector(config, "max_jerk", positive=True),
        )
        self._q_min = _limit_vector(config, "min_position", positive=False)
        self._q_max = _limit_vector(config, "max_position", positive=False)
        for index in range(NUM_JOINTS):
            if not self._q_min[index] < self._q_max[index]:
                raise ValueError(
                    f"JointTrajectoryConfig.min_position[{index}] = "
                    f"{self._q_min[index]!r} must be below "
                    f"max_position[{index}] = {self._q_max[index]!r}"
                )
        self._q_min_floats = tuple(self._q_min.tolist())
        self._q_max_floats = tuple(self._q_max.tolist())
        q0 = self._checked_initial_positions(initial_positions)
        # The ruckig planning on plain numbers (unchanging, shared by every
        # context).
        self._moves = RuckigMoves(self._q_min, self._q_max, period)
        self._dynamic_correction = bool(config.dynamic_correction)
        # The limits as floats for the low-pass's check in _drift_fits, every
        # period (the mean jerk over a period as the change of acceleration).
        self._drift_v_max = tuple(self._limits.velocity.tolist())
        self._drift_a_max = tuple(self._limits.acceleration.tolist())
        self._drift_da_max = tuple((self._limits.jerk * period).tolist())
        self._drift = goal_drift.GoalDriftFilter(period)
        # Per joint, the longest move from rest that surely ends within half
        # a period. The jerk-limited rest-to-rest move of a distance d (jerk
        # ±j_max for τ, 2τ, τ) covers d = 2 j_max τ³ in 4τ with peak
        # acceleration j_max τ and peak velocity j_max τ²; ruckig's
        # time-optimal move is no longer. Half a period leaves ruckig's
        # rounding of its duration far behind.
        limits = self._limits
        tau = np.minimum.reduce(
            [
                np.full(NUM_JOINTS, period / 8.0),
                limits.acceleration / limits.jerk,
                np.sqrt(limits.velocity / limits.jerk),
            ]
        )
        self._settle_distance = 2.0 * limits.jerk * tau**3
        self._settle_floats = tuple(self._settle_distance.tolist())
        self._geometry = geometry
        self._dynamics = dynamics
        self._servo_feedforward = bool(servo_feedforward)
        if cooperative and dynamics is None:
            raise ValueError("cooperative control needs the arm's dynamics model")
        self._cooperative = bool(cooperative)
        if feedforward_sampling not in FEEDFORWARD_SAMPLINGS:
            raise ValueError(
                f"feedforward_sampling = {feedforward_sampling!r} is not one of "
                f"{list(FEEDFORWARD_SAMPLINGS)}"
            )
        self._impulse = feedforward_sampling == "impulse"
        self._hermite = joint_reference.hermite_matrix(period)
        # θ and θ̇ at mid-period, where the feed-forwards take the model.
        rows = joint_reference.POSITION_DEGREE + 1
        self._mid_position = joint_reference.taylor_weights(period / 2.0, rows)
        self._mid_velocity = joint_reference.taylor_weights(period / 2.0, rows - 1)
        self._torque_budget = (
            None if torque_budget is None else as_finite_vector(torque_budget, "torque_budget")
        )

        self._target_port = self.DeclareVectorInputPort("target_position_W", 3)
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WS", AbstractValue.Make(RigidTransform())
        )
        self._rate_port = self.DeclareVectorInputPort("w_WS_S", 3)
        self._torque_port = self.DeclareVectorInputPort("feedback_torque_W", 3)
        self._enable_port = self.DeclareVectorInputPort("enable", 1)
        self._control_port = self.DeclareVectorInputPort("attitude_control_enable", 1)
        self._reference_port = self.DeclareVectorInputPort(
            "reference_state", joint_reference.state_size(NUM_JOINTS)
        )

        zeros = np.zeros(NUM_JOINTS)
        self._q_index = self.DeclareDiscreteState(q0)
        self._v_index = self.DeclareDiscreteState(zeros)
        self._a_index = self.DeclareDiscreteState(zeros)
        self._p_AT_index = self.DeclareDiscreteState(forward_kinematics(q0, geometry))
        self._enabled_index = self.DeclareDiscreteState([0.0])
        self._reachable_index = self.DeclareDiscreteState([1.0])
        self._rejected_index = self.DeclareDiscreteState([0.0])
        # The reference holds q0 until the first sample (its state starts
        # at zero, so w_0 = q0 is the whole polynomial).
        initial_input = np.zeros(joint_reference.input_size(NUM_JOINTS))
        initial_input[:NUM_JOINTS] = q0
        self._input_index = self.DeclareDiscreteState(initial_input)
        self._compensation_index = self.DeclareDiscreteState(zeros)
        self._scale_index = self.DeclareDiscreteState([1.0])
        self._duration_index = self.DeclareDiscreteState([0.0])
        self._replans_index = self.DeclareDiscreteState([0.0])
        self._move_index = self.DeclareDiscreteState(np.concatenate([q0, zeros, zeros]))
        self._move_goal_index = self.DeclareDiscreteState(q0)
        self._correction_index = self.DeclareDiscreteState(_NO_CORRECTION)
        self._move_plan_index = self.DeclareDiscreteState(_NO_PLAN)
        # The groups as plain ints, in the order _calc_plan unpacks them
        # (Drake copies cache values, the plan's group list too, with contexts).
        self._groups = tuple(
            int(index)
            for index in (
                self._q_index,
                self._v_index,
                self._a_index,
                self._p_AT_index,
                self._enabled_index,
                self._reachable_index,
                self._rejected_index,
                self._input_index,
                self._compensation_index,
                self._scale_index,
                self._duration_index,
                self._replans_index,
                self._move_index,
                self._move_goal_index,
                self._correction_index,
                self._move_plan_index,
            )
        )
        # No feed-forward (no model, or an arm at rest on a still satellite),
        # and the reference's state when its port is not connected.
        self._zero_torque = np.zeros((joint_reference.TORQUE_DEGREE + 1, NUM_JOINTS))
        self._zero_torque.flags.writeable = False
        self._zero_reference_state = np.zeros(self._reference_port.size())
        self._zero_reference_state.flags.writeable = False
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=0.0, update=self._update
        )
        self._plan = self.DeclareCacheEntry(
            "the plan of the period that starts at this sample",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(_Plan([], np.zeros(3))),
                calc=lambda context, value: value.set_value(self._calc_plan(context)),
            ),
            prerequisites_of_calc={self.all_sources_ticket()},
        )

        self.DeclareStateOutputPort("desired_positions", self._q_index)
        self.DeclareStateOutputPort("desired_velocities", self._v_index)
        self.DeclareStateOutputPort("desired_accelerations", self._a_index)
        self.DeclareStateOutputPort("reference_input", self._input_index)
        self.DeclareVectorOutputPort(
            "compensation_torque_S",
            3,
            lambda context, output: output.SetFromVector(self._plan.Eval(context).compensation_S),
            prerequisites_of_calc={self._plan.ticket()},
        )
        self.DeclareStateOutputPort("compensation_torque_W", self._compensation_index)
        self.DeclareStateOutputPort("time_scale", self._scale_index)
        self.DeclareStateOutputPort("p_AT", self._p_AT_index)
        self.DeclareStateOutputPort("target_reachable", self._reachable_index)
        self.DeclareStateOutputPort("rejected_inputs", self._rejected_index)
        self.DeclareStateOutputPort("replans", self._replans_index)

    # ----------------------------------------------------------- construction

    def _checked_initial_positions(self, initial_positions) -> np.ndarray:
        q0 = as_finite_vector(initial_positions, "initial_positions", NUM_JOINTS).copy()
        for index, value in enumerate(q0):
            low, high = self._q_min[index], self._q_max[index]
            if not low <= value <= high:
                raise ValueError(
                    f"initial_positions[{index}] = {value!r} is outside the joint "
                    f"limits [min_position[{index}], max_position[{index}]] = "
                    f"[{low!r}, {high!r}]"
                )
        return q0

    # ----------------------------------------------------------------- access

    def rejected_inputs(self, context) -> int:
        """The number of periods with a rejected input, from this system's
        ``context``."""
        self.ValidateContext(context)
        return int(context.get_discrete_state(self._rejected_index).GetAtIndex(0))

    def replans(self, context) -> int:
        """The number of samples that replaced a non-optimal ruckig profile."""
        self.ValidateContext(context)
        return int(context.get_discrete_state(self._replans_index).GetAtIndex(0))

    # ------------------------------------------------------------- callbacks

    def _update(self, context, discrete_state):
        # Drake hands the handler a copy of the current discrete state, so
        # only the groups the plan names are written.
        set_value = discrete_state.set_value
        for index, value in self._plan.Eval(context).groups:
            set_value(index, value)

    def _calc_plan(self, context) -> _Plan:
        # The hot path of every sample (BUILD_NOTES, "Speed"): each input and
        # state group read once, three-vectors as Python floats where numpy's
        # per-call cost exceeds the arithmetic, small products as
        # ndarray.dot (half the cost of numpy 2's `@` on these sizes), and
        # only the groups that change are named (the counters and flags
        # rarely do).
        group = context.get_discrete_state().get_value
        (q_index, v_index, a_index, p_AT_index, enabled_index, reachable_index,
         rejected_index, input_index, compensation_index, scale_index,
         duration_index, replans_index, move_index, move_goal_index,
         correction_index, plan_index) = self._groups  # fmt: skip
        groups = []
        # Each input once: an Eval costs more than the arithmetic on it.
        X_WS = self._pose_port.Eval(context)
        R_WS = X_WS.rotation().matrix()
        was_enabled = group(enabled_index)[0] > 0.5
        enable = float(self._enable_port.Eval(context)[0])
        p_AT, rejected = None, not math.isfinite(enable)
        if enable > 0.5:
            if was_enabled and not self._dynamic_correction:
                p_AT = group(p_AT_index).copy()  # frozen at the edge
            else:
                p_AT = self._measured_target(context, X_WS, R_WS)
            rejected = p_AT is None
        if rejected:
            groups.append((rejected_index, [group(rejected_index)[0] + 1.0]))
        enabled = p_AT is not None
        if enabled != was_enabled:
            groups.append((enabled_index, [1.0 if enabled else 0.0]))

        # The reference (the servo's, the state of record) is ruckig's move
        # plus the low-pass of the goal's drift (module goal_drift).
        q, v, a = group(q_index), group(v_index), group(a_index)
        start = (q, v, a)
        move = group(move_index)
        move_state = (move[:3], move[3:6], move[6:])
        move_goal = group(move_goal_index)
        correction = group(correction_index)
        correcting = any(correction.tolist())  # the low-pass holds an offset
        plan = group(plan_index)
        plan_state = None  # the move's plan after this period (None: none)
        scale = previous_scale = group(scale_index)[0]
        previous_duration = group(duration_index)[0]
        goal = drift = None
        held = False
        if enabled:
            groups.append((p_AT_index, p_AT))
            goal_floats, is_reachable = self._joint_goal(p_AT, q.tolist()[0])
            goal = np.array(goal_floats)
            reachable = 1.0 if is_reachable else 0.0
            if reachable != group(reachable_index)[0]:
                groups.append((reachable_index, [reachable]))
            if was_enabled and self._dynamic_correction:
                offset = [g - h for g, h in zip(goal_floats, move_goal.tolist(), strict=True)]
                if _at_rest(move_state):
                    # The move rests: the low-pass follows the drift, unless
                    # it is idle and the drift shorter than a move from rest
                    # that lands within the period (below).
                    if correcting or any(
                        abs(u) > d for u, d in zip(offset, self._settle_floats, strict=True)
                    ):
                        drift = offset
                elif max(map(abs, offset)) <= _HOLD_DISTANCE:
                    held = True  # the move keeps its goal; the drift waits for its end
        correction_end = None
        if drift is not None:
            correction_end = self._drift.step(correction, drift)
            drift_end = self._drift.output(correction_end)
            if not self._drift_fits(self._drift.output(correction), drift_end, drift):
                drift = correction_end = None
        if correction_end is None and not held and (correcting or goal is not None):
            # The move takes over the whole reference (and, enabled, the new
            # goal): at a rising edge, without dynamic correction, while
            # disabled, during a move whose goal drifted beyond
            # _HOLD_DISTANCE, or when the low-pass would break a limit.
            if correcting or (goal is not None and goal_floats != tuple(move_goal.tolist())):
                plan = _NO_PLAN  # a new state or goal: the move is planned anew
            move_state, correction = start, None
            if goal is not None:
                move_goal = goal
        move_q, move_v, move_a = move_state
        move_at_rest = _at_rest(move_state)
        if correction_end is not None and move_at_rest and self._settled(drift_end, drift):
            # The move is done and the low-pass has caught up with the
            # drift: the goal itself, exactly at rest (the remainder is
            # below the distance a move from rest covers in an eighth of a
            # period), as a move from rest to it would end.
            move_state, correction_end, move_goal = (goal, _ZEROS, _ZEROS), None, goal
            correction = None
            move_q, move_v, move_a = move_state
        move_end, duration = move_state, 0.0
        limits = self._limits.scaled(scale)
        if goal is not None:
            if move_at_rest and all(
                abs(g - x) <= d
                for g, x, d in zip(
                    move_goal.tolist(), move_q.tolist(), self._settle_floats, strict=True
                )
            ):
                # From rest, a move this short ends within the period: the
                # step lands on the goal at rest (what a ruckig plan to it
                # gives, without building a ruckig trajectory).
                move_end = (move_goal.copy(), _ZEROS, _ZEROS)
            else:
                if move_at_rest:
                    scale = self._move_scale(context, X_WS, R_WS, move_q, move_goal)
                    limits = self._limits.scaled(scale)
                    plan = _NO_PLAN  # a move from rest starts a plan
                move_end, duration, plan_state = self._follow_plan(
                    move_state, move_goal, limits, plan, previous_duration
                )
                if plan_state is not None and plan_state[9] == 0.0 and plan_state[10] > 0.5:
                    groups.append((replans_index, [group(replans_index)[0] + 1.0]))
        elif not move_at_rest:
            move_end, duration = self._moves.brake_step(move_q, move_v, move_a, limits)
        move_end_at_rest = _at_rest(move_end)
        if move_end_at_rest:
            scale = 1.0  # the move ends at rest: the next one is planned anew
        if scale != previous_scale:
            groups.append((scale_index, [scale]))
        if duration != previous_duration:
            groups.append((duration_index, [duration]))
        if correction_end is None:
            end = move_end
            if correction is None or correcting:
                groups.append((correction_index, _NO_CORRECTION))
        else:
            n = NUM_JOINTS
            if move_end_at_rest:
                # The move rests on its goal: the low-pass's offset moves
                # into the move's goal (and the move with it), as far as the
                # joint limits let that goal go. The filter is linear and
                # time-invariant, so shifting its input and output alike
                # changes nothing the reference does, and the drift from
                # the move's goal stays the lag the low-pass leaves.
                moved = np.clip(move_end[0] + drift_end[:n], self._q_min, self._q_max)
                shift = (moved - move_end[0]).tolist()
                move_end = (moved, move_end[1], move_end[2])
                move_goal = moved.copy()
                correction_end = self._drift.shifted(correction_end, shift)
                drift_end = self._drift.output(correction_end)
            # Inside the joint limits: the move keeps them, and the drift
            # only moves the reference towards a goal that is inside them.
            end = (
                np.clip(move_end[0] + drift_end[:n], self._q_min, self._q_max),
                move_end[1] + drift_end[n : 2 * n],
                move_end[2] + drift_end[2 * n :],
            )
            groups.append((correction_index, correction_end))
        if move_goal.tolist() != group(move_goal_index).tolist():
            groups.append((move_goal_index, move_goal))
        groups.append((move_index, np.concatenate(move_end)))
        if plan_state is None:
            plan_state = _NO_PLAN
        if plan_state is not _NO_PLAN or plan[9] >= 0.0:
            groups.append((plan_index, plan_state))
        if end is not start:
            groups += ((q_index, end[0]), (v_index, end[1]), (a_index, end[2]))
        compensation_W, reference_input = self._period_loads(
            context, X_WS, R_WS, start, end, self._quiet(start) and self._quiet(end)
        )
        groups.append((input_index, reference_input))
        groups.append((compensation_index, compensation_W))
        # Without compensation (no cooperative reach) nothing to rotate.
        compensation_S = _ZEROS if compensation_W is _ZEROS else R_WS.T.dot(compensation_W)
        return _Plan(groups, compensation_S)

    # ---------------------------------------------------------------- pieces

    def _period_loads(self, context, X_WS, R_WS, start, end, resting):
        """The compensation torque (W) and the reference's input for the
        period from ``start`` to ``end`` (``resting``: both quiet, see
        :meth:`_quiet`)."""
        position = self._hermite.dot(np.array([*start, *end]))
        torque = None
        compensation_W = _ZEROS
        # A period that starts and ends at rest (or nearly: the last of the
        # goal drift's low-pass) needs the model only while the satellite
        # turns or its actuator pushes: that is what moves an arm held at
        # rest (a slew). Below these the feed-forward would be < 0.01 N·m,
        # which the servo's integral takes.
        rate_port, torque_port = self._rate_port, self._torque_port
        w_WS_S = rate_port.Eval(context) if rate_port.HasValue(context) else _ZEROS
        feedback_W = torque_port.Eval(context) if torque_port.HasValue(context) else _ZEROS
        modelled = self._dynamics is not None and (
            not resting
            or max(map(abs, w_WS_S.tolist())) > _HOLD_RATE
            or max(map(abs, feedback_W.tolist())) > _HOLD_TORQUE
        )
        compensating = modelled and self._cooperative and self._attitude_control_on(context)
        if modelled and (compensating or self._servo_feedforward):
            theta = self._mid_position.dot(position)
            theta_dot = self._mid_velocity.dot(position[1:])
            # Only the parts this period uses (each costs model calls).
            maps = self._dynamics.load_maps(
                X_WS,
                R_WS.dot(w_WS_S),
                theta,
                theta_dot,
                joints=self._servo_feedforward,
                reaction=compensating,
            )
            if compensating:
                if self._impulse:
                    # The mean acceleration of the period: its velocity change.
                    theta_ddot = (end[1] - start[1]) / self._period
                else:
                    theta_ddot = start[2]
                compensation_W = maps.reaction_torque_W(theta_ddot)
            # This period's attitude torque: the law's own and the
            # compensation (the budget keeps their sum below saturation).
            torque_W = feedback_W + compensation_W
            if self._servo_feedforward:
                # τ_ff(τ) = M̃ θ̈_d(τ) + b + K τ_W: its Taylor rows are M̃
                # times those of θ̈_d, plus the constant.
                torque = position[2:].dot(maps.joint_inertia.T)
                torque[0] += maps.joint_bias + maps.joint_per_torque_W.dot(torque_W)
        if torque is None:
            torque = self._zero_torque
        port = self._reference_port
        z = port.Eval(context) if port.HasValue(context) else self._zero_reference_state
        return compensation_W, joint_reference.reference_inputs(position, torque, z)

    @staticmethod
    def _quiet(state) -> bool:
        """Whether a reference state (q, v, a) moves so little that its
        loads are below what the servo's integral takes (< 1e-3 N·m of
        M̃ θ̈ and of the velocity terms at the arm's inertias)."""
        _, v, a = state
        return max(map(abs, v.tolist())) <= _HOLD_VELOCITY and (
            max(map(abs, a.tolist())) <= _HOLD_ACCELERATION
        )

    def _follow_plan(self, move_state, goal, limits, plan, previous_duration):
        """One period of the move along its plan: (end state, the time the
        plan needs from the start of the period, the plan's group value).

        A move is planned once, from the state where it starts (rest, or
        where it took over the reference), and then followed: ruckig's plan
        computed again from that origin and sampled one more period on. Not
        planned anew from each period's state: ruckig's time-synchronised
        profile for a joint that does not set the duration is not unique,
        and replanned every period it switched between them (towards a
        fixed goal from rest, joint 1 reached -0.0306 rad/s where one plan
        peaks at -0.0207). A step the position limits refuse brakes instead, and
        the next period plans from there."""
        moves, period = self._moves, self._period
        if plan[9] >= 0.0:
            origin = (plan[:3], plan[3:6], plan[6:9])
            elapsed, relaxed = int(plan[9]) + 1, plan[10] > 0.5
            move = moves.replay(*origin, goal, limits, relaxed)
        else:
            origin, elapsed = move_state, 0
            move, relaxed = moves.plan(*origin, goal, limits, previous_duration)
        end = moves.step_along(move, goal, elapsed, limits)
        if end is None:
            end, duration = moves.brake_step(*move_state, limits)
            return end, duration, None
        duration = move.duration - elapsed * period
        if _at_rest(end):
            return end, duration, None  # arrived: no plan left
        return end, duration, np.array([*origin[0], *origin[1], *origin[2], elapsed, relaxed])

    def _drift_fits(self, correction, correction_end, drift) -> bool:
        """Whether the drift's low-pass (its outputs c, c', c'' at the
        period's start and end) stays within the joint limits over the
        period (velocity and acceleration at its end, mean jerk over it, as
        the log's criteria measure the reference) and the drift itself
        within ``_DRIFT_DISTANCE``."""
        n = NUM_JOINTS
        return (
            max(map(abs, drift)) <= _DRIFT_DISTANCE
            and all(
                abs(x) <= m
                for x, m in zip(correction_end[n : 2 * n], self._drift_v_max, strict=True)
            )
            and all(
                abs(x) <= m for x, m in zip(correction_end[2 * n :], self._drift_a_max, strict=True)
            )
            and all(
                abs(x - x0) <= m
                for x, x0, m in zip(
                    correction_end[2 * n :], correction[2 * n :], self._drift_da_max, strict=True
                )
            )
        )

    def _settled(self, correction, drift) -> bool:
        """Whether the low-pass has caught up with ``drift``: its offset
        from it, and what its velocity and acceleration would add in a
        period, below the settle distance on every joint."""
        n, T = NUM_JOINTS, self._period
        return all(
            abs(c - u) + abs(c_dot) * T + abs(c_ddot) * T * T <= d
            for c, c_dot, c_ddot, u, d in zip(
                correction[:n],
                correction[n : 2 * n],
                correction[2 * n :],
                drift,
                self._settle_floats,
                strict=True,
            )
        )

    def _attitude_control_on(self, context) -> bool:
        port = self._control_port
        return not port.HasValue(context) or port.Eval(context)[0] > 0.5

    def _move_scale(self, context, X_WS, R_WS, q, goal) -> float:
        """The retiming factor s for a cooperative move from rest at ``q`` to
        ``goal``: 1 when its predicted reaction torque stays within the
        budget, else the s that brings its peak down to the budget (the
        loads of a time-scaled rest-to-rest motion scale with s²)."""
        if (
            not self._cooperative
            or self._torque_budget is None
            or not self._attitude_control_on(context)
        ):
            return 1.0
        zeros = np.zeros(NUM_JOINTS)
        move = self._moves.trajectory(
            ControlInterface.Position, self._limits, q, zeros, zeros, goal
        )
        if move is None:
            return 1.0
        R_SW = R_WS.T
        peak = np.zeros(3)
        for t in np.linspace(0.0, move.duration, _BUDGET_SAMPLES):
            theta, theta_dot, theta_ddot = (np.array(x) for x in move.at_time(t))
            maps = self._dynamics.load_maps(X_WS, np.zeros(3), theta, theta_dot, joints=False)
            peak = np.maximum(peak, np.abs(R_SW @ maps.reaction_torque_W(theta_ddot)))
        worst = float(np.max(peak / self._torque_budget))
        return 1.0 if worst <= 1.0 else 1.0 / math.sqrt(worst)

    def _measured_target(self, context, X_WS, R_WS) -> np.ndarray | None:
        """p_AT from the current inputs, or None when they are not usable:
        not finite, or X_WS not a rotation (release builds of Drake do not
        check that themselves). Cheap checks: this runs every period."""
        p_WT = self._target_port.Eval(context)
        rotation = X_WS.rotation()
        p_WS = X_WS.translation()
        # One sum of all: non-finite if any is (Python's sum on lists:
        # cheaper than three numpy reductions).
        if not math.isfinite(sum(p_WT.tolist()) + sum(R_WS.ravel().tolist()) + sum(p_WS.tolist())):
            return None
        # RᵀR = I within the tolerance (Drake's InvertAndCompose is Rᵀ R).
        if not rotation.InvertAndCompose(rotation).IsNearlyIdentity(ORTHONORMAL_TOLERANCE):
            return None
        return target_in_arm_frame_unchecked(R_WS, p_WS, p_WT)

    def _joint_goal(self, p_AT: np.ndarray, theta1: float) -> tuple[tuple, bool]:
        """The IK joint target clamped into the limits (three floats), and its
        reachability."""
        x, y, z = p_AT.tolist()
        solution, reachable = inverse_kinematics_unchecked(x, y, z, self._geometry, float(theta1))
        # On three Python floats: cheaper than numpy here.
        goal = tuple(
            min(max(angle, low), high)
            for angle, low, high in zip(
                solution, self._q_min_floats, self._q_max_floats, strict=True
            )
        )
        return goal, reachable and goal == solution
