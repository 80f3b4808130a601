"""The EPOS publisher: the simulated chaser's pose, checked, to the facility."""

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, ValueProducer

from saros_drake.config import HilConfig
from saros_drake.hil.quaternion import rotation_angle, slerp
from saros_drake.hil.sockets import UdpSender
from saros_drake.hil.wire import ChaserState, Status, pack
from saros_drake.kinematics import attitude_angles_unchecked, rotation_from_attitude_angles
from saros_drake.systems.leaf import DiscreteLeafSystem


@dataclass
class LinkFlags:
    """Status bits the real-time loop reports into the next datagram (for
    example DEADLINE_MISSED); outside-world bookkeeping, not sim state."""

    flags: Status = Status(0)


# Discrete state layout (one group).
_P = slice(0, 3)  # commanded p_FS (m)
_V = slice(3, 6)  # commanded velocity v_FS (m/s)
_Q = slice(6, 10)  # commanded quaternion of R_FS (w, x, y, z)
_COUNTS = slice(10, 14)  # cycles with: position, speed, acceleration clamp, non-finite
_INITIALIZED = 14
_STATUS = 15  # status bits of the last cycle
_STATE_SIZE = 16
#: What each entry of the clamp counts (``clamp_counts``) counts.
COUNT_NAMES = ("position", "speed", "acceleration", "non_finite")


class EposPublisher(DiscreteLeafSystem):
    """Sends the chaser state to EPOS, inside the facility's envelope.

    Every cycle (1/``rate`` s of simulated time) a discrete update maps the
    satellite pose into the facility frame F (p_FS = X_FW p_WS) and limits it:
    position into the workspace box, speed and acceleration of the commanded
    position, and angular speed (slerp towards the input). Each limit that
    acted sets its status bit and is counted; a non-finite input pose keeps
    the last commanded pose (NON_FINITE_REPLACED): no NaN is ever sent.

    Sending happens only in the forced publish event, which the real-time
    loop triggers once per cycle (``ForcedPublish``): it packs the command
    this cycle's update computes (the same function of the same state and
    inputs, so what is sent is what is stored) and sends it without blocking.
    The sender numbers the datagrams (+1 each: a gap at the receiver is a
    lost datagram; a skipped cycle shows as a jump of sim_time and the
    DEADLINE_MISSED bit) and counts send errors.

    Input ports:
        X_WS: abstract RigidTransform, the satellite pose in W.
        w_WS_S: vector(3), satellite angular velocity in S (rad/s).
        satellite_control_enable, robot_enable: vector(1) each, the triggers.
        status: vector(1), status bits from the receiver and the safety
            supervisor (TARGET_STALE, SAFETY_HOLD), OR-ed into the datagram.

    Output ports:
        commanded_p_FS: vector(3), the commanded position in F (m).
        commanded_quaternion_FS: vector(4), the commanded attitude of R_FS.
        clamp_counts: vector(4), cycles with a position, speed or
            acceleration clamp, and with a non-finite input.

    Discrete state: commanded p_FS (3), v_FS (3), quaternion (4), the four
    counts, an initialized flag, the last status bits.
    """

    def __init__(self, config: HilConfig, sender: UdpSender, link_flags: LinkFlags | None = None):
        super().__init__()
        self._period = 1.0 / float(config.rate)
        self._sender = sender
        self._link_flags = link_flags or LinkFlags()
        self._R_FW = rotation_from_attitude_angles(config.attitude_FW)
        self._p_FW = np.asarray(config.p_FW, dtype=float)
        self._low = np.asarray(config.workspace_min_F, dtype=float)
        self._high = np.asarray(config.workspace_max_F, dtype=float)
        self._max_speed = float(config.max_speed)
        self._max_acceleration = float(config.max_acceleration)
        self._step = self._max_speed * self._period
        self._dv = self._max_acceleration * self._period
        self._turn = float(config.max_angular_speed) * self._period

        self._pose = self.DeclareAbstractInputPort("X_WS", AbstractValue.Make(RigidTransform()))
        self._rate = self.DeclareVectorInputPort("w_WS_S", 3)
        self._control = self.DeclareVectorInputPort("satellite_control_enable", 1)
        self._robot = self.DeclareVectorInputPort("robot_enable", 1)
        self._status = self.DeclareVectorInputPort("status", 1)

        initial = np.zeros(_STATE_SIZE)
        initial[_Q] = [1.0, 0.0, 0.0, 0.0]
        self.DeclareDiscreteState(BasicVector(initial))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareForcedPublishEvent(self._send)
        # The cycle's command is computed once: the forced publish at t_k
        # sends it, and the update at t_k (the next AdvanceTo's first event)
        # makes it the state; both see the same state and pose.
        self._next = self.DeclareCacheEntry(
            "the next state: the command sent this cycle",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(_STATE_SIZE)),
                calc=lambda context, value: value.set_value(self._command(context)),
            ),
            prerequisites_of_calc={
                self.xd_ticket(),
                self.input_port_ticket(self._pose.get_index()),
            },
        )
        state = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "commanded_p_FS", 3, lambda c, o: o.SetFromVector(self._x(c)[_P]), state
        )
        self.DeclareVectorOutputPort(
            "commanded_quaternion_FS", 4, lambda c, o: o.SetFromVector(self._x(c)[_Q]), state
        )
        self.DeclareVectorOutputPort(
            "clamp_counts", 4, lambda c, o: o.SetFromVector(self._x(c)[_COUNTS]), state
        )

    @staticmethod
    def _x(context) -> np.ndarray:
        return context.get_discrete_state_vector().value()

    def _command(self, context) -> np.ndarray:
        """The next state: the input pose in F, inside the envelope."""
        x = self._x(context).copy()
        X_WS = self._pose.Eval(context)
        R_WS = X_WS.rotation().matrix()
        p_WS = X_WS.translation()
        status = Status(0)
        if not math.isfinite(R_WS.sum() + p_WS.sum()):
            x[_COUNTS.start + 3] += 1
            x[_V] = 0.0
            x[_STATUS] = float(Status.NON_FINITE_REPLACED)
            return x
        p = self._R_FW @ p_WS + self._p_FW
        q = RotationMatrix(self._R_FW @ R_WS).ToQuaternion().wxyz()
        clipped = np.clip(p, self._low, self._high)
        if not np.array_equal(clipped, p):
            status |= Status.POSITION_CLAMPED
            x[_COUNTS.start] += 1
        if x[_INITIALIZED] < 0.5:  # the first cycle starts at rest where it is
            x[_P], x[_V], x[_Q], x[_INITIALIZED] = clipped, 0.0, q, 1.0
            x[_STATUS] = float(status)
            return x
        # The velocity that reaches the input this cycle, capped by the speed
        # limit and by the speed from which the acceleration limit can still
        # stop at it (no overshoot); then the change of velocity is limited.
        delta = clipped - x[_P]
        distance = float(np.linalg.norm(delta))
        wanted = delta / self._period
        if distance > 0.0:
            cap = min(self._max_speed, math.sqrt(2.0 * self._max_acceleration * distance))
            if distance / self._period > cap:
                wanted = delta * (cap / distance)
                if distance > self._step:
                    status |= Status.SPEED_CLAMPED
        change = wanted - x[_V]
        size = float(np.linalg.norm(change))
        if size > self._dv:
            change *= self._dv / size
            status |= Status.ACCELERATION_CLAMPED
        delta = (x[_V] + change) * self._period
        q_last = x[_Q]
        if np.dot(q_last, q) < 0.0:  # the same rotation, the nearer hemisphere
            q = -q
        angle = rotation_angle(q_last, q)
        if angle > self._turn:
            q = slerp(q_last, q, self._turn / angle)
            status |= Status.SPEED_CLAMPED
        if status & Status.SPEED_CLAMPED:
            x[_COUNTS.start + 1] += 1
        if status & Status.ACCELERATION_CLAMPED:
            x[_COUNTS.start + 2] += 1
        x[_P] = x[_P] + delta
        x[_V] = delta / self._period
        x[_Q] = q
        x[_STATUS] = float(status)
        return x

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector().SetFromVector(self._next.Eval(context))

    def _send(self, context):
        x = self._next.Eval(context)
        quaternion = x[_Q]
        R_FS = RotationMatrix(Quaternion(quaternion)).matrix()
        w = self._rate.Eval(context)
        status = Status(int(x[_STATUS])) | Status(int(self._status.Eval(context)[0]))
        status |= self._link_flags.flags
        if not np.all(np.isfinite(w)):
            w = np.zeros(3)
            status |= Status.NON_FINITE_REPLACED
        message = ChaserState(
            sequence=self._sender.next_sequence,
            sim_time=context.get_time(),
            send_time=time.monotonic(),
            p_FS=x[_P],
            quaternion_FS=quaternion,
            attitude_angles=attitude_angles_unchecked(R_FS),
            w_FS_S=w,
            satellite_control=bool(self._control.Eval(context)[0] > 0.5),
            robot=bool(self._robot.Eval(context)[0] > 0.5),
            status=status,
        )
        self._sender.send(pack(message))
