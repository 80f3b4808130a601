"""The EPOS receiver: target states from the facility, validated and counted."""

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from saros_drake.config import HilConfig, parse_address
from saros_drake.hil.sockets import UdpReceiver
from saros_drake.hil.wire import (
    MessageType,
    Status,
    TargetState,
    WireError,
    sequence_delta,
    unpack,
)
from saros_drake.kinematics import rotation_from_attitude_angles

#: Every way a datagram is rejected, in the order of the ``rejections``
#: output. The wire format's own kinds first, then the link's: a sender
#: other than the configured peer, a chaser state sent to the wrong end,
#: and the anti-replay window's three kinds.
REJECTION_KINDS = (
    "size",
    "magic",
    "version",
    "type",
    "crc",
    "non_finite",
    "field",
    "foreign",
    "wrong_message",
    "duplicate",
    "out_of_order",
    "replayed",
)
#: Sequence numbers within this many of the newest accepted one are
#: remembered: an old one inside the window is a duplicate or out of order,
#: older than the window it is a replay.
REPLAY_WINDOW = 64


@dataclass
class ReceiverState:
    """The receiver's abstract state (copied by Drake at every update)."""

    p_FT: np.ndarray
    #: Newest accepted sequence number, None before the first.
    newest: int | None = None
    #: Bit i set: sequence newest - i was accepted.
    seen: int = 0
    #: Simulated time (s) of the newest accepted datagram.
    received_at: float = -math.inf
    accepted: int = 0
    #: Sequence numbers skipped and not (yet) seen: datagrams lost on the way.
    lost: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECTION_KINDS, 0))

    def copy(self) -> "ReceiverState":
        return dataclasses.replace(self, p_FT=self.p_FT.copy(), rejected=dict(self.rejected))


class EposReceiver(LeafSystem):
    """Takes target states from the facility, keeps the newest valid one.

    Every cycle (1/``rate`` s of simulated time) an unrestricted update
    drains the injected socket. A datagram is accepted only if it comes from
    the configured peer, decodes (magic, version, type, size, CRC, finite
    fields), is a target state, and its sequence number is newer than any
    accepted before (an anti-replay window of 64: an old number inside it is
    a duplicate or out of order, older is a replay). Every other datagram is
    rejected and counted by kind; accepted + rejected = received.

    Output ports:
        target_position_W: vector(3), the newest valid target point in W,
            p_WT = X_WF p_FT (m); before any, ``initial_target_W``.
        target_age: vector(1), simulated seconds since it arrived (inf
            before any).
        stale: vector(1), 1.0 when the age exceeds ``stale_timeout``.
        status: vector(1), Status.TARGET_STALE when stale, else 0.
        rejections: vector(len(REJECTION_KINDS)), counts by kind.
        accepted: vector(1), datagrams accepted.
        lost: vector(1), sequence numbers skipped and not seen later.

    Abstract state: :class:`ReceiverState`.
    """

    def __init__(self, config: HilConfig, socket: UdpReceiver, initial_target_W):
        super().__init__()
        self._period = 1.0 / float(config.rate)
        self._socket = socket
        self._timeout = float(config.stale_timeout)
        R_FW = rotation_from_attitude_angles(config.attitude_FW)
        self._R_WF = R_FW.T
        self._p_FW = np.asarray(config.p_FW, dtype=float)
        if config.peer:
            self._peer = parse_address(config.peer, "hil.peer", port_required=False)
        else:
            self._peer = (parse_address(config.epos_address, "hil.epos_address")[0], None)
        p_FT0 = R_FW @ np.asarray(initial_target_W, dtype=float) + self._p_FW
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(ReceiverState(p_FT=p_FT0)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        state = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort(
            "target_position_W", 3, lambda c, o: o.SetFromVector(self._p_WT(c)), state
        )
        self.DeclareVectorOutputPort(
            "target_age", 1, lambda c, o: o.SetAtIndex(0, self._age(c)), {self.all_sources_ticket()}
        )
        self.DeclareVectorOutputPort(
            "stale",
            1,
            lambda c, o: o.SetAtIndex(0, float(self._stale(c))),
            {self.all_sources_ticket()},
        )
        self.DeclareVectorOutputPort(
            "status",
            1,
            lambda c, o: o.SetAtIndex(0, float(Status.TARGET_STALE if self._stale(c) else 0)),
            {self.all_sources_ticket()},
        )
        self.DeclareVectorOutputPort(
            "rejections",
            len(REJECTION_KINDS),
            lambda c, o: o.SetFromVector([self._get(c).rejected[k] for k in REJECTION_KINDS]),
            state,
        )
        self.DeclareVectorOutputPort(
            "accepted", 1, lambda c, o: o.SetAtIndex(0, self._get(c).accepted), state
        )
        self.DeclareVectorOutputPort(
            "lost", 1, lambda c, o: o.SetAtIndex(0, self._get(c).lost), state
        )

    def _get(self, context) -> ReceiverState:
        return context.get_abstract_state(self._state_index).get_value()

    def _p_WT(self, context) -> np.ndarray:
        return self._R_WF @ (self._get(context).p_FT - self._p_FW)

    def _age(self, context) -> float:
        return context.get_time() - self._get(context).received_at

    def _stale(self, context) -> bool:
        return not self._age(context) <= self._timeout

    def receiver_state(self, context) -> ReceiverState:
        """A copy of the state, from this system's context."""
        return self._get(context).copy()

    def _from_peer(self, address) -> bool:
        host, port = self._peer
        return address[0] == host and (port is None or address[1] == port)

    def _update(self, context, state):
        current = self._get(context).copy()
        for datagram, address in self._socket.receive():
            kind = self._judge(current, datagram, address, context.get_time())
            if kind is None:
                current.accepted += 1
            else:
                current.rejected[kind] += 1
        state.get_mutable_abstract_state(self._state_index).set_value(current)

    def _judge(self, current: ReceiverState, datagram: bytes, address, now: float):
        """None when ``datagram`` is accepted (and folded into ``current``),
        else the kind of rejection."""
        if not self._from_peer(address):
            return "foreign"
        try:
            message = unpack(datagram)
        except WireError as error:
            return error.kind if error.kind in REJECTION_KINDS else "field"
        if message.message_type != MessageType.TARGET_STATE:
            return "wrong_message"
        assert isinstance(message, TargetState)
        sequence = message.sequence
        if current.newest is not None:
            age = sequence_delta(current.newest, sequence)
            if age >= 0:  # not newer
                if age >= REPLAY_WINDOW:
                    return "replayed"
                if current.seen >> age & 1:
                    return "duplicate"
                # Late, not lost: counted once as out of order, and marked
                # seen so that a copy of it is a duplicate.
                current.seen |= 1 << age
                current.lost -= 1
                return "out_of_order"
            shift = -age
            current.lost += shift - 1
            current.seen = ((current.seen << shift) | 1) & ((1 << REPLAY_WINDOW) - 1)
        else:
            current.seen = 1
        current.newest = sequence
        current.p_FT = np.array(message.p_FT, dtype=float)
        current.received_at = now
        return None
