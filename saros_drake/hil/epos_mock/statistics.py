"""What the facility emulator counts, and prints at exit (stdout, ``key: value``).

In this order: ``received`` (datagrams on the listen socket) = ``accepted``
+ ``rejected``; ``rejected_<kind>`` for the wire kinds (size, magic,
version, type, crc, non_finite, field: ``wire.REJECTION_KINDS``),
``rejected_unexpected_type`` (a well-formed TARGET_STATE sent to the
emulator), ``rejected_foreign`` (any datagram from another address once the
peer is known; checked first), and with ``--key-file``
``rejected_signature`` (a tag that does not match) and ``rejected_replayed``
(a signing timestamp not newer than the newest accepted one, or, for the
first, more than a minute from the wall clock). The first datagram of
another wire version is also said at once on stderr, in one line (unless
``--quiet``). Chaser stream (accepted datagrams, a window of 4096 sequence
numbers, ``saros_drake.hil.sequence``): ``sequence_gaps`` (forward jumps by
more than 1), ``sequence_skipped`` (numbers jumped over), ``sequence_lost``
(skipped and not received later within the window), ``duplicates``,
``out_of_order`` (older than the newest, not seen within the window).
Sending: ``target_states`` (produced), ``datagrams_sent``, ``faults_drop``,
``faults_corrupt``, ``faults_duplicate``, ``faults_reorder``,
``faults_delay``, ``faults_silent``, ``held_at_stop``,
``ticks_without_reply``, ``missed_ticks``, ``send_errors``. Then
``start_time``, ``first_chaser_time`` (monotonic s, "none" before any),
``elapsed`` (s), ``peer``, ``reply`` (HOST:PORT or none), ``robot_valid``,
``robot_p_FS``, ``robot_quaternion_FS`` (comma-separated) and
``stopped_by`` (SIGINT, SIGTERM, duration or stop_event).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from saros_drake.hil import sequence as sequence_window
from saros_drake.hil.auth import SignatureError
from saros_drake.hil.epos_mock.faults import FAULT_KINDS
from saros_drake.hil.epos_mock.options import Address
from saros_drake.hil.wire import REJECTION_KINDS, sequence_delta

#: Every rejection kind the emulator counts, in the order they are printed.
MOCK_REJECTION_KINDS = (
    *REJECTION_KINDS,
    "unexpected_type",
    "foreign",
    SignatureError.kind,
    "replayed",
)
#: Sequence numbers of the chaser stream remembered for duplicate /
#: out-of-order detection.
SEQUENCE_WINDOW = 4096


def format_address(address: Address | None) -> str:
    return "none" if address is None else f"{address[0]}:{address[1]}"


def format_vector(values) -> str:
    return ",".join(repr(float(x)) for x in values)


@dataclass
class MockStatistics:
    """The counts ``run_mock`` returns and ``main`` prints (see the module docstring)."""

    received: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(MOCK_REJECTION_KINDS, 0))
    sequence_gaps: int = 0
    sequence_skipped: int = 0
    sequence_lost: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    target_states: int = 0
    datagrams_sent: int = 0
    faults: dict[str, int] = field(default_factory=lambda: dict.fromkeys(FAULT_KINDS, 0))
    held_at_stop: int = 0
    ticks_without_reply: int = 0
    missed_ticks: int = 0
    send_errors: int = 0
    start_time: float = 0.0  # s, monotonic
    first_chaser_time: float | None = None  # s, monotonic: the first valid chaser state
    elapsed: float = 0.0  # s
    peer: Address | None = None
    reply: Address | None = None
    robot_valid: bool = False
    robot_p_FS: tuple[float, ...] = field(default_factory=lambda: (0.0, 0.0, 0.0))  # m, final
    robot_quaternion_FS: tuple[float, ...] = field(  # (w, x, y, z), final
        default_factory=lambda: (1.0, 0.0, 0.0, 0.0)
    )
    stopped_by: str = ""

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def items(self) -> list[tuple[str, str]]:
        """(key, value) in print order."""
        out = [("received", self.received), ("accepted", self.accepted)]
        out.append(("rejected", self.rejected_total))
        out += [(f"rejected_{kind}", n) for kind, n in self.rejected.items()]
        out += [
            ("sequence_gaps", self.sequence_gaps),
            ("sequence_skipped", self.sequence_skipped),
            ("sequence_lost", self.sequence_lost),
            ("duplicates", self.duplicates),
            ("out_of_order", self.out_of_order),
            ("target_states", self.target_states),
            ("datagrams_sent", self.datagrams_sent),
        ]
        out += [(f"faults_{kind}", n) for kind, n in self.faults.items()]
        out += [
            ("held_at_stop", self.held_at_stop),
            ("ticks_without_reply", self.ticks_without_reply),
            ("missed_ticks", self.missed_ticks),
            ("send_errors", self.send_errors),
            ("start_time", repr(self.start_time)),
            (
                "first_chaser_time",
                "none" if self.first_chaser_time is None else repr(self.first_chaser_time),
            ),
            ("elapsed", f"{self.elapsed:.6f}"),
            ("peer", format_address(self.peer)),
            ("reply", format_address(self.reply)),
            ("robot_valid", int(self.robot_valid)),
            ("robot_p_FS", format_vector(self.robot_p_FS)),
            ("robot_quaternion_FS", format_vector(self.robot_quaternion_FS)),
            ("stopped_by", self.stopped_by),
        ]
        return [(key, str(value)) for key, value in out]

    def lines(self) -> list[str]:
        return [f"{key}: {value}" for key, value in self.items()]


class ChaserStream:
    """Classifies each accepted chaser sequence number (first, next, gap,
    duplicate, out_of_order) and counts it into the statistics."""

    def __init__(self, statistics: MockStatistics):
        self._stats = statistics
        self._first: int | None = None
        self._newest: int | None = None
        #: Bit i: newest − i arrived (``saros_drake.hil.sequence``).
        self._seen = 0

    def update(self, sequence: int) -> str:
        s = self._stats
        where, n = sequence_window.locate(self._newest, sequence, SEQUENCE_WINDOW)
        if where == "first":
            self._first = self._newest = sequence
            self._seen = 1  # numbers before it may still come, out of order
            return "first"
        if where == "behind" and sequence_window.arrived(self._seen, n):
            s.duplicates += 1
            return "duplicate"
        if where == "behind" or (where == "jump" and n < 0):
            s.out_of_order += 1
            if where == "behind":
                self._seen = sequence_window.mark(self._seen, n)
                if sequence_delta(sequence, self._first) > 0:
                    s.sequence_lost -= 1  # skipped, then came late
            return "out_of_order"
        if n > 1:  # ahead, within the window or not
            s.sequence_gaps += 1
            s.sequence_skipped += n - 1
            s.sequence_lost += n - 1
        self._seen = sequence_window.advance(self._seen, n, SEQUENCE_WINDOW)
        self._newest = sequence
        return "next" if n == 1 else "gap"
