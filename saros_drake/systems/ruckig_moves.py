"""Jerk-limited joint moves inside position limits: one ruckig step per period.

This module's one job is the ruckig motion planning of
:class:`~saros_drake.systems.joint_trajectory.JointTrajectoryGenerator`, on
plain numbers: given the velocity, acceleration and jerk limits, the joint
bounds and the period, the state one period along a move towards a joint
goal (or along the brake to rest). It knows nothing of Drake, Contexts or
ports; a :class:`RuckigMoves` never changes once built and holds no ruckig
object, so one instance serves every context (and clone) of the system.

Position limits. Ruckig's community version has ``min_position`` and
``max_position`` fields on its ``InputParameter`` but ignores them (only
Ruckig Pro enforces them): a trajectory that starts with a velocity towards a
nearby target overshoots the target, whatever the limits say. The planner
therefore keeps the joint limits itself:

1. the joint target handed to ruckig is clamped into [min_position,
   max_position] (by the caller, the generator's inverse kinematics);
2. every candidate next state is accepted only if the time-optimal *brake*
   from it (ruckig's velocity interface, target velocity and acceleration 0,
   each joint on its own) stays inside the limits;
3. otherwise the planner takes the next step of the brake from the current
   state instead.

Invariant: the brake from the current desired state stays inside the limits.
It holds at rest inside the limits (the initial state), rule 2 keeps it for an
accepted candidate, and for a brake step the brake from the next state is the
rest of the brake already known to stay inside (Bellman's principle for the
unique time-optimal single-joint brake). The desired position is the first
point of its own brake, so it never leaves the limits (a final clip removes
the rounding the check allows, at most 1e-10 rad). The velocity,
acceleration and jerk limits hold because every step is one period of a
ruckig trajectory through the current desired state (the generator follows
a move's plan from the state it started at: :meth:`plan`, :meth:`replay`,
:meth:`step_along`).

Non-optimal profiles. When a joint's state lies exactly on its velocity
limit, ruckig 0.19.4 may return a valid but longer, non-time-optimal
profile (8.88 s instead of 5.73 s at t = 172.875 s of Simulation 5), and
which one comes out flips on 1e-8 differences of its input. A plan is
expected to be the continuation of the previous one (its duration one
period shorter); one that is longer by more than ``_DURATION_SLACK`` (50 ms) is
planned again from limits relaxed by ``_RELAXATION`` (relative), which moves
the state off the limit, and the shorter plan is taken. The generator counts
these in its ``replans`` state.

Ruckig errors. The Python binding raises ``RuckigError`` rather than
returning an error ``Result``. Time synchronisation fails in rare states
(step 2); that period then moves each joint time-optimally on its own, and
if that fails too, it brakes. A brake that fails (finite state inside the
limits) is a bug and raises ``RuntimeError``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import (
    ControlInterface,
    InputParameter,
    Result,
    Ruckig,
    RuckigError,
    Synchronization,
    Trajectory,
)

# Slack (rad) of the position-limit check on a candidate's brake. Ruckig's own
# profiles end within ~1e-8 rad of their targets, so a brake towards a target
# *on* a limit may poke out by rounding; beyond this slack the candidate is
# refused (which only makes the arm brake one period earlier).
_POSITION_SLACK = 1e-10
# A plan longer than the continuation of the previous one by more than this
# (s) is checked against a plan from relaxed limits (module docstring). The
# non-optimal profiles are seconds longer; dynamic correction moves the goal
# and with it the duration by a few ms per period.
_DURATION_SLACK = 0.05
_RELAXATION = 1e-9
# Results of Ruckig.calculate that mean "a trajectory was computed".
_SUCCESS = (Result.Working, Result.Finished)


@dataclass(frozen=True)
class Limits:
    """Ruckig's velocity, acceleration and jerk limits of one move."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def scaled(self, factor: float) -> Limits:
        # Time scaling by 1/factor: velocity ∝ factor, acceleration ∝
        # factor², jerk ∝ factor³; the loads of the motion ∝ factor².
        if factor == 1.0:
            return self  # the usual case, every sample: no new arrays
        return Limits(self.velocity * factor, self.acceleration * factor**2, self.jerk * factor**3)


class RuckigMoves:
    """One-period steps of jerk-limited moves and brakes of ``dofs`` joints
    kept inside [``min_position``, ``max_position``] (module docstring).

    A state is three arrays (q, v, a) of ``dofs`` floats each; every call
    takes the :class:`Limits` of its move, so a retimed move passes its own.
    Each call builds a new ruckig object for its offline ``calculate``, so
    no ruckig state outlives a call, and nothing here changes after
    construction (the bounds are read-only copies): one object serves every
    Context of the system that holds it.
    """

    def __init__(self, min_position, max_position, period: float):
        self._q_min = np.array(min_position, dtype=float)
        self._q_max = np.array(max_position, dtype=float)
        self._q_min.flags.writeable = False
        self._q_max.flags.writeable = False
        self._dofs = len(self._q_min)
        self._period = float(period)

    def trajectory(
        self, interface, limits, q, v, a, goal=None, synchronization=Synchronization.No
    ) -> Trajectory | None:
        """A ruckig trajectory from (q, v, a) to rest (at ``goal`` for the
        position interface), or None when ruckig fails. Ruckig objects live
        only in this call."""
        dofs = self._dofs
        inp = InputParameter(dofs)
        inp.control_interface = interface
        inp.synchronization = synchronization
        # Limits in rad/s, rad/s², rad/s³ per joint. min/max_position stay at
        # ±inf: the community version ignores them (module docstring). Lists,
        # not arrays: the binding takes a list of three floats 5x faster.
        inp.max_velocity = limits.velocity.tolist()
        inp.max_acceleration = limits.acceleration.tolist()
        inp.max_jerk = limits.jerk.tolist()
        inp.current_position = q.tolist()
        inp.current_velocity = v.tolist()
        inp.current_acceleration = a.tolist()
        inp.target_position = (q if goal is None else goal).tolist()
        inp.target_velocity = [0.0] * dofs
        inp.target_acceleration = [0.0] * dofs
        trajectory = Trajectory(dofs)
        try:
            # The Python binding raises on most errors instead of returning
            # an error Result; both mean "no trajectory".
            result = Ruckig(dofs).calculate(inp, trajectory)
        except RuckigError:
            return None
        return trajectory if result in _SUCCESS else None

    def move(self, q, v, a, goal, limits) -> Trajectory | None:
        """The move from (q, v, a) to rest at ``goal``, or None when ruckig
        finds none."""
        # Time synchronisation (all joints arrive together) first. Its step 2
        # fails in rare states (16 of 72485 periods of random retargeting);
        # then each joint goes time-optimally on its own for this period.
        for synchronization in (Synchronization.Time, Synchronization.No):
            move = self.trajectory(
                ControlInterface.Position, limits, q, v, a, goal, synchronization
            )
            if move is not None:
                return move
        return None

    def plan(self, q, v, a, goal, limits, previous_duration):
        """The move from (q, v, a) to rest at ``goal`` (None when ruckig
        finds none), and whether it is the plan from barely relaxed limits
        that replaced a non-optimal profile (module docstring): a plan
        longer than ``previous_duration`` less a period, the continuation
        of the last one, is checked."""
        move = self.move(q, v, a, goal, limits)
        expected = previous_duration - self._period
        if move is not None and expected > 0.0 and move.duration > expected + _DURATION_SLACK:
            # Longer than the continuation of the last plan: ruckig may have
            # picked a non-optimal profile for a state on a limit (module
            # docstring); a plan from barely relaxed limits finds the
            # optimal one again.
            relaxed = self.move(q, v, a, goal, limits.scaled(1.0 + _RELAXATION))
            if relaxed is not None and relaxed.duration < move.duration - _DURATION_SLACK:
                return relaxed, True
        return move, False

    def replay(self, q, v, a, goal, limits, relaxed: bool):
        """The move :meth:`plan` gave from (q, v, a), computed again (ruckig
        is deterministic: the same inputs give the same trajectory)."""
        return self.move(q, v, a, goal, limits.scaled(1.0 + _RELAXATION) if relaxed else limits)

    def step_along(self, move, goal, elapsed: int, limits):
        """The state of ``move`` at the end of its period ``elapsed`` (0:
        the first), or None when there is no move or the step is refused
        (its brake would leave the position limits: brake instead)."""
        if move is None:
            return None
        candidate = self._sample(move, goal, (elapsed + 1) * self._period)
        # A move whose whole path stays inside the limits needs no brake
        # check: the brake from any of its states is the shortest way to
        # rest and goes no further than the move itself does.
        if self._inside(move.position_extrema) or self._brake_stays_inside(*candidate, limits):
            return self._clipped(*candidate)
        return None

    def brake_step(self, q, v, a, limits):
        """One period of the brake, and the brake's duration."""
        if not (v.any() or a.any()):
            return (q, v, a), 0.0  # at rest already: nothing to brake
        brake = self._brake(q, v, a, limits)
        return self._clipped(*self._sample(brake)), brake.duration

    def _sample(self, trajectory: Trajectory, goal=None, time: float | None = None):
        """The state ``time`` (by default one period) along ``trajectory``;
        at its end, exact rest."""
        time = self._period if time is None else time
        if trajectory.duration <= time:
            # Snap to exact rest: ruckig's end state is within ~1e-10 rad of
            # the target in this loop, its velocity and acceleration ~1e-17.
            end = trajectory.at_time(trajectory.duration)[0] if goal is None else goal
            zeros = np.zeros(self._dofs)
            return np.array(end, dtype=float), zeros, zeros.copy()
        return tuple(np.array(x) for x in trajectory.at_time(time))

    def _brake(self, q, v, a, limits) -> Trajectory:
        brake = self.trajectory(ControlInterface.Velocity, limits, q, v, a)
        if brake is None:
            # Finite state inside the limits, one joint at a time: a bug.
            raise RuntimeError(
                f"ruckig found no brake from q = {q.tolist()}, v = {v.tolist()}, a = {a.tolist()}"
            )
        return brake

    def _brake_stays_inside(self, q, v, a, limits) -> bool:
        return self._inside(self._brake(q, v, a, limits).position_extrema)

    def _inside(self, extrema) -> bool:
        return all(
            bound.min >= low - _POSITION_SLACK and bound.max <= high + _POSITION_SLACK
            for bound, low, high in zip(extrema, self._q_min, self._q_max, strict=True)
        )

    def _clipped(self, q, v, a):
        # The brake check allows _POSITION_SLACK of rounding; the clip removes
        # it, so that q_d is inside the limits exactly.
        return np.clip(q, self._q_min, self._q_max), v, a
