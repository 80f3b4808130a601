"""EPOS 2.0 facility emulator: the other end of the HIL link, as a separate process.

    saros epos-mock                      # on 127.0.0.1:25000, answers to its peer
    saros epos-mock --listen 127.0.0.1:0 --rate 100 --drop 10 --duration 5

It receives CHASER_STATE datagrams (``saros_drake.hil.wire``, version 2) on
one UDP socket, moves an emulated robot towards the commanded chaser pose
within speed and acceleration limits, and sends TARGET_STATE datagrams back
from the same socket at a fixed rate, optionally with injected network
faults. It stands in for DLR's facility when the HIL link is tested, so
everything it does is counted exactly and logged. Standard library and numpy
only (no pydrake): it starts in a fraction of a second.

Addresses and time
------------------
``--listen HOST:PORT`` is bound (port 0 picks a free one; the startup line on
stderr names it). The *peer* is the sender address of the first valid
CHASER_STATE; afterwards every datagram from another address is rejected as
``foreign``. Target states go to ``--reply HOST:PORT``, or, by default, to the
peer (none are sent before it is known). All times are ``time.monotonic()``
(CLOCK_MONOTONIC, shared by every process on a Linux host). The emulator's
own time is ``t = monotonic − start_time``; ``start_time`` is printed with the
statistics. The loop is a ``select`` on the non-blocking socket with a
timeout of at most 1 ms: it never busy-spins.

With ``--key-file FILE`` (the shared secret ``saros hil --key-file`` has),
every datagram is signed and checked as ``saros_drake.hil.auth`` describes:
the peer is then the first sender of a *signed*, fresh chaser state.

Emulated robot (the facility's KUKA robot carrying the chaser mock-up)
--------------------------------------------------------------------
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
(slerp) by at most ``--max-angular-speed``·h per step, with no
angular-acceleration limit, and lands exactly on the commanded quaternion.

Target states
-------------
At ``--rate`` Hz on a fixed schedule (tick n at start_time + n/rate; if a
tick is sent more than one period late, the ticks already due by then are
skipped and counted as ``missed_ticks``, never sent in a burst), each with
the emulator's own sequence number (0, 1, 2, ... +1 per produced target
state), ``sim_time`` = the chaser sim_time of the active command (0 before
any), ``send_time`` = the emulator's monotonic time at packing, ``p_FT`` =
``--target`` or the ``--target-script`` interpolated at the tick's emulator
time n/rate (held constant before its first and after its last row), or
``--target`` moved by ``--move``, the measured chaser pose = the emulated
robot's pose at that moment, and the applied echo (wire version 2): the
sequence number of the active command and the monotonic time it became
active (its due time rounded up to the robot's grid; no echo before the
first command).

``--move AFTER:VX,VY,VZ:FOR``: the target point starts at ``--target`` and,
AFTER seconds after the first valid chaser state arrived (the run's start,
whenever the emulator was started), moves at (VX, VY, VZ) m/s for FOR
seconds, then holds: p_FT = target + v·clamp(T − T_first − AFTER, 0, FOR)
at the tick's scheduled time T = start_time + n/rate. ``first_chaser_time``
in the statistics is T_first.

Target script: CSV rows ``time,x,y,z`` (s, m; ``#`` comments and one header
line allowed), or YAML (``.yaml``/``.yml``): a list of ``[time, x, y, z]``
rows or of ``{time:, x:, y:, z:}`` mappings, optionally under a top-level
``waypoints:`` key. Times strictly increasing, values finite.

Faults (on the target states only; N ≥ 1 counts produced target states,
k = 1, 2, ... so the target state with sequence s has k = s + 1)
---------------------------------------------------------------------------
At most one network fault per target state: the first that matches, in the
order drop, corrupt, duplicate, reorder, delay ("matches" = k divisible by N).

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
  ticks n whose emulator time n/rate is in [S, S + T) (without
  ``--silent-for``: until the end); no sequence numbers are used, so the
  receiver sees no gap, only silence, and the robot keeps moving. Held
  (delayed) datagrams due in the window are still sent.

``faults_<kind>`` counts the datagrams the fault was actually applied to on
the wire: drops, corrupted datagrams, extra copies, completed swaps, delayed
datagrams sent, and silent ticks. Datagrams still held (reorder or delay)
when the emulator stops are not sent and counted in ``held_at_stop``. So, at
the receiver: datagrams = target_states − faults_drop − held_at_stop +
faults_duplicate = datagrams_sent.

Statistics (stdout at exit, one ``key: value`` per line, in this order)
---------------------------------------------------------------------
``received`` (datagrams on the listen socket) = ``accepted`` + ``rejected``;
``rejected_<kind>`` for the wire kinds (size, magic, version, type, crc,
field, non_finite), ``rejected_unexpected_type`` (a well-formed TARGET_STATE
sent to the emulator), ``rejected_foreign`` (any datagram from another
address once the peer is known; checked first), and with ``--key-file``
``rejected_signature`` (a tag that does not match) and ``rejected_replayed``
(a signing timestamp not newer than the newest accepted one, or, for the
first, more than a minute from the wall clock). The first datagram of
another wire version is also said at once on stderr, in one line (unless
``--quiet``). Chaser stream (accepted
datagrams, window of 4096 sequence numbers): ``sequence_gaps`` (forward jumps
by more than 1), ``sequence_skipped`` (numbers jumped over),
``sequence_lost`` (skipped and never received later), ``duplicates``,
``out_of_order`` (older than the newest, not seen before). Sending:
``target_states`` (produced), ``datagrams_sent``, ``faults_drop``,
``faults_corrupt``, ``faults_duplicate``, ``faults_reorder``,
``faults_delay``, ``faults_silent``, ``held_at_stop``,
``ticks_without_reply``, ``missed_ticks``, ``send_errors``. Then
``start_time``, ``first_chaser_time`` (monotonic s, "none" before any),
``elapsed`` (s), ``peer``, ``reply`` (HOST:PORT or none),
``robot_valid``, ``robot_p_FS``, ``robot_quaternion_FS`` (comma-separated) and
``stopped_by`` (SIGINT, SIGTERM, duration or stop_event).

Log (``--log``, CSV, one row per datagram received; ``LOG_COLUMNS``)
------------------------------------------------------------------
receive_time (monotonic s), sender, size (bytes), result ("accepted" or the
rejection kind), sequence_event (first, next, gap, duplicate, out_of_order;
empty if rejected), the decoded fields when ``unpack`` succeeded (sequence,
sim_time, send_time, p_FS_x/y/z, q_FS_w/x/y/z, satellite_control, robot,
status; empty otherwise), command_sequence (the chaser sequence the robot is
tracking, empty before the first command) and the emulated robot at
receive_time: robot_valid, robot_p_FS_x/y/z, robot_v_FS_x/y/z,
robot_q_FS_w/x/y/z. Floats are written with ``repr`` (exact round trip).

Stopping
--------
SIGINT, SIGTERM, ``--duration`` or the ``stop_event`` of ``run_mock`` end the
loop within about 1 ms; the log is flushed and closed, the statistics are
printed and ``main`` returns 0. Bad arguments: exit code 2 with a one-line
message naming the option (also when ``--listen`` cannot be bound).
"""

from __future__ import annotations

import argparse
import csv
import math
import select
import signal
import socket
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from saros_drake import cli_args
from saros_drake.hil.auth import Signer, fresh, load_key, verify, wall_stamp
from saros_drake.hil.wire import (
    REJECTION_KINDS,
    VERSION,
    ChaserState,
    TargetState,
    WireError,
    next_sequence,
    pack,
    sequence_delta,
    unpack,
)

PROG = "saros epos-mock"
EXIT_OK = 0
EXIT_BAD_INPUT = 2

Address = tuple[str, int]

#: Every rejection kind the emulator counts, in the order they are printed.
MOCK_REJECTION_KINDS = (*REJECTION_KINDS, "unexpected_type", "foreign", "signature", "replayed")
#: Every fault kind, in the order they are printed (and, but for silent, applied).
FAULT_KINDS = ("drop", "corrupt", "duplicate", "reorder", "delay", "silent")
#: The byte ``--corrupt`` flips (inside p_FT, so the header still parses).
CORRUPT_OFFSET = 40
#: Sequence numbers remembered for duplicate / out-of-order detection.
SEQUENCE_WINDOW = 4096
#: The robot's integration step (s): 1/1024 s is exact in binary, so the grid
#: times origin + k·STEP carry no rounding drift between steps.
STEP = 1.0 / 1024.0
#: Longest select timeout (s).
MAX_WAIT = 0.001
#: Most datagrams read per loop iteration (the loop stays responsive).
MAX_READS_PER_ITERATION = 64
#: Largest --rate accepted (Hz).
MAX_RATE = 10000.0

LOG_COLUMNS = (
    "receive_time",
    "sender",
    "size",
    "result",
    "sequence_event",
    "sequence",
    "sim_time",
    "send_time",
    "p_FS_x",
    "p_FS_y",
    "p_FS_z",
    "q_FS_w",
    "q_FS_x",
    "q_FS_y",
    "q_FS_z",
    "satellite_control",
    "robot",
    "status",
    "command_sequence",
    "robot_valid",
    "robot_p_FS_x",
    "robot_p_FS_y",
    "robot_p_FS_z",
    "robot_v_FS_x",
    "robot_v_FS_y",
    "robot_v_FS_z",
    "robot_q_FS_w",
    "robot_q_FS_x",
    "robot_q_FS_y",
    "robot_q_FS_z",
)


# --------------------------------------------------------------------------
# Options


@dataclass(frozen=True)
class TargetScript:
    """Scripted target motion: p_FT(t) by linear interpolation, held at the ends."""

    times: tuple[float, ...]  # s, emulator time, strictly increasing
    points: tuple[tuple[float, float, float], ...]  # m, p_FT in F, one per time

    def __post_init__(self):
        times = tuple(float(t) for t in self.times)
        points = tuple(tuple(float(x) for x in p) for p in self.points)
        if not times:
            raise ValueError("a target script needs at least one row")
        if len(points) != len(times) or any(len(p) != 3 for p in points):
            raise ValueError("a target script needs one (x, y, z) point per time")
        if not all(math.isfinite(v) for v in (*times, *(x for p in points for x in p))):
            raise ValueError("a target script must hold finite numbers only")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("target script times must be strictly increasing")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "_xyz", np.array(points))

    def at(self, t: float) -> np.ndarray:
        """p_FT (m) at emulator time ``t`` (s)."""
        return np.array([np.interp(t, self.times, self._xyz[:, i]) for i in range(3)])

    @classmethod
    def load(cls, path: str | Path) -> TargetScript:
        """Reads a CSV (time,x,y,z) or YAML (.yaml/.yml) script; ValueError if bad."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise ValueError(error.strerror or str(error)) from None
        if path.suffix.lower() in (".yaml", ".yml"):
            rows = _yaml_rows(text)
        else:
            rows = _csv_rows(text)
        return cls(tuple(r[0] for r in rows), tuple(tuple(r[1:]) for r in rows))


def _csv_rows(text: str) -> list[list[float]]:
    rows = []
    lines = [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1)]
    lines = [(n, line) for n, line in lines if line and not line.startswith("#")]
    for index, (number, line) in enumerate(lines):
        cells = [c.strip() for c in line.split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if index == 0:
                continue  # a header line
            raise ValueError(f"line {number}: expected numbers time,x,y,z, got {line!r}") from None
        if len(values) != 4:
            raise ValueError(f"line {number}: expected 4 values time,x,y,z, got {len(values)}")
        rows.append(values)
    return rows


def _yaml_rows(text: str) -> list[list[float]]:
    import yaml  # PyYAML comes with drake; imported only for YAML scripts

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"not valid YAML ({str(error).splitlines()[0]})") from None
    if isinstance(data, dict) and "waypoints" in data:
        data = data["waypoints"]
    if not isinstance(data, list):
        raise ValueError("expected a list of [time, x, y, z] rows (or a 'waypoints:' list)")
    rows = []
    for number, row in enumerate(data, 1):
        if isinstance(row, dict):
            row = [row.get(key) for key in ("time", "x", "y", "z")]
        try:
            values = [float(v) for v in row]
        except (TypeError, ValueError):
            raise ValueError(f"row {number}: expected numbers time, x, y, z, got {row!r}") from None
        if len(values) != 4:
            raise ValueError(f"row {number}: expected 4 values time, x, y, z, got {len(values)}")
        rows.append(values)
    return rows


def _default_target() -> tuple[float, float, float]:
    return (1.8, 0.0, 1.5)


def _default_listen() -> Address:
    return ("127.0.0.1", 25000)


def _default_log() -> Path:
    return Path("epos_mock_log.csv")


@dataclass
class MockOptions:
    """What ``main`` parses from the command line; ``run_mock`` runs it.

    Fault periods of 0 mean "off"; otherwise every Nth target state (N ≥ 1).
    """

    listen: Address = field(default_factory=_default_listen)  # bound; port 0: any free
    reply: Address | None = None  # None: the sender of the first valid chaser state
    rate: float = 50.0  # Hz, target states produced per second
    target: tuple[float, float, float] = field(default_factory=_default_target)  # m, p_FT in F
    target_script: TargetScript | None = None  # replaces ``target`` when set
    max_speed: float = 0.5  # m/s, robot translation speed limit
    max_acceleration: float = 1.0  # m/s², robot translation acceleration limit
    max_angular_speed: float = 0.5  # rad/s, robot rotation speed limit
    latency: float = 0.0  # s, from receiving a chaser state to the robot tracking it
    log: Path | None = field(default_factory=_default_log)  # CSV; None: no log
    duration: float | None = None  # s; None: until stopped
    quiet: bool = False  # no messages on stderr (the statistics still go to stdout)
    key: bytes | None = None  # --key-file: sign and check every datagram (saros_drake.hil.auth)
    drop: int = 0
    corrupt: int = 0
    duplicate: int = 0
    reorder: int = 0
    delay_every: int = 0  # --delay N:SECONDS, N
    delay_seconds: float = 0.0  # --delay N:SECONDS, SECONDS
    silent_after: float | None = None  # s, emulator time the silent window starts
    silent_for: float | None = None  # s, its length; None: until the end
    #: --move AFTER:VX,VY,VZ:FOR: (AFTER s, (VX, VY, VZ) m/s, FOR s), or None.
    move: tuple[float, tuple[float, float, float], float] | None = None

    def validate(self) -> None:
        """Raises ValueError, naming the option, for a value ``run_mock`` cannot use."""

        def positive(name, value):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"--{name}: must be a finite number > 0, got {value!r}")

        for name in ("max_speed", "max_acceleration", "max_angular_speed"):
            positive(name.replace("_", "-"), getattr(self, name))
        if not (math.isfinite(self.rate) and 0.0 < self.rate <= MAX_RATE):
            raise ValueError(f"--rate: must be in (0, {MAX_RATE:g}] Hz, got {self.rate!r}")
        if not (math.isfinite(self.latency) and self.latency >= 0.0):
            raise ValueError(f"--latency: must be a finite number >= 0, got {self.latency!r}")
        if self.duration is not None:
            positive("duration", self.duration)
        if len(self.target) != 3 or not all(math.isfinite(x) for x in self.target):
            raise ValueError(f"--target: expected 3 finite numbers, got {self.target!r}")
        for name in ("drop", "corrupt", "duplicate", "reorder", "delay_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(
                    f"--{name.split('_')[0]}: N must be an integer >= 1, got {value!r}"
                )
        if not (math.isfinite(self.delay_seconds) and self.delay_seconds >= 0.0):
            raise ValueError(f"--delay: SECONDS must be >= 0, got {self.delay_seconds!r}")
        if self.silent_after is not None and not (
            math.isfinite(self.silent_after) and self.silent_after >= 0.0
        ):
            raise ValueError(f"--silent-after: must be >= 0, got {self.silent_after!r}")
        if self.silent_for is not None:
            if self.silent_after is None:
                raise ValueError("--silent-for: needs --silent-after")
            positive("silent-for", self.silent_for)
        if self.move is not None:
            if self.target_script is not None:
                raise ValueError("--move: moves --target, not a --target-script")
            after, velocity, duration = self.move
            values = (after, *velocity, duration)
            if len(velocity) != 3 or not all(math.isfinite(x) for x in values):
                raise ValueError(f"--move: expected finite AFTER:VX,VY,VZ:FOR, got {self.move!r}")
            if after < 0.0 or duration <= 0.0:
                raise ValueError(f"--move: needs AFTER >= 0 and FOR > 0 s, got {self.move!r}")


# --------------------------------------------------------------------------
# Statistics


def _format_address(address: Address | None) -> str:
    return "none" if address is None else f"{address[0]}:{address[1]}"


def _format_vector(values) -> str:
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
            ("peer", _format_address(self.peer)),
            ("reply", _format_address(self.reply)),
            ("robot_valid", int(self.robot_valid)),
            ("robot_p_FS", _format_vector(self.robot_p_FS)),
            ("robot_quaternion_FS", _format_vector(self.robot_quaternion_FS)),
            ("stopped_by", self.stopped_by),
        ]
        return [(key, str(value)) for key, value in out]

    def lines(self) -> list[str]:
        return [f"{key}: {value}" for key, value in self.items()]


# --------------------------------------------------------------------------
# The emulated robot


def _braking_speed(distance: float, a_max: float, h: float) -> float:
    """Largest speed from which steps of h at deceleration a_max stop within distance."""
    ah = a_max * h
    return ah * (math.sqrt(0.25 + 2.0 * distance / (ah * h)) - 0.5)


def _half_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """Half the rotation angle (rad) from q0 to q1, taken the short way.

    atan2 of the vector and scalar parts of conj(q0)·q1: accurate for small
    angles too, where acos of the dot product is not.
    """
    w0, v0, w1, v1 = q0[0], q0[1:], q1[0], q1[1:]
    vector = w0 * v1 - w1 * v0 - np.cross(v0, v1)
    return math.atan2(float(np.linalg.norm(vector)), abs(float(np.dot(q0, q1))))


def _slerp(q0: np.ndarray, q1: np.ndarray, f: float) -> np.ndarray:
    """The unit quaternion a fraction f along the shortest arc from q0 to q1."""
    if np.dot(q0, q1) < 0.0:
        q1 = -q1
    half = _half_angle(q0, q1)
    if half == 0.0:
        out = q0 + f * (q1 - q0)
    else:
        s = math.sin(half)
        out = (math.sin((1.0 - f) * half) / s) * q0 + (math.sin(f * half) / s) * q1
    return out / np.linalg.norm(out)


def _rotation_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """The angle (rad) of the rotation between unit quaternions q0 and q1 (either sign)."""
    return 2.0 * _half_angle(q0, q1)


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
            self.q_FS = q1.copy() if f == 1.0 else _slerp(q0, q1, f)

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
        angle = _rotation_angle(q, self._q_cmd)
        max_angle = self.max_angular_speed * h
        if angle <= max_angle:
            q_next = self._q_cmd.copy()
        else:
            q_next = _slerp(q, self._q_cmd, max_angle / angle)
        return p_next, v_next, q_next


# --------------------------------------------------------------------------
# The chaser stream's sequence numbers


class _SequenceTracker:
    """Classifies each accepted sequence number: first, next, gap, duplicate, out_of_order."""

    def __init__(self, statistics: MockStatistics):
        self._stats = statistics
        self.newest: int | None = None
        self._seen: deque[int] = deque()
        self._seen_set: set[int] = set()
        self._missing: set[int] = set()
        self._lost_elsewhere = 0  # skipped but not tracked (a huge jump) or aged out

    def _remember(self, sequence: int) -> None:
        self._seen.append(sequence)
        self._seen_set.add(sequence)
        if len(self._seen) > SEQUENCE_WINDOW:
            self._seen_set.discard(self._seen.popleft())

    def update(self, sequence: int) -> str:
        s = self._stats
        if self.newest is None:
            self.newest = sequence
            self._remember(sequence)
            return "first"
        delta = sequence_delta(sequence, self.newest)
        if delta == 1:
            event = "next"
        elif delta > 1:
            event = "gap"
            s.sequence_gaps += 1
            s.sequence_skipped += delta - 1
            if delta - 1 <= SEQUENCE_WINDOW:
                n = self.newest
                for _ in range(delta - 1):
                    n = next_sequence(n)
                    self._missing.add(n)
            else:
                self._lost_elsewhere += delta - 1
        elif sequence in self._seen_set:
            s.duplicates += 1
            return "duplicate"
        else:
            s.out_of_order += 1
            self._missing.discard(sequence)
            self._remember(sequence)
            return "out_of_order"
        self.newest = sequence
        self._remember(sequence)
        if len(self._missing) > 2 * SEQUENCE_WINDOW:
            old = {m for m in self._missing if sequence_delta(sequence, m) > SEQUENCE_WINDOW}
            self._missing -= old
            self._lost_elsewhere += len(old)
        self._stats.sequence_lost = len(self._missing) + self._lost_elsewhere
        return event

    def finish(self) -> None:
        self._stats.sequence_lost = len(self._missing) + self._lost_elsewhere


# --------------------------------------------------------------------------
# The loop


def _cells(values) -> list:
    return [float(x) for x in values]


class _Emulator:
    """One run of the facility emulator on a bound, non-blocking socket."""

    def __init__(self, options: MockOptions, sock: socket.socket, log_writer):
        self.options = options
        self.sock = sock
        self.writer = log_writer
        self.stats = MockStatistics(reply=options.reply)
        self.robot = EmulatedRobot(
            options.max_speed, options.max_acceleration, options.max_angular_speed, options.latency
        )
        self.tracker = _SequenceTracker(self.stats)
        self.period = 1.0 / options.rate
        self.sequence = 0
        self.reorder_held: bytes | None = None
        self.delayed: deque[tuple[float, bytes]] = deque()  # (due, datagram), due ascending
        self.target = np.array(options.target, dtype=float)
        self.signer = Signer(options.key) if options.key is not None else None
        self.newest_stamp: int | None = None  # of the newest accepted signed datagram
        self.start_time = 0.0
        self.version_reported = False

    # -- sending ----------------------------------------------------------

    def _send(self, datagram: bytes) -> bool:
        try:
            self.sock.sendto(datagram, self.stats.reply)
        except OSError:
            self.stats.send_errors += 1
            return False
        self.stats.datagrams_sent += 1
        return True

    def _silent(self, t: float) -> bool:
        o = self.options
        if o.silent_after is None or t < o.silent_after:
            return False
        return o.silent_for is None or t < o.silent_after + o.silent_for

    def _tick(self, n: int, now: float) -> None:
        o, s = self.options, self.stats
        if s.reply is None:
            s.ticks_without_reply += 1
            return
        t = n * self.period  # emulator time of tick n, the same in every run
        if self._silent(t):
            s.faults["silent"] += 1
            return
        robot = self.robot
        robot.advance(now)
        applied = robot.command_sequence is not None and robot.valid
        message = TargetState(
            sequence=self.sequence,
            sim_time=robot.command_sim_time,
            send_time=time.monotonic(),
            p_FT=self._target_at(n),
            chaser_pose_valid=robot.valid,
            measured_p_FS=robot.p_FS if robot.valid else np.zeros(3),
            measured_quaternion_FS=robot.q_FS if robot.valid else np.array([1.0, 0, 0, 0]),
            applied_valid=applied,
            applied_sequence=robot.command_sequence if applied else 0,
            applied_time=robot.command_applied_at if applied else 0.0,
        )
        datagram = pack(message)
        if self.signer is not None:
            # Signed first: a fault on the wire (--corrupt) then breaks the
            # signature, as a real one would.
            datagram = self.signer(datagram)
        self.sequence = next_sequence(self.sequence)
        s.target_states += 1
        k = s.target_states

        def every(every_n: int) -> bool:
            return every_n > 0 and k % every_n == 0

        if every(o.drop):
            s.faults["drop"] += 1
            return
        if every(o.corrupt):
            corrupted = bytearray(datagram)
            corrupted[CORRUPT_OFFSET] ^= 0xFF
            if self._send(bytes(corrupted)):
                s.faults["corrupt"] += 1
        elif every(o.duplicate):
            self._send(datagram)
            if self._send(datagram):
                s.faults["duplicate"] += 1
        elif every(o.reorder) and self.reorder_held is None:
            self.reorder_held = datagram
            return
        elif every(o.delay_every):
            self.delayed.append((message.send_time + o.delay_seconds, datagram))
            return
        else:
            self._send(datagram)
        if self.reorder_held is not None:
            held, self.reorder_held = self.reorder_held, None
            if self._send(held):
                s.faults["reorder"] += 1

    def _target_at(self, n: int) -> np.ndarray:
        """p_FT at tick n: the script's, or the target moved by --move."""
        o = self.options
        if o.target_script is not None:
            return o.target_script.at(n * self.period)
        first = self.stats.first_chaser_time
        if o.move is None or first is None:
            return self.target
        after, velocity, duration = o.move
        moved = min(max(self.start_time + n * self.period - first - after, 0.0), duration)
        return self.target + moved * np.asarray(velocity, dtype=float)

    def _release_delayed(self, now: float) -> None:
        while self.delayed and self.delayed[0][0] <= now:
            _, datagram = self.delayed.popleft()
            if self._send(datagram):
                self.stats.faults["delay"] += 1

    # -- receiving --------------------------------------------------------

    def _newer(self, stamp: int) -> bool:
        """Whether a signing timestamp may be accepted: newer than the
        newest accepted one, or, for the first, fresh."""
        if self.newest_stamp is None:
            return fresh(stamp, wall_stamp())
        return stamp > self.newest_stamp

    def _receive(self, data: bytes, sender: Address, t: float) -> None:
        s, robot = self.stats, self.robot
        robot.advance(t)
        s.received += 1
        message, kind, stamp = None, None, 0
        key = self.options.key
        try:
            # With a key, the signature is checked before any field is read.
            body, stamp = verify(key, data) if key is not None else (data, 0)
            message = unpack(body)
        except WireError as error:
            kind = error.kind
            if kind == "version" and not self.version_reported and not self.options.quiet:
                # Said at once: nothing from that end will ever be accepted.
                self.version_reported = True
                print(
                    f"{PROG}: error: datagrams from {_format_address(sender)} are rejected: "
                    f"{error} (this emulator speaks wire version {VERSION}; update the other end)",
                    file=sys.stderr,
                    flush=True,
                )
        if s.peer is not None and sender != s.peer:
            kind = "foreign"
        elif kind is None and not isinstance(message, ChaserState):
            kind = "unexpected_type"
        elif kind is None and key is not None and not self._newer(stamp):
            kind = "replayed"
        event = ""
        if kind is None:
            s.accepted += 1
            self.newest_stamp = stamp
            if s.peer is None:
                s.peer = sender
                s.first_chaser_time = t
                if s.reply is None:
                    s.reply = sender
            event = self.tracker.update(message.sequence)
            if event in ("first", "next", "gap"):
                robot.command(t, message)
                robot.advance(t)  # a command without latency applies now
        else:
            s.rejected[kind] = s.rejected.get(kind, 0) + 1
        if self.writer is not None:
            self._log(t, sender, len(data), kind or "accepted", event, message)

    def _log(self, t, sender, size, result, event, message) -> None:
        row = [repr(t), _format_address(sender), size, result, event]
        if message is None:
            row += [""] * 13
        else:
            row += [message.sequence, message.sim_time, message.send_time]
            if isinstance(message, ChaserState):
                row += _cells(message.p_FS) + _cells(message.quaternion_FS)
                row += [int(message.satellite_control), int(message.robot), int(message.status)]
            else:
                row += [""] * 10
        robot = self.robot
        row.append("" if robot.command_sequence is None else robot.command_sequence)
        row.append(int(robot.valid))
        if robot.valid:
            row += _cells(robot.p_FS) + _cells(robot.v_FS) + _cells(robot.q_FS)
        else:
            row += [""] * 10
        self.writer.writerow(row)

    def _drain(self) -> None:
        for _ in range(MAX_READS_PER_ITERATION):
            try:
                data, sender = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue  # e.g. an ICMP error reported on a UDP socket
            self._receive(data, sender[:2], time.monotonic())

    # -- the loop ---------------------------------------------------------

    def run(self, stop_event) -> MockStatistics:
        o, s = self.options, self.stats
        self.start_time = s.start_time = time.monotonic()
        n = 0  # the next tick, due at start_time + n·period (no accumulated rounding)
        next_tick = self.start_time
        end = None if o.duration is None else self.start_time + o.duration
        s.stopped_by = "stop_event"
        while stop_event is None or not stop_event.is_set():
            now = time.monotonic()
            if end is not None and now >= end:
                s.stopped_by = "duration"
                break
            self._release_delayed(now)
            if now >= next_tick:
                self._tick(n, now)
                n += 1
                # Ticks already due now (this one was over a period late) are
                # skipped and counted, never sent in a burst.
                behind = math.floor((now - self.start_time) / self.period) - n + 1
                if behind >= 1:
                    s.missed_ticks += behind
                    n += behind
                next_tick = self.start_time + n * self.period
            wake = next_tick
            if self.delayed:
                wake = min(wake, self.delayed[0][0])
            if end is not None:
                wake = min(wake, end)
            timeout = min(MAX_WAIT, max(0.0, wake - time.monotonic()))
            readable, _, _ = select.select([self.sock], [], [], timeout)
            if readable:
                self._drain()
        now = time.monotonic()
        self.robot.advance(now)
        s.held_at_stop = len(self.delayed) + (self.reorder_held is not None)
        s.elapsed = now - self.start_time
        self.tracker.finish()
        s.robot_valid = self.robot.valid
        s.robot_p_FS = tuple(float(x) for x in self.robot.p_FS)
        s.robot_quaternion_FS = tuple(float(x) for x in self.robot.q_FS)
        return s


def run_mock(
    options: MockOptions, stop_event=None, *, sock: socket.socket | None = None
) -> MockStatistics:
    """Runs the emulator until ``stop_event`` is set or ``options.duration`` passes.

    ``stop_event``: anything with ``is_set()`` (a ``threading.Event``), checked
    at least every millisecond. ``sock``: an already bound UDP socket to use
    (made non-blocking, not closed); otherwise ``options.listen`` is bound and
    closed at the end. Signals are not handled here (``main`` does that), so
    this runs in any thread.
    """
    options.validate()
    own = sock is None
    if own:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(options.listen)
        except OSError:
            sock.close()
            raise
    sock.setblocking(False)
    log_file = None
    try:
        writer = None
        if options.log is not None:
            log_file = open(options.log, "w", newline="")  # closed in finally
            writer = csv.writer(log_file)
            writer.writerow(LOG_COLUMNS)
        return _Emulator(options, sock, writer).run(stop_event)
    finally:
        if log_file is not None:
            log_file.close()
        if own:
            sock.close()


# --------------------------------------------------------------------------
# Command line


#: argparse with one-line errors naming the option and the value, exit code 2.
_Parser = cli_args.Parser
#: Longest --latency and --delay SECONDS (s): a datagram held longer is no
#: loop's, and every chaser state of the while stays queued in memory.
MAX_HOLD = 10.0
#: Largest |coordinate| of --target and of where --move takes it (m): no
#: facility is larger, and a target state must stay finite on the wire.
MAX_TARGET = 1000.0


def _address(text: str) -> Address:
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    try:
        number = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer, got {text!r}") from None
    if not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in [0, 65535], got {text!r}")
    try:
        info = socket.getaddrinfo(host, number, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError):
        raise argparse.ArgumentTypeError(f"unknown IPv4 host in {text!r}") from None
    return info[0][4][0], number


def _reply_address(text: str) -> Address:
    address = _address(text)
    if address[1] == 0:
        raise argparse.ArgumentTypeError(f"port must be in [1, 65535], got {text!r}")
    return address


_positive = cli_args.number(0.0, strict=True)
_non_negative = cli_args.number(0.0)
_hold = cli_args.number(0.0, maximum=MAX_HOLD, unit="s")


def _rate(text: str) -> float:
    value = _positive(text)
    if value > MAX_RATE:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_RATE:g} Hz, got {text!r}")
    return value


def _every(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"N must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"N must be an integer >= 1, got {text!r}")
    return value


def _delay(text: str) -> tuple[int, float]:
    every, sep, seconds = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected N:SECONDS, got {text!r}")
    try:
        n = _every(every)
        seconds = _hold(seconds)
    except argparse.ArgumentTypeError as error:
        part = "" if str(error).startswith("N ") else "SECONDS "
        raise argparse.ArgumentTypeError(f"{cli_args.shown(text)}: {part}{error}") from None
    return n, seconds


def _move(text: str) -> tuple[float, tuple[float, float, float], float]:
    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected AFTER:VX,VY,VZ:FOR, got {text!r}")
    values = []
    for name, parse, part in zip(
        ("AFTER", "VX,VY,VZ", "FOR"), (_non_negative, _point, _positive), parts, strict=True
    ):
        try:
            values.append(parse(part))
        except argparse.ArgumentTypeError as error:
            raise argparse.ArgumentTypeError(f"{name} in {text!r}: {error}") from None
    return tuple(values)


def _key(text: str) -> bytes:
    try:
        return load_key(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _point(text: str) -> tuple[float, float, float]:
    cells = text.split(",")
    try:
        values = tuple(float(c) for c in cells)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z (3 finite numbers, m), got {cli_args.shown(text)}"
        )
    return values


def _target(text: str) -> tuple[float, float, float]:
    values = _point(text)
    if not all(abs(v) <= MAX_TARGET for v in values):
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z within +-{MAX_TARGET:g} m, got {cli_args.shown(text)}"
        )
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Emulates DLR's EPOS 2.0 facility for the saros_drake HIL link: receives "
        "chaser states over UDP, moves an emulated robot within limits and sends target "
        "states back, with optional fault injection. Statistics go to stdout at exit.",
        epilog="Negative values need '=', e.g. --target=-0.5,0,1.5. See the module docstring "
        "of saros_drake.hil.epos_mock for the robot model and the fault semantics.",
    )
    net = parser.add_argument_group("network")
    net.add_argument(
        "--listen",
        type=_address,
        default=_default_listen(),
        metavar="HOST:PORT",
        help="where chaser states arrive (default 127.0.0.1:25000; port 0: any)",
    )
    net.add_argument(
        "--reply",
        type=_reply_address,
        metavar="HOST:PORT",
        help="where target states go (default: the first valid chaser sender)",
    )
    net.add_argument(
        "--rate",
        type=_rate,
        default=MockOptions.rate,
        metavar="HZ",
        help="target states per second (default %(default)g)",
    )
    target = parser.add_argument_group("target").add_mutually_exclusive_group()
    target.add_argument(
        "--target",
        type=_target,
        default=_default_target(),
        metavar="X,Y,Z",
        help="fixed target point p_FT in m (default 1.8,0,1.5)",
    )
    target.add_argument(
        "--target-script",
        type=Path,
        metavar="FILE",
        help="CSV or YAML rows time,x,y,z: p_FT interpolated in emulator time",
    )
    parser.add_argument_group("target").add_argument(
        "--move",
        type=_move,
        metavar="AFTER:VX,VY,VZ:FOR",
        help="move --target at (VX,VY,VZ) m/s for FOR s, starting AFTER s after the first "
        "chaser state (e.g. 2:0,0.01,0:20)",
    )
    robot = parser.add_argument_group("emulated robot")
    robot.add_argument(
        "--max-speed",
        type=_positive,
        default=MockOptions.max_speed,
        metavar="M_PER_S",
        help="translation speed limit (default %(default)g m/s)",
    )
    robot.add_argument(
        "--max-acceleration",
        type=_positive,
        default=MockOptions.max_acceleration,
        metavar="M_PER_S2",
        help="translation acceleration limit (default %(default)g m/s^2)",
    )
    robot.add_argument(
        "--max-angular-speed",
        type=_positive,
        default=MockOptions.max_angular_speed,
        metavar="RAD_PER_S",
        help="rotation speed limit (default %(default)g rad/s)",
    )
    robot.add_argument(
        "--latency",
        type=_hold,
        default=MockOptions.latency,
        metavar="S",
        help="delay before the robot tracks a received pose, at most "
        f"{MAX_HOLD:g} s (default %(default)g s)",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--log",
        type=Path,
        default=_default_log(),
        metavar="FILE",
        help="CSV, one row per datagram received (default epos_mock_log.csv)",
    )
    run.add_argument(
        "--duration",
        type=_positive,
        metavar="S",
        help="stop after S seconds (default: run until SIGINT/SIGTERM)",
    )
    run.add_argument(
        "--quiet",
        action="store_true",
        help="no messages on stderr (the statistics still go to stdout)",
    )
    net.add_argument(
        "--key-file",
        type=_key,
        metavar="FILE",
        help="shared secret (>= 32 bytes, the one saros hil --key-file has): sign and check "
        "every datagram with HMAC-SHA256",
    )
    faults = parser.add_argument_group("faults on the target states (every Nth, counted)")
    faults.add_argument("--drop", type=_every, default=0, metavar="N", help="drop every Nth")
    faults.add_argument(
        "--duplicate", type=_every, default=0, metavar="N", help="send every Nth twice"
    )
    faults.add_argument(
        "--reorder", type=_every, default=0, metavar="N", help="swap every Nth with the next one"
    )
    faults.add_argument(
        "--delay",
        type=_delay,
        metavar="N:SECONDS",
        help=f"hold every Nth back for SECONDS (at most {MAX_HOLD:g})",
    )
    faults.add_argument(
        "--corrupt",
        type=_every,
        default=0,
        metavar="N",
        help="flip a byte of every Nth after packing (CRC error)",
    )
    faults.add_argument(
        "--silent-after",
        type=_non_negative,
        metavar="S",
        help="send no target states from emulator time S ...",
    )
    faults.add_argument(
        "--silent-for",
        type=_positive,
        metavar="S",
        help="... for S seconds (default: until the end)",
    )
    return parser


def options_from_args(args: argparse.Namespace) -> MockOptions:
    """The MockOptions for parsed arguments; ValueError (naming the option) if bad."""
    script = None
    if args.target_script is not None:
        try:
            script = TargetScript.load(args.target_script)
        except ValueError as error:
            raise ValueError(f"--target-script: {args.target_script}: {error}") from None
    delay_every, delay_seconds = args.delay if args.delay is not None else (0, 0.0)
    options = MockOptions(
        listen=args.listen,
        reply=args.reply,
        rate=args.rate,
        target=args.target,
        target_script=script,
        max_speed=args.max_speed,
        max_acceleration=args.max_acceleration,
        max_angular_speed=args.max_angular_speed,
        latency=args.latency,
        log=args.log,
        duration=args.duration,
        quiet=args.quiet,
        key=args.key_file,
        drop=args.drop,
        corrupt=args.corrupt,
        duplicate=args.duplicate,
        reorder=args.reorder,
        delay_every=delay_every,
        delay_seconds=delay_seconds,
        silent_after=args.silent_after,
        silent_for=args.silent_for,
        move=args.move,
    )
    options.validate()
    if options.move is not None:
        after, velocity, duration = options.move
        with np.errstate(over="ignore"):
            end = np.asarray(options.target) + duration * np.asarray(velocity)
        if not np.all(np.abs(end) <= MAX_TARGET):  # an overflow to inf too
            raise ValueError(
                f"--move: takes the target to {_format_vector(end)} m, beyond +-{MAX_TARGET:g} m "
                f"(--target {_format_vector(options.target)}, for {duration:g} s)"
            )
    return options


def main(argv: list[str] | None = None) -> int:
    """``saros epos-mock``: 0 after a clean stop, 2 for bad arguments."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        try:
            options = options_from_args(args)
        except ValueError as error:
            parser.error(str(error))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(options.listen)
        except OSError as error:
            sock.close()
            parser.error(f"--listen {_format_address(options.listen)}: {error.strerror or error}")
    except SystemExit as exit_:
        return exit_.code if isinstance(exit_.code, int) else EXIT_BAD_INPUT

    if options.log is not None:
        try:
            open(options.log, "w").close()  # fail now, as a bad argument, not mid-run
        except OSError as error:
            sock.close()
            print(
                f"{PROG}: error: --log {options.log}: {error.strerror or error} "
                f"(see {PROG} --help)",
                file=sys.stderr,
            )
            return EXIT_BAD_INPUT

    stop = threading.Event()
    received_signal: list[str] = []

    def handler(number, _frame):
        received_signal.append(signal.Signals(number).name)
        stop.set()

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for number in (signal.SIGINT, signal.SIGTERM):
            previous[number] = signal.signal(number, handler)
    try:
        if not options.quiet:
            host, port = sock.getsockname()[:2]
            reply = _format_address(options.reply) if options.reply else "the first chaser sender"
            print(
                f"{PROG}: listening on {host}:{port}, target states at {options.rate:g} Hz "
                f"to {reply}",
                file=sys.stderr,
                flush=True,
            )
        statistics = run_mock(options, stop, sock=sock)
    finally:
        sock.close()
        for number, old in previous.items():
            signal.signal(number, old)
    if received_signal:
        statistics.stopped_by = received_signal[0]
    print("\n".join(statistics.lines()), flush=True)
    if not options.quiet:
        print(f"{PROG}: stopped by {statistics.stopped_by}", file=sys.stderr, flush=True)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
