"""``saros replay RUN_DIR``: a HIL run again, offline, from its link record.

The HIL diagram's state is the only state: everything else its updates
read from the outside world passes through the receiver's socket (the
datagrams, the time each was read, the wall clock its signatures were
judged against, the time each chaser state left; see
``saros_drake.hil.sockets.UdpReceiver``). The record of the run
(``link_record.npz``, ``saros_drake.hil.record``) holds all of it, so the
replay builds the same diagram from the run's config, puts a
:class:`ReplaySocket` where the socket was, and advances the simulation
through the same cycles as fast as it can: each receiver update gets the
datagrams the original update got, at the same simulated time. No socket
is opened and no clock is read.

The replay checks itself on the way: every update must consume exactly the
datagrams recorded for its simulated time (else it stops, naming the time),
each must get the verdict the original receiver gave it, and every chaser
state the replay's publisher packs must equal the one sent (every field but
the send time, which is the clock's). At the end every logged signal is
compared with the original's ``log.npz``: reproduced when the largest
difference is within ``TOLERANCE``.
"""

from __future__ import annotations

import functools
import io
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from saros_drake.config import ConfigError, load_config
from saros_drake.hil.auth import TRAILER_SIZE, load_key
from saros_drake.hil.diagram import HilLink, add_hil_saros
from saros_drake.hil.publisher import LinkFlags
from saros_drake.hil.receiver import REJECTION_KINDS, AlertPrinter
from saros_drake.hil.record import RECORD_FILE, RecordedLink
from saros_drake.hil.wire import CHASER_STATE_SIZE, Status, WireError, unpack
from saros_drake.scenarios import ScenarioResult, execute_scenario

#: Largest difference of a logged signal at which a replay reproduces the run.
TOLERANCE = 1e-9
#: The chaser-state fields compared (all but the send time).
_CHASER_FIELDS = (
    "sequence",
    "sim_time",
    "p_FS",
    "quaternion_FS",
    "attitude_angles",
    "w_FS_S",
    "satellite_control",
    "robot",
    "status",
)


class ReplayError(RuntimeError):
    """The replay left the recorded run (a bug, or a record of another build)."""


class ReplaySocket:
    """The receiver's socket during a replay: the recorded datagrams, each
    delivered to the update at the simulated time it was consumed at."""

    def __init__(self, record: RecordedLink):
        self._record = record
        self._sim = record["in_sim"]
        self._next = 0
        self.address = (str(record.meta("local_host")), int(record.meta("local_port")))
        #: The replay's verdict of each recorded datagram (-1: not yet).
        self.verdicts = np.full(len(self._sim), -1, dtype=np.int8)
        self.round_trips = np.full(len(self._sim), np.nan)

    def drain(self, sim_time: float, limit: int = 1024):
        start = self._next
        if start < len(self._sim) and self._sim[start] < sim_time:
            raise ReplayError(
                f"the replay's receiver reached t = {sim_time!r} s without the datagram "
                f"recorded for t = {float(self._sim[start])!r} s"
            )
        stop = start
        while stop < len(self._sim) and self._sim[stop] == sim_time:
            stop += 1
        self._next = stop
        if stop == start:
            return 0, []
        record = self._record
        wall = int(record["in_wall"][start])
        times = record["in_time"]
        batch = [
            (record.inbound(i), record.address(i), float(times[i]), i) for i in range(start, stop)
        ]
        return wall, batch

    def judged(self, index: int, verdict: int, round_trip: float) -> None:
        self.verdicts[index] = verdict
        self.round_trips[index] = round_trip

    def sent_at(self, sequence: int) -> float:
        return self._record.sent_at(sequence)

    @property
    def consumed(self) -> int:
        return self._next

    def close(self) -> None:
        pass


class ReplaySender:
    """The publisher's sender during a replay: keeps what it is given."""

    def __init__(self):
        self.datagrams: list[bytes] = []
        self.next_sequence = 0
        self.last_sent_at = math.nan

    def send(self, datagram: bytes) -> bool:
        self.datagrams.append(datagram)
        self.next_sequence += 1
        return True

    def close(self) -> None:
        pass


@dataclass
class ReplayResult:
    """A replay and how it compares with the run it replays."""

    result: ScenarioResult
    run_dir: Path
    #: Largest |difference| of each logged signal (NaN: missing or of
    #: another shape in one of the two logs).
    differences: dict[str, float]
    datagrams_in: int
    verdicts_differing: int
    round_trips_differing: int
    chaser_states: int
    chaser_states_differing: int
    first_difference: str = ""
    notes: list[str] = field(default_factory=list)
    #: Why the original's real-time drive ended it ("" when it did not):
    #: the replay must end the same way (an abort, an open loop).
    expected_error: str = ""

    @property
    def max_difference(self) -> float:
        values = list(self.differences.values())
        return max(values) if values and not any(math.isnan(v) for v in values) else math.nan

    @property
    def reproduced(self) -> bool:
        return (
            self.max_difference <= TOLERANCE
            and self.verdicts_differing == 0
            and self.round_trips_differing == 0
            and self.chaser_states_differing == 0
            and self.ended_alike
        )

    @property
    def ended_alike(self) -> bool:
        """Whether the replay ended as the run did (aborted with the same
        reason, or not at all); a replay that left the record ends in an
        error of its own."""
        if self.expected_error:
            return self.result.error.endswith(self.expected_error)
        return not self.result.error

    def lines(self) -> list[str]:
        worst = max(
            self.differences,
            key=lambda k: np.nan_to_num(self.differences[k], nan=np.inf),
            default="",
        )
        where = f"largest in {worst}" if self.max_difference else "all equal"
        return [
            f"replayed {self.datagrams_in} received datagrams and {self.chaser_states} chaser "
            f"states of {self.run_dir} in {self.result.wall_time:.2f} s",
            f"logged signals: max |difference| {self.max_difference:.3g} "
            f"({where}; tolerance {TOLERANCE:g}) over {len(self.differences)} signals",
            f"receiver verdicts differing {self.verdicts_differing}, round trips differing "
            f"{self.round_trips_differing}, chaser states differing "
            f"{self.chaser_states_differing} of {self.chaser_states}",
            *self.notes,
            ("REPRODUCED" if self.reproduced else "NOT REPRODUCED")
            + (f": {self.first_difference}" if self.first_difference else ""),
        ]

    def markdown(self) -> str:
        rows = [
            "| signal | max abs difference |",
            "|---|---|",
            *(f"| {name} | {value:.3g} |" for name, value in self.differences.items()),
        ]
        head = "\n".join(f"- {line}" for line in self.lines())
        return (
            f"Offline replay of the HIL run in `{self.run_dir}` from its `{RECORD_FILE}` "
            "(no sockets, no clock): the receiver fed the recorded datagrams at the recorded "
            f"simulated times.\n\n{head}\n\n" + "\n".join(rows)
        )


def load_replay_config(record: RecordedLink):
    """The run's config, as it was validated for the run."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{record.meta('scenario')}.yaml"
        path.write_text(str(record.meta("config_yaml")))
        return load_config(path)


@dataclass
class PreparedReplay:
    """A record read and checked, ready to replay (``prepare_replay``)."""

    run_dir: Path
    record: RecordedLink
    config: object
    key: bytes | None


def replay_run(run_dir: str | Path, *, key_file: str | None = None) -> ReplayResult:
    """Replays the HIL run in ``run_dir`` (module docstring).

    Raises:
        ConfigError: see :func:`prepare_replay`.
    """
    return run_replay(prepare_replay(run_dir, key_file=key_file))


def prepare_replay(run_dir: str | Path, *, key_file: str | None = None) -> PreparedReplay:
    """Reads and checks the record of the HIL run in ``run_dir``.

    Args:
        key_file: the shared secret of a signed run (default: the run's
            ``hil.key_file``); the record holds no secret.

    Raises:
        ConfigError: no record in ``run_dir``, or one that cannot be
            replayed (incomplete, a key that cannot be read).
    """
    run_dir = Path(run_dir)
    path = run_dir / RECORD_FILE
    if not path.is_file():
        raise ConfigError(f"{run_dir}: no {RECORD_FILE} (is it the folder of a saros hil run?)")
    try:
        record = RecordedLink.load(path)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    out, inbound = record.unrecorded
    if out or inbound:
        raise ConfigError(
            f"{path}: {inbound} received datagrams and {out} chaser states did not fit into the "
            "record (a flooded port): the run cannot be replayed exactly"
        )
    try:
        config = load_replay_config(record)
    except (KeyError, ConfigError) as error:
        raise ConfigError(f"{path}: its config does not load ({error})") from None
    key = None
    key_file = key_file or config.hil.key_file
    if config.hil.key_file:
        try:
            key = load_key(key_file)
        except ValueError as error:
            raise ConfigError(f"the run was signed: --key-file: {error}") from None
    return PreparedReplay(run_dir, record, config, key)


def run_replay(prepared: PreparedReplay) -> ReplayResult:
    """Runs a prepared replay as fast as it goes and compares it."""
    run_dir, record, config, key = (
        prepared.run_dir,
        prepared.record,
        prepared.config,
        prepared.key,
    )
    port = int(record.meta("peer_port"))
    socket = ReplaySocket(record)
    sender = ReplaySender()
    link = HilLink(
        sender=sender,
        receiver=socket,
        flags=LinkFlags(),
        peer=(str(record.meta("peer_host")), None if port < 0 else port),
        key=key,
        alerts=AlertPrinter(stream=io.StringIO()),
    )
    cycles = record.meta("cycle").astype(np.int64)
    missed = record.meta("cycle_missed_before").astype(np.int64)
    aborted = bool(record.meta("aborted"))
    final_time = float(record.meta("final_time"))
    period = 1.0 / config.hil.rate

    def drive(simulator, scenario, duration: float) -> str:
        hil = scenario.saros
        publisher_context = hil.publisher.GetMyContextFromRoot(simulator.get_context())
        # The original's sequence of AdvanceTo targets, but for the cycles it
        # skipped (each one an update time: the same steps either way).
        simulator.AdvanceTo(0.0)
        for cycle, skipped in zip(cycles.tolist(), missed.tolist(), strict=True):
            if cycle > 0:
                simulator.AdvanceTo(cycle * period)
            link.flags.flags = Status.DEADLINE_MISSED if skipped else Status(0)
            hil.publisher.ForcedPublish(publisher_context)
        if aborted:
            # The last word, packed where the run's loop was when it decided
            # to stop (with a sender process a cycle or two after the last
            # one sent): the simulated time in its header.
            last = float(record["out_sim"][-1]) if len(record["out_sim"]) else 0.0
            if last > simulator.get_context().get_time():
                simulator.AdvanceTo(last)
            link.flags.flags = Status.ABORTING
            hil.publisher.ForcedPublish(publisher_context)
        if simulator.get_context().get_time() < final_time:
            simulator.AdvanceTo(final_time)
        return str(record.meta("drive_error"))

    result, _ = execute_scenario(
        config, drive=drive, add=functools.partial(add_hil_saros, link=link)
    )
    replay = _compare(result, run_dir, record, socket, sender)
    replay.expected_error = str(record.meta("drive_error"))
    if not replay.ended_alike:
        replay.first_difference = replay.first_difference or result.error
    return replay


def _compare(result, run_dir: Path, record, socket: ReplaySocket, sender: ReplaySender):
    notes = []
    first = ""
    original = run_dir / "log.npz"
    differences: dict[str, float] = {}
    if original.is_file():
        with np.load(original) as data:
            logged = {key: data[key] for key in data.files}
        for name, values in result.log.items():
            other = logged.get(name)
            if other is None or np.shape(other) != np.shape(values):
                differences[name] = math.nan
                first = first or f"{name}: missing or of another shape in {original}"
                continue
            delta = np.abs(np.asarray(values, dtype=float) - np.asarray(other, dtype=float))
            both_nan = np.isnan(values) & np.isnan(other)
            delta = np.where(both_nan, 0.0, delta)
            differences[name] = float(np.max(delta, initial=0.0))
    else:
        notes.append(f"no {original}: the logs were not compared")
    recorded_verdicts = record["in_verdict"]
    consumed = socket.consumed
    verdicts_differing = int(np.count_nonzero(socket.verdicts != recorded_verdicts))
    if consumed != len(recorded_verdicts):
        first = first or (
            f"{len(recorded_verdicts) - consumed} recorded datagrams were never consumed"
        )
    recorded_trips = record["in_round_trip"]
    same_trip = (socket.round_trips == recorded_trips) | (
        np.isnan(socket.round_trips) & np.isnan(recorded_trips)
    )
    round_trips_differing = int(np.count_nonzero(~same_trip))
    if verdicts_differing and not first:
        i = int(np.flatnonzero(socket.verdicts != recorded_verdicts)[0])
        first = (
            f"datagram {i} (t = {float(record['in_sim'][i])!r} s): verdict "
            f"{_verdict_name(socket.verdicts[i])}, originally "
            f"{_verdict_name(recorded_verdicts[i])}"
        )
    differing = 0
    n = min(len(sender.datagrams), len(record["out_size"]))
    for i in range(n):
        if not _same_chaser(sender.datagrams[i], record.outbound(i)):
            differing += 1
            first = first or f"chaser state {i} differs from the one sent"
    differing += abs(len(sender.datagrams) - len(record["out_size"]))
    if len(sender.datagrams) != len(record["out_size"]):
        first = first or (
            f"{len(sender.datagrams)} chaser states replayed, {len(record['out_size'])} sent"
        )
    if not first and differences:
        worst = max(differences, key=differences.get)
        if differences[worst] > TOLERANCE:
            first = f"{worst} differs by {differences[worst]:.3g}"
    return ReplayResult(
        result=result,
        run_dir=run_dir,
        differences=differences,
        datagrams_in=consumed,
        verdicts_differing=verdicts_differing,
        round_trips_differing=round_trips_differing,
        chaser_states=len(sender.datagrams),
        chaser_states_differing=differing,
        first_difference=first,
        notes=notes,
    )


def _verdict_name(code: int) -> str:
    if code == 0:
        return "accepted"
    if code < 0:
        return "not judged"
    return REJECTION_KINDS[code - 1]


def _same_chaser(replayed: bytes, sent: bytes) -> bool:
    """Whether two chaser states agree in every field but the send time
    (``sent`` may carry a signature, which is the key's and the clock's)."""
    if len(sent) == CHASER_STATE_SIZE + TRAILER_SIZE:
        sent = sent[:CHASER_STATE_SIZE]
    try:
        a, b = unpack(replayed), unpack(sent)
    except WireError:
        return False
    for name in _CHASER_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            if x.tobytes() != y.tobytes():
                return False
        elif x != y:
            return False
    return True
