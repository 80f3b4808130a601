"""The joint trajectory generator: the target vector p_AT, the report's inverse
kinematics (Eq. 2.1-2.3), then one jerk-limited ruckig step per period.

Position limits. Ruckig's community version has ``min_position`` and
``max_position`` fields on its ``InputParameter`` but ignores them (only
Ruckig Pro enforces them): a trajectory that starts with a velocity towards a
nearby target overshoots the target, whatever the limits say. This generator
therefore keeps the joint limits itself:

1. the joint target handed to ruckig is clamped into [min_position,
   max_position];
2. every candidate next state is accepted only if the time-optimal *brake*
   from it (ruckig's velocity interface, target velocity and acceleration 0,
   each joint on its own) stays inside the limits;
3. otherwise the generator takes the next step of the brake from the current
   state instead.

Invariant: the brake from the current desired state stays inside the limits.
It holds at rest inside the limits (the initial state), rule 2 keeps it for an
accepted candidate, and for a brake step the brake from the next state is the
rest of the brake already known to stay inside (Bellman's principle for the
unique time-optimal single-joint brake). The desired position is the first
point of its own brake, so it never leaves the limits (a final clip removes
the rounding the check allows, at most 1e-10 rad). The velocity,
acceleration and jerk limits hold because every step is one period of a
ruckig trajectory that starts from the current desired state.

Ruckig errors. The Python binding raises ``RuckigError`` rather than
returning an error ``Result``. Time synchronisation fails in rare states
(step 2); that period then moves each joint time-optimally on its own, and
if that fails too, it brakes. A brake that fails (finite state inside the
limits) is a bug and raises ``RuntimeError``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from ruckig import (
    ControlInterface,
    InputParameter,
    Result,
    Ruckig,
    RuckigError,
    Synchronization,
    Trajectory,
)

from saros_drake.config import JointTrajectoryConfig
from saros_drake.kinematics import (
    ORTHONORMAL_TOLERANCE,
    ArmGeometry,
    as_finite_vector,
    forward_kinematics,
    inverse_kinematics_unchecked,
    target_in_arm_frame_unchecked,
)

#: Joints of the TRR arm.
NUM_JOINTS = 3

# Slack (rad) of the position-limit check on a candidate's brake. Ruckig's own
# profiles end within ~1e-8 rad of their targets, so a brake towards a target
# *on* a limit may poke out by rounding; beyond this slack the candidate is
# refused (which only makes the arm brake one period earlier).
_POSITION_SLACK = 1e-10
# The report's link lengths (Table 2.1); ArmGeometry is frozen, so sharing
# one default instance is safe.
_DEFAULT_GEOMETRY = ArmGeometry()
# Results of Ruckig.calculate that mean "a trajectory was computed".
_SUCCESS = (Result.Working, Result.Finished)


def _limit_vector(config: JointTrajectoryConfig, name: str, *, positive: bool) -> np.ndarray:
    where = f"JointTrajectoryConfig.{name}"
    array = as_finite_vector(getattr(config, name), where, NUM_JOINTS).copy()
    for index, value in enumerate(array):
        if positive and value <= 0.0:
            raise ValueError(f"{where}[{index}] must be > 0, got {value!r}")
    return array


class JointTrajectoryGenerator(LeafSystem):
    """Desired joint states that move the end effector to a target point.

    Every ``config.period`` (offset 0), when enabled: p_AT =
    target_in_arm_frame(X_WS, p_WT) from the current pose (or the p_AT frozen
    at the rising edge of ``enable`` when ``config.dynamic_correction`` is
    False), the inverse kinematics with workspace projection (on the torsion
    axis θ1 stays at its current desired value), the joint target clamped
    into the joint limits, then one ruckig step (position interface, target
    velocity and acceleration 0) from the desired state held in the Context.
    When disabled, or when an input it needs is not finite (or X_WS is not a
    proper rotation), it brakes to rest within the same limits (velocity
    interface, target velocity 0); a bad input is counted, never raised. The
    module docstring says how the position limits are kept.

    Input ports:

    * ``target_position_W`` (3, m, in W): the target point p_WT.
    * ``X_WS`` (abstract RigidTransform): the measured satellite pose in W.
    * ``enable`` (1): > 0.5 switches the robot on.

    Output ports, all computed from the discrete state only:

    * ``desired_positions`` (3, rad): q_d.
    * ``desired_velocities`` (3, rad/s): v_d.
    * ``desired_accelerations`` (3, rad/s²): a_d.
    * ``desired_state`` (6): [q_d, v_d], for Drake's PidController.
    * ``p_AT`` (3, m, in A): the target vector of the last update that ran
      the inverse kinematics.
    * ``target_reachable`` (1): 1.0 when that target was inside the workspace
      and its joint solution inside the joint limits, else 0.0.
    * ``rejected_inputs`` (1): the count below.

    Discrete state (one group each, in this order):

    * ``q_d`` (3, rad), ``v_d`` (3, rad/s), ``a_d`` (3, rad/s²): the desired
      kinematic state, the state of record of the ruckig loop.
    * ``p_AT`` (3, m, in A): the target vector last used; with
      ``dynamic_correction`` False it is the value frozen at the rising edge
      of ``enable`` (recomputed at every rising edge).
    * ``enabled`` (1): 1.0 while the robot is on with a valid target; it
      stays 0.0 through a rejected rising edge, so the next period retries.
    * ``target_reachable`` (1): as the output port.
    * ``rejected_inputs`` (1): number of periods in which an input the
      update needed (``enable``; ``target_position_W`` and ``X_WS`` when they
      are read) was rejected.

    Initially q_d = ``initial_positions``, v_d = a_d = 0, p_AT = the end
    effector there, not enabled, reachable 1.0, no rejected inputs.

    The system holds no ruckig object: each update builds its inputs from
    the discrete state and calls the offline ``calculate``, so two contexts
    (or clones) of one system give identical results in any interleaving.
    """

    def __init__(
        self,
        config: JointTrajectoryConfig,
        initial_positions,
        geometry: ArmGeometry = _DEFAULT_GEOMETRY,
    ):
        super().__init__()
        period = float(config.period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"JointTrajectoryConfig.period must be > 0 s, got {period!r}")
        self._period = period
        self._v_max = _limit_vector(config, "max_velocity", positive=True)
        self._a_max = _limit_vector(config, "max_acceleration", positive=True)
        self._j_max = _limit_vector(config, "max_jerk", positive=True)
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
        # Per joint, the longest move from rest that surely ends within half
        # a period. The jerk-limited rest-to-rest move of a distance d (jerk
        # ±j_max for τ, 2τ, τ) covers d = 2 j_max τ³ in 4τ with peak
        # acceleration j_max τ and peak velocity j_max τ²; ruckig's
        # time-optimal move is no longer. Half a period leaves ruckig's
        # rounding of its duration far behind.
        tau = np.minimum.reduce(
            [
                np.full(NUM_JOINTS, period / 8.0),
                self._a_max / self._j_max,
                np.sqrt(self._v_max / self._j_max),
            ]
        )
        self._settle_distance = 2.0 * self._j_max * tau**3
        self._dynamic_correction = bool(config.dynamic_correction)
        self._geometry = geometry

        self._target_port = self.DeclareVectorInputPort("target_position_W", 3)
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WS", AbstractValue.Make(RigidTransform())
        )
        self._enable_port = self.DeclareVectorInputPort("enable", 1)

        zeros = np.zeros(NUM_JOINTS)
        self._q_index = self.DeclareDiscreteState(q0)
        self._v_index = self.DeclareDiscreteState(zeros)
        self._a_index = self.DeclareDiscreteState(zeros)
        self._p_AT_index = self.DeclareDiscreteState(forward_kinematics(q0, geometry))
        self._enabled_index = self.DeclareDiscreteState([0.0])
        self._reachable_index = self.DeclareDiscreteState([1.0])
        self._rejected_index = self.DeclareDiscreteState([0.0])
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=0.0, update=self._update
        )

        self.DeclareStateOutputPort("desired_positions", self._q_index)
        self.DeclareStateOutputPort("desired_velocities", self._v_index)
        self.DeclareStateOutputPort("desired_accelerations", self._a_index)
        self.DeclareVectorOutputPort(
            "desired_state",
            2 * NUM_JOINTS,
            self._calc_desired_state,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareStateOutputPort("p_AT", self._p_AT_index)
        self.DeclareStateOutputPort("target_reachable", self._reachable_index)
        self.DeclareStateOutputPort("rejected_inputs", self._rejected_index)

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

    # ------------------------------------------------------------- callbacks

    def _calc_desired_state(self, context, output):
        q = context.get_discrete_state(self._q_index).get_value()
        v = context.get_discrete_state(self._v_index).get_value()
        output.SetFromVector(np.concatenate((q, v)))

    def _update(self, context, discrete_state):
        # Drake hands the handler a copy of the current discrete state, so
        # only the groups that change are written.
        state = context.get_discrete_state()
        was_enabled = state.get_vector(self._enabled_index).GetAtIndex(0) > 0.5
        enable = float(self._enable_port.Eval(context)[0])
        p_AT, rejected = None, not math.isfinite(enable)
        if enable > 0.5:
            if was_enabled and not self._dynamic_correction:
                p_AT = state.get_vector(self._p_AT_index).get_value()  # frozen at the edge
            else:
                p_AT = self._measured_target(context)
            rejected = p_AT is None
        if rejected:
            count = state.get_vector(self._rejected_index).GetAtIndex(0) + 1.0
            discrete_state.get_mutable_vector(self._rejected_index).SetAtIndex(0, count)
        enabled = p_AT is not None
        if enabled != was_enabled:
            discrete_state.get_mutable_vector(self._enabled_index).SetAtIndex(
                0, 1.0 if enabled else 0.0
            )

        q = state.get_vector(self._q_index).get_value()
        v = state.get_vector(self._v_index).get_value()
        a = state.get_vector(self._a_index).get_value()
        at_rest = not (v.any() or a.any())
        if enabled:
            discrete_state.get_mutable_vector(self._p_AT_index).SetFromVector(p_AT)
            goal, is_reachable = self._joint_goal(p_AT, q[0])
            discrete_state.get_mutable_vector(self._reachable_index).SetAtIndex(
                0, 1.0 if is_reachable else 0.0
            )
            if at_rest and (np.abs(goal - q) <= self._settle_distance).all():
                # From rest, a move this short ends within the period: the
                # step lands on the goal at rest (what _move_step returns
                # through _sample, without building a ruckig trajectory).
                # Dynamic correction moves a held goal by ~1e-9 rad a period.
                if not np.array_equal(q, goal):
                    discrete_state.get_mutable_vector(self._q_index).SetFromVector(goal)
                return
            q, v, a = self._move_step(q, v, a, goal)
        elif at_rest:
            return  # nothing to brake
        else:
            q, v, a = self._brake_step(q, v, a)
        discrete_state.get_mutable_vector(self._q_index).SetFromVector(q)
        discrete_state.get_mutable_vector(self._v_index).SetFromVector(v)
        discrete_state.get_mutable_vector(self._a_index).SetFromVector(a)

    # ---------------------------------------------------------------- pieces

    def _measured_target(self, context) -> np.ndarray | None:
        """p_AT from the current inputs, or None when they are not usable:
        not finite, or X_WS not a rotation (release builds of Drake do not
        check that themselves). Cheap checks: this runs every period."""
        p_WT = self._target_port.Eval(context)
        X_WS = self._pose_port.Eval(context)
        rotation = X_WS.rotation()
        R_WS = rotation.matrix()
        p_WS = X_WS.translation()
        if not math.isfinite(p_WT.sum() + R_WS.sum() + p_WS.sum()):
            return None
        # RᵀR = I within the tolerance (Drake's InvertAndCompose is Rᵀ R).
        if not rotation.InvertAndCompose(rotation).IsNearlyIdentity(ORTHONORMAL_TOLERANCE):
            return None
        return target_in_arm_frame_unchecked(R_WS, p_WS, p_WT)

    def _joint_goal(self, p_AT: np.ndarray, theta1: float) -> tuple[np.ndarray, bool]:
        """The IK joint target clamped into the limits, and its reachability."""
        x, y, z = p_AT.tolist()
        solution, reachable = inverse_kinematics_unchecked(x, y, z, self._geometry, float(theta1))
        # On three Python floats: cheaper than numpy here.
        goal = tuple(
            min(max(angle, low), high)
            for angle, low, high in zip(
                solution, self._q_min_floats, self._q_max_floats, strict=True
            )
        )
        return np.array(goal), reachable and goal == solution

    def _trajectory(
        self, interface, q, v, a, goal=None, synchronization=Synchronization.No
    ) -> Trajectory | None:
        """A ruckig trajectory from (q, v, a) to rest (at ``goal`` for the
        position interface), or None when ruckig fails. Ruckig objects live
        only in this call."""
        inp = InputParameter(NUM_JOINTS)
        inp.control_interface = interface
        inp.synchronization = synchronization
        # Limits in rad/s, rad/s², rad/s³ per joint. min/max_position stay at
        # ±inf: the community version ignores them (module docstring).
        inp.max_velocity = self._v_max
        inp.max_acceleration = self._a_max
        inp.max_jerk = self._j_max
        inp.current_position = q
        inp.current_velocity = v
        inp.current_acceleration = a
        inp.target_position = q if goal is None else goal
        inp.target_velocity = np.zeros(NUM_JOINTS)
        inp.target_acceleration = np.zeros(NUM_JOINTS)
        trajectory = Trajectory(NUM_JOINTS)
        try:
            # The Python binding raises on most errors instead of returning
            # an error Result; both mean "no trajectory".
            result = Ruckig(NUM_JOINTS).calculate(inp, trajectory)
        except RuckigError:
            return None
        return trajectory if result in _SUCCESS else None

    def _sample(self, trajectory: Trajectory, goal=None):
        """The state one period along ``trajectory``; at its end, exact rest."""
        if trajectory.duration <= self._period:
            # Snap to exact rest: ruckig's end state is within ~1e-10 rad of
            # the target in this loop, its velocity and acceleration ~1e-17.
            end = trajectory.at_time(trajectory.duration)[0] if goal is None else goal
            zeros = np.zeros(NUM_JOINTS)
            return np.array(end, dtype=float), zeros, zeros.copy()
        return tuple(np.array(x) for x in trajectory.at_time(self._period))

    def _brake(self, q, v, a) -> Trajectory:
        brake = self._trajectory(ControlInterface.Velocity, q, v, a)
        if brake is None:
            # Finite state inside the limits, one joint at a time: a bug.
            raise RuntimeError(
                f"ruckig found no brake from q = {q.tolist()}, v = {v.tolist()}, a = {a.tolist()}"
            )
        return brake

    def _brake_step(self, q, v, a):
        if not (v.any() or a.any()):
            return q, v, a  # at rest already: nothing to brake
        return self._clipped(*self._sample(self._brake(q, v, a)))

    def _brake_stays_inside(self, q, v, a) -> bool:
        return self._inside(self._brake(q, v, a).position_extrema)

    def _move_step(self, q, v, a, goal):
        """One period towards ``goal``, or of the brake (module docstring)."""
        # Time synchronisation (all joints arrive together) first. Its step 2
        # fails in rare states (16 of 72485 periods of random retargeting);
        # then each joint goes time-optimally on its own for this period.
        for synchronization in (Synchronization.Time, Synchronization.No):
            move = self._trajectory(ControlInterface.Position, q, v, a, goal, synchronization)
            if move is not None:
                break
        if move is not None:
            candidate = self._sample(move, goal)
            # A move whose whole path stays inside the limits needs no brake
            # check: the brake from any of its states is the shortest way to
            # rest and goes no further than the move itself does.
            if self._inside(move.position_extrema) or self._brake_stays_inside(*candidate):
                return self._clipped(*candidate)
        return self._brake_step(q, v, a)

    def _inside(self, extrema) -> bool:
        return all(
            bound.min >= low - _POSITION_SLACK and bound.max <= high + _POSITION_SLACK
            for bound, low, high in zip(extrema, self._q_min, self._q_max, strict=True)
        )

    def _clipped(self, q, v, a):
        # The brake check allows _POSITION_SLACK of rounding; the clip removes
        # it, so that q_d is inside the limits exactly.
        return np.clip(q, self._q_min, self._q_max), v, a
