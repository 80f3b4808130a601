"""The link's record: every datagram in and out of a HIL run, for ``saros replay``.

What is recorded, per datagram:

* out (chaser states, one per cycle): the bytes as sent (signed, with a
  key), our monotonic clock right after the ``sendto`` (with the sender
  process, ``saros_drake.hil.sender``: just before it, the send time the
  datagram carries), whether the OS took it; the simulation time it was
  produced at is its header's ``sim_time``. Indexed by the sender's
  sequence number, so ``sent_at(s)`` (the round trip of the applied echo)
  is one array read.
* in (everything the receive socket delivered, in the order it was read):
  the bytes, the sender's address, our monotonic clock right after the
  read, the simulation time of the receiver update that consumed it, the
  wall-clock stamp (µs) that update judged it against (signatures), and
  what the receiver made of it: accepted or the rejection kind, and the
  round-trip delay it measured (NaN when none).

How: everything lives in arrays preallocated for the run when the link is
opened (``np.zeros``: pages the run never reaches are never touched, so a
long run reserves address space, not memory), and is written once, at the
end, into ``link_record.npz`` in the run folder. In the loop a datagram
costs no Python object that outlives the call and no file I/O: a received
one is read by ``recvfrom_into`` straight into the record's byte arena (no
copy at all), a sent one is copied into its slot by one slice assignment,
and a handful of scalars go into their arrays (measured: about 1 µs per
datagram, see tests/hil/test_record.py). When the inbound arena is full
(an attacker flooding the port) datagrams are still read and judged, but
counted as ``in_unrecorded`` and the record says it cannot be replayed.
"""

from __future__ import annotations

import math
import socket
from pathlib import Path

import numpy as np

#: Name of the record in a run folder.
RECORD_FILE = "link_record.npz"
#: What the file holds (bumped when its layout changes).
RECORD_FORMAT = "saros link record 1"
#: Bytes reserved per chaser state (152, plus 40 when signed).
OUT_SLOT = 192
#: Largest datagram read (the receiver rejects longer ones by size).
MAX_READ = 2049
#: Inbound datagrams reserved per cycle of the run (1000 Hz at 250 Hz, four
#: times what the facility sends at most), and their mean size budget.
IN_PER_CYCLE = 4
IN_BYTES_PER_DATAGRAM = 176
#: At most this many inbound datagrams are recorded per run.
MAX_IN = 2_000_000
#: Verdict codes: 0 accepted, -1 not judged, else 1 + the index of the
#: rejection kind in ``saros_drake.hil.receiver.REJECTION_KINDS``.
ACCEPTED = 0
NOT_JUDGED = -1


class LinkRecord:
    """The datagrams of one run, in preallocated arrays (module docstring).

    Args:
        cycles: the run's cycles (one chaser state each, and one more for an
            abort's last datagram).
        inbound: inbound datagrams to reserve (default ``IN_PER_CYCLE`` per
            cycle, at least 4096, at most ``MAX_IN``).
    """

    def __init__(self, cycles: int, inbound: int | None = None):
        out_capacity = int(cycles) + 8
        self.out_data = np.zeros(out_capacity * OUT_SLOT, np.uint8)
        self._out_view = memoryview(self.out_data)
        self.out_size = np.zeros(out_capacity, np.int32)
        self.out_time = np.zeros(out_capacity, np.float64)
        self.out_ok = np.zeros(out_capacity, np.bool_)
        self.n_out = 0
        self.out_unrecorded = 0

        if inbound is None:
            inbound = min(max(IN_PER_CYCLE * int(cycles), 4096), MAX_IN)
        self.in_capacity = int(inbound)
        self.in_data = np.zeros(self.in_capacity * IN_BYTES_PER_DATAGRAM + MAX_READ, np.uint8)
        self._in_view = memoryview(self.in_data)
        self._in_last = len(self.in_data) - MAX_READ  # last offset a read may start at
        self.in_offset = np.zeros(self.in_capacity, np.int64)
        self.in_size = np.zeros(self.in_capacity, np.int32)
        self.in_time = np.zeros(self.in_capacity, np.float64)
        self.in_sim = np.zeros(self.in_capacity, np.float64)
        self.in_wall = np.zeros(self.in_capacity, np.int64)
        self.in_host = np.zeros(self.in_capacity, np.int32)
        self.in_port = np.zeros(self.in_capacity, np.int32)
        self.in_verdict = np.zeros(self.in_capacity, np.int8)
        self.in_round_trip = np.zeros(self.in_capacity, np.float64)
        self.n_in = 0
        self._free = 0  # next free byte of the arena
        self.in_unrecorded = 0
        #: Sender hosts seen, as text; ``in_host`` indexes this list.
        self.hosts: list[str] = []
        self._host_index: dict[str, int] = {}

    # -- out --------------------------------------------------------------

    def sent(self, datagram: bytes, clock: float, ok: bool) -> None:
        """Records the next chaser state (the sender's sequence = its index)."""
        i = self.n_out
        n = len(datagram)
        if i >= len(self.out_size) or n > OUT_SLOT:
            self.out_unrecorded += 1
            return
        start = i * OUT_SLOT
        self._out_view[start : start + n] = datagram
        self.out_size[i] = n
        self.out_time[i] = clock
        self.out_ok[i] = ok
        self.n_out = i + 1

    def failed(self, sequence: int) -> None:
        """Chaser state ``sequence``, recorded before its send, was refused
        by the OS (the sender process reports the outcome afterwards)."""
        if 0 <= sequence < self.n_out:
            self.out_ok[sequence] = False

    def sent_at(self, sequence: int) -> float:
        """Our clock right after the send of chaser state ``sequence`` (NaN
        if it was not sent, or failed)."""
        if 0 <= sequence < self.n_out and self.out_ok[sequence]:
            return float(self.out_time[sequence])
        return math.nan

    # -- in ---------------------------------------------------------------

    def read_into(self, sock: socket.socket):
        """Reads one datagram from ``sock`` into the arena: (view of its
        bytes, sender, index) or, when the record is full, (bytes, sender,
        -1). BlockingIOError when nothing waits."""
        if self.n_in >= self.in_capacity or self._free > self._in_last:
            data, address = sock.recvfrom(MAX_READ)
            self.in_unrecorded += 1
            return data, address, -1
        start = self._free
        n, address = sock.recvfrom_into(self._in_view[start : start + MAX_READ])
        i = self.n_in
        self.in_offset[i] = start
        self.in_size[i] = n
        self._free = start + n
        self.n_in = i + 1
        return self._in_view[start : start + n], address, i

    def consumed(self, index: int, address, clock: float, sim_time: float, wall: int) -> None:
        """Who sent datagram ``index``, when it was read (our clock), and
        the receiver update (simulated time, wall stamp) it went to."""
        if index < 0:
            return
        host = self._host_index.get(address[0])
        if host is None:
            host = self._host_index[address[0]] = len(self.hosts)
            self.hosts.append(address[0])
        self.in_host[index] = host
        self.in_port[index] = address[1]
        self.in_time[index] = clock
        self.in_sim[index] = sim_time
        self.in_wall[index] = wall
        self.in_verdict[index] = NOT_JUDGED

    def judged(self, index: int, verdict: int, round_trip: float) -> None:
        """What the receiver made of datagram ``index``."""
        if index >= 0:
            self.in_verdict[index] = verdict
            self.in_round_trip[index] = round_trip

    # -- file -------------------------------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded part, as arrays (what ``save`` writes)."""
        n, m = self.n_out, self.n_in
        out_data = self.out_data[: n * OUT_SLOT].reshape(n, OUT_SLOT)
        return {
            "out_data": out_data,
            "out_size": self.out_size[:n],
            "out_time": self.out_time[:n],
            "out_ok": self.out_ok[:n],
            "out_sim": _header_sim_times(out_data, self.out_size[:n]),
            "in_data": self.in_data[: self._free],
            "in_offset": self.in_offset[:m],
            "in_size": self.in_size[:m],
            "in_time": self.in_time[:m],
            "in_sim": self.in_sim[:m],
            "in_wall": self.in_wall[:m],
            "in_host": self.in_host[:m],
            "in_port": self.in_port[:m],
            "in_verdict": self.in_verdict[:m],
            "in_round_trip": self.in_round_trip[:m],
            "hosts": np.array(self.hosts, dtype=str),
            "unrecorded": np.array([self.out_unrecorded, self.in_unrecorded], np.int64),
        }

    def save(self, path: str | Path, **meta) -> Path:
        """Writes ``link_record.npz``: the arrays and ``meta`` (strings,
        numbers or arrays: the config, the peer, the cycles)."""
        path = Path(path)
        extra = {f"meta_{key}": np.asarray(value) for key, value in meta.items()}
        np.savez_compressed(path, format=np.array(RECORD_FORMAT), **self.arrays(), **extra)
        return path


def _header_sim_times(out_data: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The sim_time field (header bytes 16..24) of each recorded chaser state."""
    if len(out_data) == 0:
        return np.zeros(0)
    sim = out_data[:, 16:24].copy().view("<f8")[:, 0]
    return np.where(sizes >= 24, sim, np.nan)


class RecordedLink:
    """A record read back (``load``): what ``saros replay`` feeds the
    diagram with."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self.arrays = arrays
        fmt = str(arrays.get("format", ""))
        if fmt != RECORD_FORMAT:
            raise ValueError(f"not a {RECORD_FORMAT!r} file (format {fmt!r})")

    @classmethod
    def load(cls, path: str | Path) -> RecordedLink:
        """Raises OSError or ValueError for a file that is not a record."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError) as error:
            raise ValueError(f"{path}: cannot read the link record ({error})") from None
        return cls(arrays)

    def meta(self, key: str):
        value = self.arrays[f"meta_{key}"]
        return value.item() if value.ndim == 0 else value

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def unrecorded(self) -> tuple[int, int]:
        """Chaser states and received datagrams that did not fit."""
        out, inbound = self.arrays["unrecorded"].tolist()
        return out, inbound

    def inbound(self, index: int) -> bytes:
        start = int(self.arrays["in_offset"][index])
        return self.arrays["in_data"][start : start + int(self.arrays["in_size"][index])].tobytes()

    def outbound(self, index: int) -> bytes:
        return self.arrays["out_data"][index, : int(self.arrays["out_size"][index])].tobytes()

    def address(self, index: int) -> tuple[str, int]:
        host = str(self.arrays["hosts"][int(self.arrays["in_host"][index])])
        return host, int(self.arrays["in_port"][index])

    def sent_at(self, sequence: int) -> float:
        times, ok = self.arrays["out_time"], self.arrays["out_ok"]
        if 0 <= sequence < len(times) and ok[sequence]:
            return float(times[sequence])
        return math.nan
