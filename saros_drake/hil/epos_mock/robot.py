"""The emulated facility robot (the KUKA robot carrying the chaser mock-up).

State: position p_FS (m), velocity v_FS (m/s) and orientation quaternion
q_FS (w, x, y, z), all in the facility frame F. A CHASER_STATE that is the
newest of the chaser stream (not a duplicate, not out of order) becomes the
*command* (its p_FS and quaternion_FS) ``--latency`` seconds after it was
received. The first command places the robot at the commanded pose at rest
(the facility is brought to the chaser's start pose before a run); until
then the pose is unknown and target states say ``chaser_pose_valid = False``.

Translation is vector-rate-limited tracking on a grid of h = 1/1024 s
(``STEP``) that starts where the first command becomes due; a command
becomes active at the first grid point at or after its due time (so the
latency is rounded up by less than 1 ms). Each step, with e = p_cmd − p:

    speed = min(v_max, |e| / h, a_max·h·(sqrt(1/4 + 2|e|/(a_max·h²)) − 1/2))
    v_des = speed · e/|e|
    v    += (v_des − v) · min(1, a_max·h / |v_des − v|)
    p    += v · h          (p = p_cmd exactly when the |e|/h term is reached)

The third term is the discrete-time braking speed: the speed from which
steps of deceleration a_max·h stop exactly at the command (it tends to
sqrt(2·a_max·|e|) as h → 0). Between grid points the reported p and v are
interpolated linearly (q by slerp). So |v| ≤ ``--max-speed`` always (v is a
convex combination of vectors of norm ≤ v_max), and between any two reported
times t1 < t2: |v(t2) − v(t1)| ≤ ``--max-acceleration``·(t2 − t1) and
|p(t2) − p(t1)| ≤ v_max·(t2 − t1). The limits hold between any two logged
rows, not only per step. A step command from rest moves along the straight
line with a trapezoidal (or triangular) speed profile, arrives a few steps
(measured: 3-4 ms) after the continuous-time optimum (d/v_max + v_max/a_max,
or 2·sqrt(d/a_max) for a short move), may overshoot by at most a_max·h²/8
(1.2e-7 m at 1 m/s²) just before the end, and ends exactly on the command.
Orientation turns towards the commanded quaternion along the shortest arc
(``saros_drake.hil.quaternion.slerp``) by at most ``--max-angular-speed``·h
per step, with no angular-acceleration limit, and lands exactly on the
commanded quaternion.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from saros_drake.hil.quaternion import rotation_angle, slerp
from saros_drake.hil.wire import ChaserState

#: The robot's integration step (s): 1/1024 s is exact in binary, so the grid
#: times origin + k·STEP carry no rounding drift between steps.
STEP = 1.0 / 1024.0


def _braking_speed(distance: float, a_max: float, h: float) -> float:
    """Largest speed from which steps of h at deceleration a_max stop within distance."""
    ah = a_max * h
    return ah * (math.sqrt(0.25 + 2.0 * distance / (ah * h)) - 0.5)


class EmulatedRobot:
    """The facility robot: pose tracking with latency and limits (module docstring).

    Integrated on a grid of ``STEP`` seconds that starts where the first
    command becomes due; ``advance(t)`` reports the state at any time t by
    interpolating between the two grid states around it (linear for p and v,
    slerp for q), so the limits hold between any two reported states.
    Attributes after ``advance(t)``: ``valid``, ``p_FS`` (m), ``v_FS``
    (m/s), ``q_FS`` (w, x, y, z), ``command_sequence`` and
    ``command_sim_time`` of the active command, and ``command_applied_at``,
    the (monotonic) grid time it became active.
    """

    def __init__(
        self,
        max_speed: float,
        max_acceleration: float,
        max_angular_speed: float,
        latency: float = 0.0,
    ):
        self.max_speed = max_speed
        self.max_acceleration = max_acceleration
        self.max_angular_speed = max_angular_speed
        self.latency = latency
        self.valid = False
        self.p_FS = np.zeros(3)
        self.v_FS = np.zeros(3)
        self.q_FS = np.array([1.0, 0.0, 0.0, 0.0])
        self.command_sequence: int | None = None
        self.command_sim_time = 0.0
        self.command_applied_at = 0.0
        self._pending: deque = deque(maxlen=100_000)  # (due, sequence, sim_time, p, q)
        self._origin = 0.0  # monotonic s of grid point 0
        self._k = 0  # the grid point at or before ``time``
        self._p_cmd = np.zeros(3)
        self._q_cmd = np.array([1.0, 0.0, 0.0, 0.0])
        self._now = (np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))  # at k
        self._next = self._now  # at k + 1, under the command active at k

    def command(self, receive_time: float, state: ChaserState) -> None:
        """The chaser state received at ``receive_time`` becomes due after the latency."""
        # The wire guarantees a unit quaternion (to 1e-6): kept as sent, so that
        # the robot lands on exactly the commanded one.
        self._pending.append(
            (
                receive_time + self.latency,
                state.sequence,
                state.sim_time,
                np.array(state.p_FS, dtype=float),
                np.array(state.quaternion_FS, dtype=float),
            )
        )

    def _grid(self, k: int) -> float:
        return self._origin + k * STEP

    def _apply_due(self, t: float) -> None:
        """Makes the newest command due at or before time t the active one."""
        while self._pending and self._pending[0][0] <= t:
            _, sequence, sim_time, p, q = self._pending.popleft()
            self.command_sequence, self.command_sim_time = sequence, sim_time
            self.command_applied_at = t
            self._p_cmd, self._q_cmd = p, q

    def advance(self, t: float) -> None:
        """Integrates to monotonic time ``t`` (not before the last call)."""
        if not self.valid:
            if not self._pending or self._pending[0][0] > t:
                return
            self._origin = self._pending[0][0]
            self._apply_due(self._origin)
            self._now = (self._p_cmd.copy(), np.zeros(3), self._q_cmd.copy())
            self._k = 0
            self._next = self._step(*self._now)
            self.valid = True
        while self._grid(self._k + 1) <= t:
            self._k += 1
            self._now = self._next
            self._apply_due(self._grid(self._k))
            self._next = self._step(*self._now)
        f = min(1.0, max(0.0, (t - self._grid(self._k)) / STEP))
        (p0, v0, q0), (p1, v1, q1) = self._now, self._next
        self.p_FS = p0 + f * (p1 - p0)
        self.v_FS = v0 + f * (v1 - v0)
        if f == 0.0 or np.array_equal(q0, q1):
            self.q_FS = q0.copy()
        else:
            self.q_FS = q1.copy() if f == 1.0 else slerp(q0, q1, f)

    def _step(self, p: np.ndarray, v: np.ndarray, q: np.ndarray) -> tuple:
        """The grid state one STEP after (p, v, q) under the active command."""
        h, a_max = STEP, self.max_acceleration
        e = self._p_cmd - p
        distance = float(np.linalg.norm(e))
        speed = 0.0
        if distance > 0.0:
            speed = min(self.max_speed, distance / h, _braking_speed(distance, a_max, h))
            v_des = e * (speed / distance)
        else:
            v_des = np.zeros(3)
        dv = v_des - v
        change = float(np.linalg.norm(dv))
        if change > a_max * h:
            dv = dv * (a_max * h / change)
        v_next = v + dv
        if change <= a_max * h and distance > 0.0 and speed == distance / h:
            p_next = self._p_cmd.copy()  # lands exactly on the command
        else:
            p_next = p + v_next * h
        angle = rotation_angle(q, self._q_cmd)
        max_angle = self.max_angular_speed * h
        if angle <= max_angle:
            q_next = self._q_cmd.copy()
        else:
            q_next = slerp(q, self._q_cmd, max_angle / angle)
        return p_next, v_next, q_next
