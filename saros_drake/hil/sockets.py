"""Non-blocking UDP endpoints for the EPOS link, injected into the systems.

The systems never open sockets themselves: a test or a caller hands them an
endpoint (or a fake). What an endpoint counts (datagrams sent, send errors)
is bookkeeping of the outside world, not simulation state, so it lives here
and not in the Context.

Addresses are resolved here, once, before a run (``resolve_address``): a
host name that does not resolve is bad input, and no send ever waits on a
name lookup.
"""

import errno
import math
import socket
import time
from dataclasses import dataclass, field

from saros_drake.config import ConfigError, parse_address
from saros_drake.hil.auth import wall_stamp
from saros_drake.hil.record import LinkRecord
from saros_drake.hil.wire import next_sequence

Address = tuple[str, int]
#: The interface a socket binds to unless told otherwise.
LOOPBACK = "127.0.0.1"


def resolve_address(
    text: str, where: str, *, port_required: bool = True, port_zero: bool = False
) -> tuple[str, int | None]:
    """ "HOST:PORT" (or "HOST" when the port is optional) as (IPv4 address,
    port): the one name lookup the link makes.

    Args:
        where: names the option or field in the error (``--epos``,
            ``hil.epos_address``).
        port_zero: whether port 0 (a free port picked at bind time) is allowed.

    Raises:
        ConfigError: naming ``where`` and the text.
    """
    host, port = parse_address(text, where, port_required=port_required)
    if port == 0 and not port_zero:
        raise ConfigError(f"{where} = {text!r}: port must be in 1..65535")
    try:
        info = socket.getaddrinfo(host.strip("[]"), port or 0, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise ConfigError(f"{where} = {text!r}: cannot resolve {host!r} ({reason})") from None
    return info[0][4][0], port


def bind_udp(address: Address) -> socket.socket:
    """A non-blocking UDP socket bound to ``address`` (port 0: a free one),
    with a receive buffer large enough that a burst while the simulation
    computes is not lost. OSError if it cannot be bound."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setblocking(False)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    return sock


def check_route(interface: str, destination: Address) -> None:
    """OSError unless a socket bound to ``interface`` can send to
    ``destination`` (a loopback socket cannot reach a lab network: EINVAL
    at every send). A connected probe asks the kernel's routing once."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((interface, 0))
        probe.connect(destination)


@dataclass
class SendCounters:
    """What a sender did: datagrams sent, and send errors by errno name."""

    sent: int = 0
    errors: dict[str, int] = field(default_factory=dict)

    @property
    def error_count(self) -> int:
        return sum(self.errors.values())


class UdpSender:
    """Sends datagrams to one address without ever blocking.

    ``sock`` is the bound socket to send from (default: a new one on the
    loopback interface; an unbound socket would bind to every interface at
    its first send). ``signer`` (``saros_drake.hil.auth.Signer``) appends
    the signature to every datagram. A send that fails (no peer listening:
    ECONNREFUSED after an ICMP port unreachable; a full buffer: EAGAIN) is
    counted by errno and dropped. ``record`` (a :class:`LinkRecord`) keeps
    every datagram as sent, under its sequence number.
    """

    def __init__(
        self,
        address: Address,
        *,
        sock: socket.socket | None = None,
        signer=None,
        clock=time.monotonic,
        record: LinkRecord | None = None,
    ):
        self.address = address
        self.socket = sock if sock is not None else bind_udp((LOOPBACK, 0))
        self.socket.setblocking(False)
        self._signer = signer
        self._clock = clock
        self.record = record
        self.counters = SendCounters()
        #: Clock reading right after the last sendto (s).
        self.last_sent_at = float("nan")
        #: The sequence number of the next datagram: +1 per datagram handed
        #: to the OS, so a gap at the receiver means a datagram was lost.
        self.next_sequence = 0

    def send(self, datagram: bytes) -> bool:
        """Sends ``datagram``; False (and counted) when the OS refused it."""
        self.next_sequence = next_sequence(self.next_sequence)
        if self._signer is not None:
            datagram = self._signer(datagram)
        try:
            self.socket.sendto(datagram, self.address)
        except OSError as error:
            name = type(error).__name__ if error.errno is None else _errno_name(error.errno)
            self.counters.errors[name] = self.counters.errors.get(name, 0) + 1
            self.last_sent_at = self._clock()
            if self.record is not None:
                self.record.sent(datagram, self.last_sent_at, False)
            return False
        self.last_sent_at = self._clock()
        self.counters.sent += 1
        if self.record is not None:
            self.record.sent(datagram, self.last_sent_at, True)
        return True

    def close(self) -> None:
        self.socket.close()


class UdpReceiver:
    """Drains a bound, non-blocking UDP socket: its own, bound to
    ``address``, or ``sock`` (for example the sender's, RSI style).

    What the receiver system reads through it (``drain``, ``sent_at``,
    ``judged``) is what ``saros replay`` stands in for with the record of a
    run (``saros_drake.hil.replay.ReplaySocket``): every outside-world
    input of the receiver's update passes here. ``record`` (a
    :class:`LinkRecord`) keeps each datagram; datagrams are then read
    straight into it. ``sync`` (no arguments) is called before a send time
    is looked up (``ProcessSender.collect``).
    """

    #: Datagrams larger than this are truncated by the OS read and then
    #: rejected by the size check.
    MAX_DATAGRAM = 2048

    def __init__(
        self,
        address: Address | None = None,
        *,
        sock: socket.socket | None = None,
        record: LinkRecord | None = None,
        clock=time.monotonic,
        sync=None,
    ):
        if (address is None) == (sock is None):
            raise TypeError("UdpReceiver: give an address to bind or a socket, not both")
        self.socket = sock if sock is not None else bind_udp(address)
        self.address = self.socket.getsockname()
        self.record = record
        self._clock = clock
        self._sync = sync

    def drain(self, sim_time: float, limit: int = 1024):
        """(wall, datagrams): the wall clock (µs since the epoch, read once)
        and up to ``limit`` waiting datagrams, oldest first, each as
        (bytes, sender, our clock right after reading it, record index or
        -1), consumed by the receiver's update at ``sim_time``."""
        wall = wall_stamp()
        received = []
        record = self.record
        for _ in range(limit):
            try:
                if record is not None:
                    data, address, index = record.read_into(self.socket)
                else:
                    data, address = self.socket.recvfrom(self.MAX_DATAGRAM + 1)
                    index = -1
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                # An ICMP error reported on a UDP socket (ECONNREFUSED after
                # a send to a closed port): it is consumed by this call, and
                # datagrams may wait behind it.
                continue
            clock = self._clock()
            if record is not None:
                record.consumed(index, address, clock, sim_time, wall)
            received.append((data, address, clock, index))
        return wall, received

    def judged(self, index: int, verdict: int, round_trip: float) -> None:
        """What the receiver made of datagram ``index`` (into the record)."""
        if self.record is not None:
            self.record.judged(index, verdict, round_trip)

    def sent_at(self, sequence: int) -> float:
        """Our clock right after chaser state ``sequence`` was sent (NaN
        when unknown): the start of a round trip. With a sender process,
        its reports are taken in first (``sync``): it reports a send before
        the datagram leaves, so an echo is never read before it."""
        if self._sync is not None:
            self._sync()
        return self.record.sent_at(sequence) if self.record is not None else math.nan

    def close(self) -> None:
        self.socket.close()


def free_udp_port(host: str = LOOPBACK) -> int:
    """A UDP port on ``host`` that nothing was bound to a moment ago (the
    operating system's pick), for loopback runs and benchmarks."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def _errno_name(number: int) -> str:
    return errno.errorcode.get(number, f"errno{number}")
