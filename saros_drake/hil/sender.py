"""The sender process: each chaser state on the wire at its deadline, while
the simulation computes the next ones.

Why a process: what must be punctual (a datagram at t0 + k/250 s) and what
may vary (advancing the diagram: Python callbacks, the receiver's drain, a
catch-up after a stall) share one interpreter otherwise. A sender *thread*
would not help: pydrake's ``Simulator.AdvanceTo`` releases the GIL (drake
PR #20811; measured here: a Python thread runs freely during a C++-only
``AdvanceTo``), but every Python callback of our diagram takes it back, and
a thread waiting for the GIL waits up to the switch interval (5 ms). A
process has its own interpreter, its own scheduling class (SCHED_FIFO above
the simulation where the OS allows) and may run on the other core.

What the two processes share: the UDP socket (the child sends from a
duplicate of its descriptor, so the facility still answers to the address
it hears from and the simulation receives on it, RSI style) and a Unix
SOCK_SEQPACKET pair, one message per datagram each way:

* simulation -> sender: a packed chaser state, the cycle it belongs to
  and its deadline (monotonic clock, shared by all processes of the host);
  or the last one (ABORTING), sent at once.
* sender -> simulation: HELLO (what the OS allowed the sender), then per
  datagram SENDING (sequence, cycle, our clock read just before the
  ``sendto``, the bytes as they go out) written *before* the datagram
  leaves, so a target state echoing it can never be read before its send
  time is known, and RESULT (the errno of the ``sendto``, 0 for none); or
  DROPPED (a cycle not sent).

The sender alone numbers what goes on the wire and stamps the send time
(``wire.stamp_chaser_state``), signs it with a key (the signer's timestamps
then increase in the one process that signs), and applies the rules of the
slot: it sends the newest datagram that is due; one more than a period past
its deadline, or one a newer due datagram supersedes, is dropped; a slot
whose datagram would be the seventh within 20 ms is dropped (the burst
guard); a datagram that follows a slot not sent carries DEADLINE_MISSED.

``python -m saros_drake.hil.sender`` is the child's entry point (started by
:class:`ProcessSender`, not by hand); it imports no pydrake.
"""

from __future__ import annotations

import collections
import ctypes
import ctypes.util
import errno
import gc
import math
import os
import select
import socket
import struct
import subprocess
import sys
import time

from saros_drake.hil.realtime import BURST_LIMIT, BURST_WINDOW
from saros_drake.hil.wire import Status, stamp_chaser_state

#: The sender sleeps until this long (s) before a deadline, then spins: a
#: woken process is up to ~0.1 ms late (SCHED_FIFO), more when it is not.
SPIN = 0.0003
#: SCHED_FIFO priorities asked for: the sender above the simulation, both
#: below the kernel's own threaded interrupts (50) would starve nothing
#: of the kernel's; 1..99 is the range.
SENDER_PRIORITY = 70
SIMULATION_PRIORITY = 40

# Messages (little-endian; a datagram's bytes follow the header).
_CYCLE, _FINAL, _KEY, _STOP = 1, 2, 3, 4
_TO_SENDER = struct.Struct("<Bxxxqd")  # kind, cycle, deadline
_HELLO, _SENDING, _RESULT, _DROPPED = 10, 11, 12, 13
_SENDING_HEAD = struct.Struct("<BxxxIqd")  # kind, sequence, cycle, clock before sendto
_RESULT_MSG = struct.Struct("<BxxxIi")  # kind, sequence, errno (0: sent)
_DROPPED_MSG = struct.Struct("<B?xxq")  # kind, superseded by the last word, cycle
_MAX_MESSAGE = 4096


def realtime_os(priority: int) -> str:
    """Asks the OS for real-time treatment of the calling thread:
    SCHED_FIFO at ``priority`` (0: not asked) and all its memory locked.
    Returns what was granted and refused, in words; never raises."""
    said = []
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            said.append(f"SCHED_FIFO {priority}")
        except (OSError, AttributeError) as error:
            said.append(f"SCHED_FIFO refused ({_reason(error)})")
    libc_name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(libc_name, use_errno=True)
        if libc.mlockall(3) == 0:  # MCL_CURRENT | MCL_FUTURE
            said.append("memory locked")
        else:
            said.append(f"mlockall refused ({os.strerror(ctypes.get_errno())})")
    except (OSError, AttributeError) as error:
        said.append(f"mlockall unavailable ({_reason(error)})")
    return ", ".join(said)


def _reason(error: BaseException) -> str:
    return getattr(error, "strerror", None) or str(error) or type(error).__name__


class ProcessSender:
    """The simulation's side of the sender process, in place of a
    ``UdpSender`` (the publisher calls ``send`` in its forced publish).

    ``plan(cycle, deadline)`` says which slot the next ``send`` fills;
    ``plan_final()`` makes it the last datagram, sent at once. What the
    child reports is taken in by ``collect`` (the loop calls it every cycle,
    the receiver before it looks up a send time): the record, the counts,
    and the cycles sent, for the deadline monitor (``take_sent``).

    Args:
        sender: the ``UdpSender`` whose socket, destination, signer key and
            record this process takes over.
        key: the shared secret (None: unsigned), handed to the child over
            the pipe (never on its command line).
        period: the slot period (s).
        priority: SCHED_FIFO priority asked for the child (0: none).
    """

    def __init__(self, sender, *, key: bytes | None, period: float, priority: int):
        self.address = sender.address
        self.socket = sender.socket
        self.record = sender.record
        self.counters = sender.counters
        self._key = key or b""
        self._period = float(period)
        self._priority = int(priority)
        self._process: subprocess.Popen | None = None
        self._control: socket.socket | None = None
        self._plan: tuple[int, int, float] = (_CYCLE, 0, 0.0)
        #: Datagrams handed to the child, and those it has reported on.
        self.handed = 0
        self.reported = 0
        #: The sequence of the next datagram the child sends.
        self.next_sequence = 0
        #: Our clock just before the newest sendto (s).
        self.last_sent_at = math.nan
        #: What the OS allowed the child (its HELLO).
        self.granted = ""
        self._sent: list[tuple[int, float]] = []
        #: Cycles the child dropped (too late, superseded, the burst guard;
        #: not those the last word superseded).
        self.dropped = 0
        self.final_sent = False

    # -- lifetime ---------------------------------------------------------

    def start(self, timeout: float = 30.0) -> str:
        """Starts the child and waits for its HELLO; returns what the OS
        allowed it. RuntimeError if it does not come up."""
        if self._process is not None:
            return self.granted
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        host, port = self.address
        command = [
            sys.executable,
            "-m",
            "saros_drake.hil.sender",
            str(theirs.fileno()),
            str(self.socket.fileno()),
            host,
            str(port),
            repr(self._period),
            str(self._priority),
        ]
        try:
            self._process = subprocess.Popen(
                command, pass_fds=(theirs.fileno(), self.socket.fileno()), close_fds=True
            )
        finally:
            theirs.close()
        self._control = ours
        ours.send(_TO_SENDER.pack(_KEY, 0, 0.0) + self._key)
        ours.settimeout(timeout)
        try:
            message = ours.recv(_MAX_MESSAGE)
        except TimeoutError:
            message = b""
        ours.settimeout(None)
        if not message or message[0] != _HELLO:
            self.stop()
            raise RuntimeError("the sender process did not start")
        self.granted = message[1:].decode()
        return self.granted

    def stop(self, timeout: float = 5.0) -> None:
        """Ends the child (after what it was handed is reported, at most
        ``timeout`` s)."""
        if self._process is None:
            return
        try:
            self.wait_reports(time.monotonic() + timeout)
            self._control.send(_TO_SENDER.pack(_STOP, 0, 0.0))
        except OSError:
            pass
        try:
            self._process.wait(timeout)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._collect_now()
        self._control.close()
        self._process = None

    def close(self) -> None:
        self.stop()
        self.socket.close()

    # -- the loop's side --------------------------------------------------

    def plan(self, cycle: int, deadline: float) -> None:
        self._plan = (_CYCLE, cycle, deadline)

    def plan_final(self) -> None:
        self._plan = (_FINAL, -1, 0.0)

    def send(self, datagram: bytes) -> bool:
        """Hands ``datagram`` to the child for the planned slot."""
        kind, cycle, deadline = self._plan
        self._control.send(_TO_SENDER.pack(kind, cycle, deadline) + datagram)
        self.handed += 1
        return True

    def collect(self) -> None:
        """Takes in everything the child has reported so far (no waiting)."""
        if self._control is not None:
            self._collect_now()

    def wait_reports(self, until: float) -> bool:
        """Takes in reports until every datagram handed is reported on, or
        until the clock reads ``until``; whether all were."""
        while self.reported < self.handed:
            remaining = until - time.monotonic()
            if remaining <= 0:
                return False
            ready, _, _ = select.select([self._control], [], [], remaining)
            if ready:
                self._collect_now()
        return True

    def take_sent(self) -> list[tuple[int, float]]:
        """The cycles sent since the last call, as (cycle, clock just before
        its sendto), in order."""
        sent, self._sent = self._sent, []
        return sent

    def _collect_now(self) -> None:
        control = self._control
        while True:
            try:
                message = control.recv(_MAX_MESSAGE, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if not message:
                return
            kind = message[0]
            if kind == _SENDING:
                _, sequence, cycle, clock = _SENDING_HEAD.unpack_from(message)
                if self.record is not None:
                    self.record.sent(message[_SENDING_HEAD.size :], clock, True)
                self.last_sent_at = clock
                self.next_sequence = sequence + 1
                if cycle >= 0:
                    self._sent.append((cycle, clock))
                else:
                    self.final_sent = True
            elif kind == _RESULT:
                _, sequence, number = _RESULT_MSG.unpack(message)
                self.reported += 1
                if number == 0:
                    self.counters.sent += 1
                else:
                    name = errno.errorcode.get(number, f"errno{number}")
                    self.counters.errors[name] = self.counters.errors.get(name, 0) + 1
                    if self.record is not None:
                        self.record.failed(sequence)
            elif kind == _DROPPED:
                _, by_final, _ = _DROPPED_MSG.unpack(message)
                self.reported += 1
                self.dropped += not by_final


# -- the child ---------------------------------------------------------------


def serve(control: socket.socket, udp: socket.socket, destination, period: float) -> None:
    """The sender's loop (module docstring); returns when told to stop or
    when the simulation's end of ``control`` closes."""
    from saros_drake.hil.auth import Signer

    message = control.recv(_MAX_MESSAGE)
    key = message[_TO_SENDER.size :] if message and message[0] == _KEY else b""
    signer = Signer(bytes(key)) if key else None
    clock = time.monotonic
    queue: collections.deque = collections.deque()  # [kind, cycle, deadline, bytearray]
    recent: collections.deque = collections.deque(maxlen=BURST_LIMIT)
    sequence = 0
    last_cycle = -1
    missed = Status.DEADLINE_MISSED.value
    while True:
        timeout = None
        if queue:
            timeout = queue[0][2] - SPIN - clock()
        if timeout is None or timeout > 0:
            select.select([control], [], [], timeout)
        while True:
            try:
                message = control.recv(_MAX_MESSAGE, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                break
            if not message:
                return
            kind, cycle, deadline = _TO_SENDER.unpack_from(message)
            if kind == _STOP:
                return
            if kind == _FINAL:  # the last word supersedes whatever waits
                while queue:
                    control.send(_DROPPED_MSG.pack(_DROPPED, True, queue.popleft()[1]))
            queue.append((kind, cycle, deadline, bytearray(message[_TO_SENDER.size :])))
        if not queue:
            continue
        kind, cycle, deadline, datagram = queue[0]
        now = clock()
        if kind == _CYCLE:
            if deadline - now > SPIN:
                continue
            superseded = len(queue) > 1 and queue[1][2] <= now
            if superseded or now - deadline > period:
                queue.popleft()
                control.send(_DROPPED_MSG.pack(_DROPPED, False, cycle))
                continue
            while now < deadline:
                now = clock()
            if len(recent) == BURST_LIMIT and now - recent[0] < BURST_WINDOW:
                queue.popleft()
                control.send(_DROPPED_MSG.pack(_DROPPED, False, cycle))
                continue
        queue.popleft()
        status = missed if kind == _CYCLE and cycle != last_cycle + 1 else 0
        now = clock()
        stamp_chaser_state(datagram, sequence, now, status)
        out = signer(bytes(datagram)) if signer is not None else bytes(datagram)
        control.send(_SENDING_HEAD.pack(_SENDING, sequence, cycle, now) + out)
        try:
            udp.sendto(out, destination)
            number = 0
        except OSError as error:
            number = error.errno or -1
        recent.append(now)
        control.send(_RESULT_MSG.pack(_RESULT, sequence, number))
        sequence = (sequence + 1) % 2**32
        if kind == _CYCLE:
            last_cycle = cycle


def main(argv: list[str] | None = None) -> int:
    control_fd, udp_fd, host, port, period, priority = (argv or sys.argv[1:])[:6]
    control = socket.socket(fileno=int(control_fd))
    udp = socket.socket(fileno=int(udp_fd))
    udp.setblocking(False)
    granted = realtime_os(int(priority))
    # The loop allocates next to nothing and frees by reference counting.
    gc.collect()
    gc.freeze()
    gc.disable()
    control.send(bytes([_HELLO]) + granted.encode())
    try:
        serve(control, udp, (host, int(port)), float(period))
    except (BrokenPipeError, ConnectionResetError):
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
