"""The EPOS receiver: target states from the facility, validated and counted.

What the receiver trusts, in the order it checks (``judge``, a pure
function of the state, the datagram, its sender and the wall clock):

1. the sender: only the configured peer, address and port (or any port of
   the peer's host when the port is left open): else ``foreign``;
2. with a key, the signature (``saros_drake.hil.auth``), before any field
   is read: else ``signature``;
3. the wire format (``saros_drake.hil.wire.unpack``): its own kinds;
4. the message type: a target state, else ``wrong_message``;
5. the facility: the target point inside the target robot's workspace box,
   else ``outside_workspace``;
6. the sequence number against an anti-replay window of 64
   (``saros_drake.hil.sequence``): ``duplicate``, ``out_of_order``; a
   number more than 64 ahead of the newest or behind
   the window is a jump (a restarted facility, or someone else's frame): it
   is accepted only as the third of three consecutive numbers whose send
   times increase and whose points are consistent with each other, and
   until then counted as ``sequence_jump``; each costs O(1) time and memory
   whatever its size;
7. with a key, the signing timestamp: newer than the newest accepted one
   (and, for a stream's first datagram, within a minute of the wall clock),
   else ``replayed``;
8. the motion: the point may have moved at most ``target_max_speed`` times
   the send time elapsed since the newest accepted one (plus 1 mm of
   measurement noise), else ``too_fast``.

Only a datagram that passes all of them is acted on. Every datagram is
counted exactly once: accepted + rejected = received.

The loop's delay (wire version 2's applied echo). An accepted target state
that names the newest chaser state the facility applied (sequence s, at T2
on its clock) gives one round trip: (T4 − T1) − (T3 − T2), with T1 our
clock when s was sent, T3 the target state's send time (its clock) and T4
our clock when we read it; it is recorded per datagram and smoothed as TCP
smooths its RTT (gain 1/8). The target's velocity is estimated from
consecutive accepted points (their send times; an exponential filter of
time constant ``VELOCITY_TIME_CONSTANT``). With ``hil.target_prediction``
the target the arm is given is extrapolated to the moment the facility will
apply the chaser state computed now: p_FT + v·h, with the horizon h = (time
since the target state was read) + the smoothed round trip (the part of
its age before we read it and the delay until the facility applies ours:
T4 − T3 and T2 − T1 of the next one, whose sum the round trip measures
without the two hosts' clocks having to agree), at most
``MAX_PREDICTION_HORIZON`` and inside the target workspace box.
"""

import math
import struct
import sys
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue

from saros_drake.config import HilConfig
from saros_drake.hil import sequence as sequence_window
from saros_drake.hil import wire
from saros_drake.hil.auth import SignatureError, fresh, verify
from saros_drake.hil.wire import (
    VERSION,
    MessageType,
    Status,
    TargetState,
    WireError,
    next_sequence,
    unpack,
)
from saros_drake.kinematics import rotation_from_attitude_angles
from saros_drake.systems.leaf import DiscreteLeafSystem

#: Every way a datagram is rejected, in the order of the ``rejections``
#: output: the sender, the signature, the wire format's own kinds, then the
#: content (type, workspace), the anti-replay window and the motion.
#: The wire's kinds come from its error classes (``wire.REJECTION_KINDS``);
#: the order is the record's verdict codes, so a kind is only ever appended.
REJECTION_KINDS = (
    "foreign",
    SignatureError.kind,
    *wire.REJECTION_KINDS,
    "wrong_message",
    "outside_workspace",
    "duplicate",
    "out_of_order",
    "sequence_jump",
    "replayed",
    "too_fast",
)
#: Sequence numbers within this many of the newest accepted one are
#: remembered: an old one inside the window is a duplicate or out of order;
#: a step further ahead, or older than the window, is a jump.
REPLAY_WINDOW = 64
#: A jump is accepted at the last of this many consecutive, consistent
#: sequence numbers.
RESYNC_FRAMES = 3
#: Measurement noise allowed on top of the speed limit (m).
POSITION_TOLERANCE = 1e-3
#: Lines reported at most; then one saying that more were suppressed.
MAX_ALERTS = 50
#: Distinct foreign senders reported at most (each one once).
MAX_FOREIGN_REPORTED = 5
#: How often the alerts are printed (s of simulated time): at once for a
#: person, and no Python call in every 4 ms cycle.
ALERT_PERIOD = 0.1
#: The target velocity filter's time constant (s): the estimate follows a
#: change of the target's velocity within a few tenths of a second.
VELOCITY_TIME_CONSTANT = 0.1
#: The gain of the round-trip smoothing (TCP's SRTT gain).
ROUND_TRIP_GAIN = 1.0 / 8.0
#: A round-trip sample outside [0, this] (s) is not believed (a facility
#: echoing a sequence it was never sent, a clock step): recorded as NaN.
MAX_ROUND_TRIP = 1.0
#: The predictor extrapolates at most this far ahead (s).
MAX_PREDICTION_HORIZON = 0.25
#: The record's verdict of each rejection kind (0 is accepted).
VERDICTS = {kind: 1 + index for index, kind in enumerate(REJECTION_KINDS)}

Address = tuple[str, int]

#: What to check, by the kind that rejected every datagram of a silence.
_HINTS = {
    "foreign": "the facility's address and port (--epos, --peer)",
    "signature": "that both ends use the same --key-file (or neither)",
    "size": "the wire version and that both ends use a key, or neither",
    "version": "the wire version of both ends",
    "wrong_message": "that the facility, not another saros, answers",
    "outside_workspace": "hil.p_FW and hil.target_workspace_min_F/max_F",
    "too_fast": "hil.target_max_speed and the facility's target data",
    "sequence_jump": "the facility's sequence numbers",
    "replayed": "the clocks of both hosts (within a minute) and the key",
}


@dataclass(frozen=True)
class LinkRules:
    """What the receiver checks against: resolved before the run."""

    #: The only sender accepted: (IPv4 address, port), port None = any.
    peer: tuple[str, int | None]
    #: The shared secret, or None for an unauthenticated link.
    key: bytes | None
    #: The target robot's workspace in F (m) and its speed limit (m/s).
    low_F: np.ndarray
    high_F: np.ndarray
    max_speed: float

    @classmethod
    def from_config(
        cls, config: HilConfig, peer: tuple[str, int | None], key: bytes | None = None
    ) -> "LinkRules":
        return cls(
            peer=peer,
            key=key,
            low_F=np.asarray(config.target_workspace_min_F, dtype=float),
            high_F=np.asarray(config.target_workspace_max_F, dtype=float),
            max_speed=float(config.target_max_speed),
        )

    def from_peer(self, address: Address) -> bool:
        host, port = self.peer
        return address[0] == host and (port is None or address[1] == port)


def peer_text(peer: tuple[str, int | None]) -> str:
    """A peer as HOST:PORT, or "HOST (any port)"."""
    host, port = peer
    return f"{host}:{port}" if port is not None else f"{host} (any port)"


@dataclass(frozen=True)
class Candidate:
    """The run of consecutive sequence numbers a jump is waiting on."""

    sequence: int
    count: int
    p_FT: np.ndarray
    send_time: float
    stamp: int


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
    #: The sender's send time (s, its clock) and, with a key, the signing
    #: timestamp (µs) of the newest accepted datagram.
    send_time: float = math.nan
    stamp: int = 0
    #: A jump under way (None: none).
    candidate: Candidate | None = None
    accepted: int = 0
    #: Sequence numbers skipped and not (yet) seen: datagrams lost on the way.
    lost: int = 0
    #: Jumps accepted (a restarted facility).
    resynchronized: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECTION_KINDS, 0))
    #: What was reported, one line each, in order (the printer prints each
    #: once; the protocol lists them).
    alerts: tuple[str, ...] = ()
    #: Foreign senders already reported.
    foreign_reported: tuple[Address, ...] = ()
    #: Whether the current silence (no valid target state for
    #: ``first_target_timeout``) is reported, and the rejection counts when
    #: the last valid one arrived (to say what came instead).
    silence_reported: bool = False
    rejected_mark: tuple[int, ...] = (0,) * len(REJECTION_KINDS)
    #: Whether a datagram of another wire version was reported.
    version_reported: bool = False
    #: The applied echo of the newest accepted target state: the chaser
    #: sequence and the facility's time it was applied (None: no echo).
    applied_sequence: int | None = None
    applied_time: float = math.nan
    #: The target's estimated velocity in F (m/s) and how many point pairs
    #: it has seen since the stream (re)started.
    velocity_F: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity_samples: int = 0
    #: The smoothed round-trip delay (s; NaN before the first sample), the
    #: newest sample, and how many samples there were.
    round_trip: float = math.nan
    last_round_trip: float = math.nan
    round_trip_samples: int = 0

    def copy(self) -> "ReceiverState":
        """A copy whose mutable fields (p_FT, rejected, velocity_F) are its
        own; the rest is immutable (numbers, tuples, the frozen Candidate,
        whose p_FT nothing writes to) and shared."""
        # Not dataclasses.replace, which re-runs __init__ on every field:
        # this runs twice a 4 ms cycle of the link (below).
        copied = object.__new__(ReceiverState)
        copied.__dict__.update(self.__dict__)
        copied.p_FT = self.p_FT.copy()
        copied.rejected = dict(self.rejected)
        copied.velocity_F = self.velocity_F.copy()
        return copied

    def __deepcopy__(self, memo) -> "ReceiverState":
        # Drake clones an abstract state with copy.deepcopy before every
        # update; the generic deepcopy walks every field: 75 µs a copy on
        # this VM, against 11 µs for this.
        return self.copy()


def _plausible(p_FT, send_time: float, p_ref, send_time_ref: float, max_speed: float) -> bool:
    """Whether the point can have moved from p_ref to p_FT in the send time
    between them at ``max_speed`` (plus the measurement noise)."""
    elapsed = max(send_time - send_time_ref, 0.0)
    reach = max_speed * elapsed + POSITION_TOLERANCE
    return float(np.linalg.norm(np.subtract(p_FT, p_ref))) <= reach


def judge(state: ReceiverState, rules: LinkRules, datagram, address, now: float, wall: int):
    """None when ``datagram`` from ``address`` is accepted (and folded into
    ``state``, simulated time ``now``, wall clock ``wall`` in µs), else the
    kind of rejection (``state`` may then hold a jump's candidate)."""
    if not rules.from_peer(address):
        return "foreign"
    stamp = 0
    if rules.key is not None:
        try:
            datagram, stamp = verify(rules.key, datagram)
        except SignatureError:
            return "signature"
    try:
        message = unpack(datagram)
    except WireError as error:
        return error.kind
    if message.message_type != MessageType.TARGET_STATE:
        return "wrong_message"
    assert isinstance(message, TargetState)
    p_FT = message.p_FT
    if not (np.all(p_FT >= rules.low_F) and np.all(p_FT <= rules.high_F)):
        return "outside_workspace"
    sequence, send_time = message.sequence, message.send_time
    keyed = rules.key is not None
    where, n = sequence_window.locate(state.newest, sequence, REPLAY_WINDOW)
    if where == "first":
        if keyed and not fresh(stamp, wall):
            return "replayed"
        return _accept(state, message, stamp, now, all_seen=True)
    if where == "behind":
        if sequence_window.arrived(state.seen, n):
            return "duplicate"
        # Late, not lost: counted once as out of order, and marked seen so
        # that a copy of it is a duplicate.
        state.seen = sequence_window.mark(state.seen, n)
        state.lost -= 1
        return "out_of_order"
    if keyed and stamp <= state.stamp:
        return "replayed"
    if where == "ahead":
        if not _plausible(p_FT, send_time, state.p_FT, state.send_time, rules.max_speed):
            return "too_fast"
        state.lost += n - 1
        state.seen = sequence_window.advance(state.seen, n, REPLAY_WINDOW)
        return _accept(state, message, stamp, now)
    # A jump: the window moves only at the end of a consistent run.
    previous = state.candidate
    consistent = (
        previous is not None
        and sequence == next_sequence(previous.sequence)
        and send_time > previous.send_time
        and (not keyed or stamp > previous.stamp)
        and _plausible(p_FT, send_time, previous.p_FT, previous.send_time, rules.max_speed)
    )
    if keyed and not fresh(stamp, wall):
        consistent = False
    count = previous.count + 1 if consistent else 1
    if count < RESYNC_FRAMES:
        state.candidate = Candidate(sequence, count, p_FT, send_time, stamp)
        return "sequence_jump"
    state.resynchronized += 1
    return _accept(state, message, stamp, now, all_seen=True)


def _accept(state, message: TargetState, stamp: int, now: float, *, all_seen=False) -> None:
    if all_seen:
        # A stream's first number (or the first after a jump): the numbers
        # before it belong to no stream we know, so none of them counts as
        # lost or out of order later.
        state.seen = sequence_window.full(REPLAY_WINDOW)
        state.velocity_F = np.zeros(3)
        state.velocity_samples = 0
    else:
        elapsed = message.send_time - state.send_time
        if elapsed > 0.0:
            sample = (np.asarray(message.p_FT) - state.p_FT) / elapsed
            gain = min(1.0, elapsed / VELOCITY_TIME_CONSTANT)
            if state.velocity_samples == 0:
                gain = 1.0
            state.velocity_F = state.velocity_F + gain * (sample - state.velocity_F)
            state.velocity_samples += 1
    if message.applied_valid:
        state.applied_sequence = message.applied_sequence
        state.applied_time = message.applied_time
    else:
        state.applied_sequence = None
        state.applied_time = math.nan
    state.newest = message.sequence
    state.p_FT = np.array(message.p_FT, dtype=float)
    state.received_at = now
    state.send_time = message.send_time
    state.stamp = stamp
    state.candidate = None
    state.accepted += 1
    return None


class AlertPrinter:
    """Prints each of the receiver's alerts once, on one line of stderr.

    How many it has printed is outside-world bookkeeping (like a sender's
    counters); the alerts themselves are the receiver's state.
    """

    def __init__(self, prefix: str = "saros hil: ", stream=None):
        self._prefix = prefix
        self._stream = stream  # None: sys.stderr when printing (capturable)
        self.printed = 0

    def report(self, alerts: tuple[str, ...]) -> None:
        stream = self._stream or sys.stderr
        for text in alerts[self.printed :]:
            print(self._prefix + text, file=stream, flush=True)
        self.printed = len(alerts)


class EposReceiver(DiscreteLeafSystem):
    """Takes target states from the facility, keeps the newest valid one.

    Every cycle (1/``rate`` s of simulated time) an unrestricted update
    drains the injected socket and judges each datagram (``judge``, see the
    module docstring); every datagram not accepted is counted by kind. The
    socket (a ``UdpReceiver``, or the record of a run in ``saros replay``)
    is the update's only outside input: ``drain(now)`` gives the datagrams
    with the times they were read and the wall clock, ``sent_at(s)`` the
    time chaser state s left, and ``judged`` takes each verdict and round
    trip back for the record.

    It also says at once when the loop is open: no valid target state for
    ``first_target_timeout`` s since the start or since the last one, or a
    sender other than the peer talking, each becomes one line in the
    ``alerts`` of the state (what happened and what to check) that a
    publish event every ``ALERT_PERIOD`` hands to the injected
    :class:`AlertPrinter`.

    Output ports:
        target_position_W: vector(3), the newest valid target point in W,
            p_WT = X_WF p_FT (m), with ``hil.target_prediction``
            extrapolated (module docstring); before any,
            ``initial_target_W``.
        target_age: vector(1), simulated seconds since it arrived (inf
            before any).
        stale: vector(1), 1.0 when the age exceeds ``stale_timeout``.
        status: vector(1), Status.TARGET_STALE when stale, else 0.
        rejections: vector(len(REJECTION_KINDS)), counts by kind.
        accepted: vector(1), datagrams accepted.
        lost: vector(1), sequence numbers skipped and not seen later.

    Abstract state: :class:`ReceiverState`.
    """

    def __init__(
        self,
        config: HilConfig,
        socket,
        initial_target_W,
        *,
        rules: LinkRules,
        alerts: AlertPrinter | None = None,
    ):
        super().__init__()
        self._period = 1.0 / float(config.rate)
        self._socket = socket
        self._rules = rules
        self._timeout = float(config.stale_timeout)
        self._silence = float(config.first_target_timeout)
        self._printer = alerts
        self._predict = bool(config.target_prediction)
        R_FW = rotation_from_attitude_angles(config.attitude_FW)
        self._R_WF = R_FW.T
        self._p_FW = np.asarray(config.p_FW, dtype=float)
        p_FT0 = R_FW @ np.asarray(initial_target_W, dtype=float) + self._p_FW
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(ReceiverState(p_FT=p_FT0)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        if alerts is not None:
            self.DeclarePeriodicPublishEvent(ALERT_PERIOD, 0.0, self._print_alerts)
        state = {self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort(
            "target_position_W",
            3,
            lambda c, o: o.SetFromVector(self._p_WT(c)),
            state | {self.time_ticket()} if self._predict else state,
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
        state = self._get(context)
        p_FT = state.p_FT
        if self._predict and state.velocity_samples > 0:
            p_FT = self._predicted(state, context.get_time())
        return self._R_WF @ (p_FT - self._p_FW)

    def _predicted(self, state: ReceiverState, now: float) -> np.ndarray:
        """The target extrapolated to when the facility applies the chaser
        state computed at ``now`` (module docstring)."""
        round_trip = state.round_trip if math.isfinite(state.round_trip) else 0.0
        horizon = min(max(now - state.received_at + round_trip, 0.0), MAX_PREDICTION_HORIZON)
        velocity = state.velocity_F
        speed = float(np.linalg.norm(velocity))
        if speed > self._rules.max_speed:
            velocity = velocity * (self._rules.max_speed / speed)
        return np.clip(state.p_FT + velocity * horizon, self._rules.low_F, self._rules.high_F)

    def _age(self, context) -> float:
        return context.get_time() - self._get(context).received_at

    def _stale(self, context) -> bool:
        return not self._age(context) <= self._timeout

    def receiver_state(self, context) -> ReceiverState:
        """A copy of the state, from this system's context."""
        return self._get(context).copy()

    def _print_alerts(self, context):
        self._printer.report(self._get(context).alerts)

    def _update(self, context, state):
        current = self._get(context).copy()
        now = context.get_time()
        accepted = current.accepted
        alerts = []
        wall, batch = self._socket.drain(now)
        for datagram, address, read_at, index in batch:
            kind = judge(current, self._rules, datagram, address, now, wall)
            if kind is None:
                self._socket.judged(index, 0, self._round_trip(current, read_at))
                continue
            self._socket.judged(index, VERDICTS[kind], math.nan)
            current.rejected[kind] += 1
            if kind == "foreign" and address not in current.foreign_reported:
                if len(current.foreign_reported) < MAX_FOREIGN_REPORTED:
                    current.foreign_reported += (address,)
                    alerts.append(self._foreign_text(address, now))
            elif kind == "version" and not current.version_reported:
                current.version_reported = True
                alerts.append(self._version_text(datagram, address, now))
        if current.accepted > accepted:
            if current.silence_reported:
                alerts.append(f"t = {now:.3f} s: valid target states again, the loop is closed")
            current.silence_reported = False
            current.rejected_mark = tuple(current.rejected[k] for k in REJECTION_KINDS)
        else:
            since = current.received_at if current.accepted else 0.0
            if not current.silence_reported and now - since >= self._silence:
                current.silence_reported = True
                alerts.append(self._silence_text(current, since, now))
        if alerts:
            current.alerts = _bounded(current.alerts, alerts)
        state.get_mutable_abstract_state(self._state_index).set_value(current)

    def _round_trip(self, current: ReceiverState, read_at: float) -> float:
        """The round trip the accepted target state measures (NaN if none),
        folded into the smoothed estimate."""
        if current.applied_sequence is None:
            return math.nan
        sent_at = self._socket.sent_at(current.applied_sequence)
        sample = (read_at - sent_at) - (current.send_time - current.applied_time)
        if not 0.0 <= sample <= MAX_ROUND_TRIP:  # also NaN: not one we sent
            return math.nan
        if current.round_trip_samples == 0:
            current.round_trip = sample
        else:
            current.round_trip += ROUND_TRIP_GAIN * (sample - current.round_trip)
        current.last_round_trip = sample
        current.round_trip_samples += 1
        return sample

    def _version_text(self, datagram, address: Address, now: float) -> str:
        (version,) = struct.unpack_from("<H", datagram, 4)  # the header passed its size check
        return (
            f"t = {now:.3f} s: WIRE VERSION MISMATCH: {address[0]}:{address[1]} sends wire "
            f"version {version}, this saros speaks version {VERSION} (saros_drake/hil/wire.py) "
            "and rejects every such datagram: update the facility's or the emulator's end"
        )

    def _foreign_text(self, address: Address, now: float) -> str:
        peer_host = self._rules.peer[0]
        hint = (
            f"if that is the facility answering from another port, give --peer {peer_host}"
            if address[0] == peer_host
            else "check --epos and --peer, or who else sends to this host"
        )
        return (
            f"t = {now:.3f} s: datagrams from {address[0]}:{address[1]} are rejected, "
            f"the configured peer is {peer_text(self._rules.peer)}; {hint}"
        )

    def _silence_text(self, current: ReceiverState, since: float, now: float) -> str:
        local = "{}:{}".format(*self._socket.address[:2])
        start = "the start" if not current.accepted else f"t = {since:.3f} s"
        came = {
            kind: current.rejected[kind] - mark
            for kind, mark in zip(REJECTION_KINDS, current.rejected_mark, strict=True)
            if current.rejected[kind] > mark
        }
        if came:
            counts = ", ".join(f"{kind} {n}" for kind, n in came.items())
            worst = max(came, key=came.get)
            check = (
                f"{sum(came.values())} datagrams came, all rejected ({counts}); "
                f"check {_HINTS.get(worst, 'the facility')}"
            )
        else:
            check = (
                f"nothing arrived on {local}; check that the facility runs and sends to {local} "
                "(the socket chaser states come from, or --listen)"
            )
        return (
            f"t = {now:.3f} s: OPEN LOOP: no valid target state from {peer_text(self._rules.peer)} "
            f"since {start}; {check}. The arm rests and the attitude is held until one arrives."
        )


def _bounded(alerts: tuple[str, ...], new: list[str]) -> tuple[str, ...]:
    """``alerts`` plus ``new``, at most MAX_ALERTS lines and one more that
    says the rest were suppressed."""
    room = MAX_ALERTS - len(alerts)
    if room <= 0:
        return alerts
    if len(new) < room:
        return alerts + tuple(new)
    return alerts + tuple(new[: room - 1]) + ("further alerts suppressed (counts in the protocol)",)
