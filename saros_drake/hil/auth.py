"""Optional message authentication of the EPOS link (``hil.key_file``).

Modelled on MAVLink 2's message signing: both ends hold a shared secret,
and every datagram carries a trailer of 40 bytes after its wire-format
bytes (``saros_drake.hil.wire``, unchanged):

| offset after the wire datagram | type | meaning |
|---|---|---|
| 0 | uint64 | signing timestamp, µs since the Unix epoch (wall clock) |
| 8 | bytes[32] | HMAC-SHA256(key, wire datagram ‖ timestamp) |

The timestamps of one sender strictly increase.

The tag covers every byte before it, so the sequence number and the send
time of the header are covered too. A receiver with a key checks the tag
(``verify``) before it reads any field, and then accepts a datagram only if
its timestamp is newer than that of the newest datagram it accepted from
the sender, and, for the first one of a stream (or of a resynchronised
one), within ``FRESHNESS`` of its own wall clock: a recorded datagram can be
replayed neither within a run nor in a later one. This asks the two hosts'
clocks to agree within a minute (NTP does far better).

An unsigned datagram reaching a receiver with a key is rejected as a bad
signature, a signed one reaching a receiver without by the size check: both
ends must be given the same key.
"""

import hashlib
import hmac
import struct
import time
from pathlib import Path

from saros_drake.hil.wire import WireError

TAG_SIZE = 32
TRAILER_SIZE = 8 + TAG_SIZE
#: Shortest key accepted (bytes): the HMAC-SHA256 block of security.
MIN_KEY_SIZE = 32
#: How far (s) the first signed datagram of a stream may be from the
#: receiver's wall clock (MAVLink 2 accepts one minute).
FRESHNESS = 60.0
_STAMP = struct.Struct("<Q")


class SignatureError(WireError):
    """A signed datagram whose tag does not match (or that is too short to
    carry one)."""

    kind = "signature"


def load_key(path: "str | Path") -> bytes:
    """The shared secret in ``path``: its bytes, one trailing newline
    removed (so that ``secrets.token_hex(32)`` printed into a file works).

    Raises:
        ValueError: the file cannot be read or holds fewer than
            ``MIN_KEY_SIZE`` bytes.
    """
    try:
        key = Path(path).read_bytes()
    except OSError as error:
        raise ValueError(f"cannot read {str(path)!r}: {error.strerror or error}") from None
    key = key.removesuffix(b"\n").removesuffix(b"\r")
    if len(key) < MIN_KEY_SIZE:
        raise ValueError(
            f"{str(path)!r} holds {len(key)} bytes, a key needs at least {MIN_KEY_SIZE} "
            "(e.g. python3 -c 'import secrets; print(secrets.token_hex(32))' > FILE)"
        )
    return key


def _tag(key: bytes, signed_part) -> bytes:
    return hmac.new(key, signed_part, hashlib.sha256).digest()


def sign(key: bytes, datagram: bytes, stamp: int) -> bytes:
    """``datagram`` followed by the signing timestamp ``stamp`` (µs) and the
    tag over both."""
    signed_part = datagram + _STAMP.pack(stamp)
    return signed_part + _tag(key, signed_part)


def verify(key: bytes, signed: bytes) -> tuple[memoryview, int]:
    """The wire datagram inside ``signed`` and its signing timestamp (µs).

    Raises:
        SignatureError: the tag does not match (compared in constant time).
    """
    if len(signed) < TRAILER_SIZE:
        raise SignatureError(f"datagram of {len(signed)} bytes cannot carry a signature")
    data = memoryview(signed)
    body_end = len(signed) - TAG_SIZE
    if not hmac.compare_digest(_tag(key, data[:body_end]), data[body_end:]):
        raise SignatureError("signature does not match the key")
    (stamp,) = _STAMP.unpack_from(data, body_end - 8)
    return data[: body_end - 8], stamp


def wall_stamp() -> int:
    """Now on the wall clock, in µs since the Unix epoch."""
    return time.time_ns() // 1000


def fresh(stamp: int, wall: int) -> bool:
    """Whether signing timestamp ``stamp`` is within ``FRESHNESS`` of the
    wall clock reading ``wall`` (both µs)."""
    return abs(stamp - wall) <= FRESHNESS * 1e6


class Signer:
    """Signs one sender's datagrams with strictly increasing timestamps
    (outside-world bookkeeping, like a sender's sequence numbers)."""

    def __init__(self, key: bytes, clock=wall_stamp):
        self._key = key
        self._clock = clock
        self._last = 0

    def __call__(self, datagram: bytes) -> bytes:
        self._last = max(self._clock(), self._last + 1)
        return sign(self._key, datagram, self._last)
