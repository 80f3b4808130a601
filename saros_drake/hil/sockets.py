"""Non-blocking UDP endpoints for the EPOS link, injected into the systems.

The systems never open sockets themselves: a test or a caller hands them an
endpoint (or a fake). What an endpoint counts (datagrams sent, send errors)
is bookkeeping of the outside world, not simulation state, so it lives here
and not in the Context.
"""

import socket
import time
from dataclasses import dataclass, field

from saros_drake.hil.wire import next_sequence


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

    A send that fails (no peer listening: ECONNREFUSED after an ICMP port
    unreachable; a full buffer: EAGAIN) is counted by errno and dropped.
    """

    def __init__(
        self, address: tuple[str, int], *, sock: socket.socket | None = None, clock=time.monotonic
    ):
        self.address = address
        self._socket = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.setblocking(False)
        self._clock = clock
        self.counters = SendCounters()
        #: Clock reading right after the last sendto (s).
        self.last_sent_at = float("nan")
        #: The sequence number of the next datagram: +1 per datagram handed
        #: to the OS, so a gap at the receiver means a datagram was lost.
        self.next_sequence = 0

    def send(self, datagram: bytes) -> bool:
        """Sends ``datagram``; False (and counted) when the OS refused it."""
        self.next_sequence = next_sequence(self.next_sequence)
        try:
            self._socket.sendto(datagram, self.address)
        except OSError as error:
            name = type(error).__name__ if error.errno is None else _errno_name(error.errno)
            self.counters.errors[name] = self.counters.errors.get(name, 0) + 1
            self.last_sent_at = self._clock()
            return False
        self.last_sent_at = self._clock()
        self.counters.sent += 1
        return True

    def close(self) -> None:
        self._socket.close()


class UdpReceiver:
    """A bound, non-blocking UDP socket; ``receive`` drains what is waiting."""

    #: Datagrams larger than this are truncated by the OS read and then
    #: rejected by the wire format's size check.
    MAX_DATAGRAM = 2048

    def __init__(self, address: tuple[str, int]):
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.setblocking(False)
        # A large buffer: a burst while the simulation computes is not lost.
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._socket.bind(address)
        self.address = self._socket.getsockname()

    def receive(self, limit: int = 1024) -> list[tuple[bytes, tuple[str, int]]]:
        """Up to ``limit`` waiting datagrams with their senders, oldest first."""
        received = []
        for _ in range(limit):
            try:
                received.append(self._socket.recvfrom(self.MAX_DATAGRAM + 1))
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                # ICMP errors reported on a UDP socket: nothing to read.
                break
        return received

    def close(self) -> None:
        self._socket.close()


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port on ``host`` that nothing was bound to a moment ago (the
    operating system's pick), for loopback runs and benchmarks."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def _errno_name(number: int) -> str:
    import errno

    return errno.errorcode.get(number, f"errno{number}")
