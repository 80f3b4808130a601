"""One run of the facility emulator: chaser states in, target states out.

It receives CHASER_STATE datagrams (``saros_drake.hil.wire``, version 2) on
one UDP socket, moves the emulated robot (``robot``) towards the commanded
chaser pose, and sends TARGET_STATE datagrams back from the same socket at a
fixed rate, through the injected network faults (``faults``), counting
everything (``statistics``) and logging every datagram received.

Target states
-------------
At ``--rate`` Hz on a fixed schedule (tick n at start_time + n/rate; if a
tick is sent more than one period late, the ticks already due by then are
skipped and counted as ``missed_ticks``, never sent in a burst), each with
the emulator's own sequence number (0, 1, 2, ... +1 per produced target
state), ``sim_time`` = the chaser sim_time of the active command (0 before
any), ``send_time`` = the emulator's monotonic time at packing, ``p_FT`` =
``--target``, or the ``--target-script`` interpolated at ``send_time`` −
T_first (T_first: when the first valid chaser state arrived, the run's
start; held at its first row before that and after its last row), or
``--target`` moved by ``--move``, the measured chaser pose = the emulated
robot's pose at that moment, and the applied echo (wire version 2): the
sequence number of the active command and the monotonic time it became
active (its due time rounded up to the robot's grid; no echo before the
first command).

``--move AFTER:VX,VY,VZ:FOR``: the target point starts at ``--target`` and,
AFTER seconds after the first valid chaser state arrived (the run's start,
whenever the emulator was started), moves at (VX, VY, VZ) m/s for FOR
seconds, then holds: p_FT = target + v·clamp(T − T_first − AFTER, 0, FOR)
at the target state's own ``send_time`` T. ``first_chaser_time`` in the
statistics is T_first.

p_FT is where the target is at the state's ``send_time``, not at its tick's
scheduled time: a receiver that estimates the target's velocity from the
stamps (``hil.target_prediction`` does) then sees the motion as it is, also
when a busy host sends a tick late (a tick stamped 150 ms late, then one on
time, would otherwise give a velocity sample 16 times the target's).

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
"""

from __future__ import annotations

import csv
import math
import select
import socket
import sys
import time

import numpy as np

from saros_drake.hil.auth import Signer, fresh, verify, wall_stamp
from saros_drake.hil.epos_mock.faults import Faults
from saros_drake.hil.epos_mock.options import Address, MockOptions
from saros_drake.hil.epos_mock.robot import EmulatedRobot
from saros_drake.hil.epos_mock.statistics import ChaserStream, MockStatistics, format_address
from saros_drake.hil.wire import (
    VERSION,
    ChaserState,
    TargetState,
    WireError,
    next_sequence,
    pack,
    unpack,
)

PROG = "saros epos-mock"
#: Longest select timeout (s).
MAX_WAIT = 0.001
#: Most datagrams read per loop iteration (the loop stays responsive).
MAX_READS_PER_ITERATION = 64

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
        self.stream = ChaserStream(self.stats)
        self.faults = Faults(options, self._send, self.stats.faults)
        self.period = 1.0 / options.rate
        self.sequence = 0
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

    def _tick(self, n: int, now: float) -> None:
        s = self.stats
        if s.reply is None:
            s.ticks_without_reply += 1
            return
        first = s.first_chaser_time
        # The tick's scheduled time (not when it ran) from the run's start.
        since_first = None if first is None else self.start_time + n * self.period - first
        if self.faults.silences(since_first):
            return
        robot = self.robot
        robot.advance(now)
        applied = robot.command_sequence is not None and robot.valid
        send_time = time.monotonic()
        message = TargetState(
            sequence=self.sequence,
            sim_time=robot.command_sim_time,
            send_time=send_time,
            p_FT=self._target_at(send_time),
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
        self.faults.send(s.target_states, datagram, message.send_time)

    def _target_at(self, t: float) -> np.ndarray:
        """p_FT at monotonic time ``t`` (a target state's send stamp): the
        script's, or the target moved by --move."""
        o = self.options
        first = self.stats.first_chaser_time
        if o.target_script is not None:
            # Script time from the run's start, as --move and --silent-after:
            # not from whenever the emulator was started.
            return o.target_script.at(-math.inf if first is None else t - first)
        if o.move is None or first is None:
            return self.target
        after, velocity, duration = o.move
        moved = min(max(t - first - after, 0.0), duration)
        return self.target + moved * np.asarray(velocity, dtype=float)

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
                    f"{PROG}: error: datagrams from {format_address(sender)} are rejected: "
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
            event = self.stream.update(message.sequence)
            if event in ("first", "next", "gap"):
                robot.command(t, message)
                robot.advance(t)  # a command without latency applies now
        else:
            s.rejected[kind] = s.rejected.get(kind, 0) + 1
        if self.writer is not None:
            self._log(t, sender, len(data), kind or "accepted", event, message)

    def _log(self, t, sender, size, result, event, message) -> None:
        row = [repr(t), format_address(sender), size, result, event]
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
            self.faults.release_due(now)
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
            if self.faults.next_due is not None:
                wake = min(wake, self.faults.next_due)
            if end is not None:
                wake = min(wake, end)
            timeout = min(MAX_WAIT, max(0.0, wake - time.monotonic()))
            readable, _, _ = select.select([self.sock], [], [], timeout)
            if readable:
                self._drain()
        now = time.monotonic()
        self.robot.advance(now)
        s.held_at_stop = self.faults.held
        s.elapsed = now - self.start_time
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
