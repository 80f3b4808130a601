"""The network faults the facility emulator injects into its target states.

N ≥ 1 counts produced target states, k = 1, 2, ... (the target state with
sequence s has k = s + 1). At most one network fault per target state: the
first that matches, in the order drop, corrupt, duplicate, reorder, delay
("matches" = k divisible by N).

* ``--drop N``: target state k is not sent (its sequence number is used, so
  the receiver sees a gap).
* ``--corrupt N``: byte 40 of the packed datagram (inside p_FT) is XORed with
  0xFF after packing; the receiver's ``unpack`` raises kind ``"crc"`` (with
  ``--key-file``, the datagram was signed first: a ``"signature"`` error).
* ``--duplicate N``: the datagram is sent twice, back to back.
* ``--reorder N``: the datagram is held and sent right after the next target
  state that goes out (swapped with it, so the receiver sees the sequence go
  backwards once). A target state that releases a held one is not held itself.
* ``--delay N:SECONDS``: the datagram is held back and sent SECONDS after it
  was packed (its send_time stays the packing time).
* ``--silent-after S --silent-for T``: no target state is produced for the
  ticks whose scheduled time T_n = start_time + n/rate is in
  [T_first + S, T_first + S + T), T_first the arrival of the first valid
  chaser state (the run's start, as for ``--move``; without ``--silent-for``:
  until the end; before any chaser state: no silence). Counted from the run's
  start, not the emulator's, the window falls at the same run time however
  long the run took to build. No sequence numbers are used, so the receiver
  sees no gap, only silence, and the robot keeps moving. Held (delayed)
  datagrams due in the window are still sent.

``faults_<kind>`` counts the datagrams the fault was actually applied to on
the wire: drops, corrupted datagrams, extra copies, completed swaps, delayed
datagrams sent, and silent ticks. Datagrams still held (reorder or delay)
when the emulator stops are not sent and counted in ``held_at_stop``. So, at
the receiver: datagrams = target_states − faults_drop − held_at_stop +
faults_duplicate = datagrams_sent.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from saros_drake.hil.epos_mock.options import MockOptions

#: Every fault kind, in the order they are printed (and, but for silent, applied).
FAULT_KINDS = ("drop", "corrupt", "duplicate", "reorder", "delay", "silent")
#: The byte ``--corrupt`` flips (inside p_FT, so the header still parses).
CORRUPT_OFFSET = 40


class Faults:
    """Puts the target states' datagrams on the wire with the faults of
    ``options`` (module docstring), through ``send`` (True when the OS took
    the datagram), counting each fault applied into ``counts`` (by kind)."""

    def __init__(self, options: MockOptions, send: Callable[[bytes], bool], counts: dict[str, int]):
        self._options = options
        self._send = send
        self._counts = counts
        self._reorder_held: bytes | None = None
        self._delayed: deque[tuple[float, bytes]] = deque()  # (due, datagram), due ascending

    def silences(self, t: float | None) -> bool:
        """Whether the tick ``t`` s after the first chaser state (None: none
        yet) produces no target state (counted as a silent tick when it
        does not)."""
        o = self._options
        if o.silent_after is None or t is None or t < o.silent_after:
            return False
        if o.silent_for is not None and t >= o.silent_after + o.silent_for:
            return False
        self._counts["silent"] += 1
        return True

    def send(self, k: int, datagram: bytes, packed_at: float) -> None:
        """Target state ``k``'s datagram (k = 1, 2, ...), packed at
        ``packed_at`` (monotonic s), with at most one fault."""
        o, counts = self._options, self._counts

        def every(every_n: int) -> bool:
            return every_n > 0 and k % every_n == 0

        if every(o.drop):
            counts["drop"] += 1
            return
        if every(o.corrupt):
            corrupted = bytearray(datagram)
            corrupted[CORRUPT_OFFSET] ^= 0xFF
            if self._send(bytes(corrupted)):
                counts["corrupt"] += 1
        elif every(o.duplicate):
            self._send(datagram)
            if self._send(datagram):
                counts["duplicate"] += 1
        elif every(o.reorder) and self._reorder_held is None:
            self._reorder_held = datagram
            return
        elif every(o.delay_every):
            self._delayed.append((packed_at + o.delay_seconds, datagram))
            return
        else:
            self._send(datagram)
        if self._reorder_held is not None:
            held, self._reorder_held = self._reorder_held, None
            if self._send(held):
                counts["reorder"] += 1

    def release_due(self, now: float) -> None:
        """Sends the delayed datagrams due by ``now`` (monotonic s)."""
        while self._delayed and self._delayed[0][0] <= now:
            _, datagram = self._delayed.popleft()
            if self._send(datagram):
                self._counts["delay"] += 1

    @property
    def next_due(self) -> float | None:
        """When the next delayed datagram is due (monotonic s), None if none."""
        return self._delayed[0][0] if self._delayed else None

    @property
    def held(self) -> int:
        """Datagrams held back and not sent yet (reorder or delay)."""
        return len(self._delayed) + (self._reorder_held is not None)
