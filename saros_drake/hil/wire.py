"""Wire format version 2 between saros_drake and the EPOS 2.0 facility.

saros_drake sends the simulated chaser's state to DLR's EPOS 2.0 facility
(two KUKA robots, commanded at 250 Hz) as CHASER_STATE datagrams and receives
the target state back as TARGET_STATE datagrams. Each message is one UDP
datagram of a fixed size: little-endian, no padding, IEEE 754 binary64 floats,
unsigned integers. ``pack`` and ``unpack`` are pure functions (no sockets, no
clocks); the socket side lives in the publisher and receiver systems.

Frames (monogram notation, see the chaser spec): F is the facility frame, S
the satellite body frame (origin at the satellite CoM), T the target point.
``R_FS`` is the orientation of S in F; its quaternion is (w, x, y, z), scalar
first, unit norm (either sign). The attitude angles are the report's 1-2-3
angles (Hughes, Eq. 2.28-2.29) with a = F and b = S:
C_ba = R_FSᵀ = C3(yaw) C2(pitch) C1(roll). This is not Drake's RollPitchYaw.

Header, 32 bytes, the same for every message type:

| offset | type | unit | meaning |
|---|---|---|---|
| 0 | uint32 | - | magic 0x534F5253 (bytes b"SROS") |
| 4 | uint16 | - | version = 2 |
| 6 | uint16 | - | message type: 1 = CHASER_STATE, 2 = TARGET_STATE |
| 8 | uint32 | - | sequence number (sender's, +1 per datagram, wraps at 2^32) |
| 12 | uint32 | bytes | total datagram size (must equal the fixed size of the type) |
| 16 | float64 | s | simulation time |
| 24 | float64 | s | sender's monotonic send time |

CHASER_STATE payload (type 1), total size 152 bytes:

| offset | type | unit | meaning |
|---|---|---|---|
| 32 | float64[3] | m | chaser (satellite CoM) position in the facility frame F, p_FS |
| 56 | float64[4] | - | attitude quaternion of R_FS, (w, x, y, z), unit norm |
| 88 | float64[3] | rad | attitude 1-2-3 angles (roll, pitch, yaw) of R_FS |
| 112 | float64[3] | rad/s | angular velocity w_FS_S (in S) |
| 136 | uint8 | - | satellite control (propulsion) trigger, 0/1 |
| 137 | uint8 | - | robot trigger, 0/1 |
| 138 | uint16 | - | reserved, 0 |
| 140 | uint32 | - | status word (bit flags, Status) |
| 144 | uint32 | - | reserved, 0 |
| 148 | uint32 | - | CRC-32 (zlib.crc32) of bytes [0, 148) |

TARGET_STATE payload (type 2), total size 136 bytes:

| offset | type | unit | meaning |
|---|---|---|---|
| 32 | float64[3] | m | target point p_FT in F |
| 56 | uint32 | - | flags: bit 0 = measured chaser pose valid, bit 1 = applied echo valid |
| 60 | uint32 | - | newest chaser-state sequence the facility has applied (valid if bit 1) |
| 64 | float64[3] | m | measured chaser position p_FS (valid if flag) |
| 88 | float64[4] | - | measured chaser quaternion (w,x,y,z) (valid if flag) |
| 120 | float64 | s | facility's monotonic time that chaser state was applied (valid if bit 1) |
| 128 | uint32 | - | reserved, 0 |
| 132 | uint32 | - | CRC-32 of bytes [0, 132) |

The *applied echo* (new in version 2) closes the loop's clock: the
facility says which chaser state it is executing (the newest one it has
started to command its robot to) and since when, on its own clock. With
our send time T1 of that chaser state, the facility's applied time T2 and
send time T3, and our time T4 of reading the target state, the round-trip
delay is (T4 − T1) − (T3 − T2): what the chaser state took to reach the
robot and the answer to come back, without the time the facility held it
in between and without needing the two hosts' clocks to agree.

Version 1 (until the applied echo): the same header and CHASER_STATE; its
TARGET_STATE was 128 bytes, with bytes [60, 64) and [120, 124) reserved.
A receiver accepts only the version it speaks (a version-1 facility is
rejected at its first datagram, kind "version").

Status word bits (``Status``): 1 POSITION_CLAMPED (a pose outside the
facility workspace was clamped), 2 SPEED_CLAMPED, 4 ACCELERATION_CLAMPED,
8 TARGET_STALE (no valid target data within the timeout), 16 SAFETY_HOLD (arm
brought to rest / attitude held), 32 NON_FINITE_REPLACED (a non-finite pose
was replaced by the last good one), 64 DEADLINE_MISSED (the previous cycle
was late), 128 ABORTING. Bits 8-31 are undefined in version 1 and must be 0.

Rules both ends follow:

* The CRC is ``zlib.crc32`` (CRC-32/ISO-HDLC: reflected polynomial
  0x04C11DB7, initial value and final XOR 0xFFFFFFFF) of every byte before
  the CRC field, stored as a little-endian uint32.
* No NaN or infinity is ever sent: ``pack`` raises ``NonFiniteError``, and
  ``unpack`` rejects a datagram that carries one.
* Reserved fields and undefined flag bits are sent as 0 and a datagram with
  any of them set is rejected; trigger bytes are 0 or 1.
* When TARGET_STATE flag bit 0 is clear, the measured pose fields carry no
  meaning; they must still be finite (send p = 0, q = (1, 0, 0, 0)), and only
  a valid measured quaternion is checked for unit norm. When flag bit 1 is
  clear (nothing applied yet), the applied sequence and time are sent as 0.
* ``unpack`` checks, in this order: length >= header, magic, version, message
  type, declared size == fixed size of the type == datagram length, CRC,
  field sanity (finite floats, unit quaternion, 0/1 bytes, zero reserved
  fields). The first failure raises a ``WireError`` subclass whose ``kind``
  ("size", "magic", "version", "type", "crc", "non_finite", "field") a
  receiver counts. A datagram ``unpack`` accepts re-packs to the same bytes.
* Sequence numbers are per sender and modulo 2^32: compare them with
  ``sequence_delta``, advance them with ``next_sequence``.
* The send time is the sender's monotonic clock: differences between two of
  its datagrams are meaningful, its offset from another host's clock is not.

The table above is the one description of the layout; ``FIELDS`` holds the
same rows (tests compare the two) and ``pack``/``unpack`` take their struct
layout from ``FIELDS``.
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

MAGIC = 0x534F5253  # b"SROS" on the wire (little-endian)
VERSION = 2
HEADER_SIZE = 32
CHASER_STATE_SIZE = 152
TARGET_STATE_SIZE = 136
SEQUENCE_MODULUS = 2**32
#: |‖q‖ − 1| allowed for a quaternion on the wire.
QUATERNION_NORM_TOLERANCE = 1e-6


class MessageType(enum.IntEnum):
    """The message type in header bytes [6, 8)."""

    CHASER_STATE = 1
    TARGET_STATE = 2


class Status(enum.IntFlag):
    """The CHASER_STATE status word (bits 8-31 undefined, sent as 0)."""

    POSITION_CLAMPED = 1  # a pose outside the facility workspace was clamped
    SPEED_CLAMPED = 2
    ACCELERATION_CLAMPED = 4
    TARGET_STALE = 8  # no valid target data within the timeout
    SAFETY_HOLD = 16  # arm brought to rest / attitude held
    NON_FINITE_REPLACED = 32  # a non-finite pose was replaced by the last good one
    DEADLINE_MISSED = 64  # the previous cycle was late
    ABORTING = 128


_STATUS_MASK = 0
for _member in Status:
    _STATUS_MASK |= _member.value
_TARGET_FLAG_POSE_VALID = 1
_TARGET_FLAG_APPLIED_VALID = 2
_TARGET_FLAGS_MASK = _TARGET_FLAG_POSE_VALID | _TARGET_FLAG_APPLIED_VALID


# --------------------------------------------------------------------------
# Errors


class WireError(ValueError):
    """A message that cannot be packed or a datagram that is rejected."""

    kind = "wire"


class SizeError(WireError):
    """The datagram length or declared size is not the type's fixed size."""

    kind = "size"


class TruncatedError(SizeError):
    """The datagram is shorter than a header or than its type's fixed size."""

    kind = "size"


class MagicError(WireError):
    kind = "magic"


class VersionError(WireError):
    kind = "version"


class MessageTypeError(WireError):
    kind = "type"


class CrcError(WireError):
    kind = "crc"


class FieldError(WireError):
    """A field value that is not allowed (``field`` names it)."""

    kind = "field"

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


class NonFiniteError(FieldError):
    """A NaN or infinity in a float field (``field`` names the element)."""

    kind = "non_finite"


#: The ``kind`` of every rejection ``unpack`` can raise, in the order it
#: checks (floats are checked finite before any other field rule). Receivers
#: count by these names; the classes above are where they are defined.
_CHECKED_IN_ORDER = (
    SizeError,
    MagicError,
    VersionError,
    MessageTypeError,
    CrcError,
    NonFiniteError,
    FieldError,
)
REJECTION_KINDS = tuple(error.kind for error in _CHECKED_IN_ORDER)


# --------------------------------------------------------------------------
# Layout


class Field(NamedTuple):
    """One row of the layout: a struct format of one type, possibly repeated."""

    offset: int  # bytes from the start of the datagram
    format: str  # struct format without byte order: "I", "H", "B", "d", "3d", "4d"
    unit: str  # "-" for none
    name: str  # the message attribute it carries (header and reserved: wire names)
    meaning: str  # as in the module docstring's table


HEADER_FIELDS = (
    Field(0, "I", "-", "magic", 'magic 0x534F5253 (bytes b"SROS")'),
    Field(4, "H", "-", "version", "version = 2"),
    Field(6, "H", "-", "message_type", "message type: 1 = CHASER_STATE, 2 = TARGET_STATE"),
    Field(8, "I", "-", "sequence", "sequence number (sender's, +1 per datagram, wraps at 2^32)"),
    Field(12, "I", "bytes", "size", "total datagram size (must equal the fixed size of the type)"),
    Field(16, "d", "s", "sim_time", "simulation time"),
    Field(24, "d", "s", "send_time", "sender's monotonic send time"),
)

_CHASER_PAYLOAD = (
    Field(32, "3d", "m", "p_FS", "chaser (satellite CoM) position in the facility frame F, p_FS"),
    Field(56, "4d", "-", "quaternion_FS", "attitude quaternion of R_FS, (w, x, y, z), unit norm"),
    Field(88, "3d", "rad", "attitude_angles", "attitude 1-2-3 angles (roll, pitch, yaw) of R_FS"),
    Field(112, "3d", "rad/s", "w_FS_S", "angular velocity w_FS_S (in S)"),
    Field(136, "B", "-", "satellite_control", "satellite control (propulsion) trigger, 0/1"),
    Field(137, "B", "-", "robot", "robot trigger, 0/1"),
    Field(138, "H", "-", "reserved_138", "reserved, 0"),
    Field(140, "I", "-", "status", "status word (bit flags, Status)"),
    Field(144, "I", "-", "reserved_144", "reserved, 0"),
    Field(148, "I", "-", "crc", "CRC-32 (zlib.crc32) of bytes [0, 148)"),
)

_TARGET_PAYLOAD = (
    Field(32, "3d", "m", "p_FT", "target point p_FT in F"),
    Field(
        56,
        "I",
        "-",
        "flags",
        "flags: bit 0 = measured chaser pose valid, bit 1 = applied echo valid",
    ),
    Field(
        60,
        "I",
        "-",
        "applied_sequence",
        "newest chaser-state sequence the facility has applied (valid if bit 1)",
    ),
    Field(64, "3d", "m", "measured_p_FS", "measured chaser position p_FS (valid if flag)"),
    Field(
        88,
        "4d",
        "-",
        "measured_quaternion_FS",
        "measured chaser quaternion (w,x,y,z) (valid if flag)",
    ),
    Field(
        120,
        "d",
        "s",
        "applied_time",
        "facility's monotonic time that chaser state was applied (valid if bit 1)",
    ),
    Field(128, "I", "-", "reserved_128", "reserved, 0"),
    Field(132, "I", "-", "crc", "CRC-32 of bytes [0, 132)"),
)

#: The full layout of each message type, header rows first, in offset order.
FIELDS = MappingProxyType(
    {
        MessageType.CHASER_STATE: HEADER_FIELDS + _CHASER_PAYLOAD,
        MessageType.TARGET_STATE: HEADER_FIELDS + _TARGET_PAYLOAD,
    }
)
SIZES = MappingProxyType(
    {MessageType.CHASER_STATE: CHASER_STATE_SIZE, MessageType.TARGET_STATE: TARGET_STATE_SIZE}
)


class _Layout(NamedTuple):
    body: struct.Struct  # every field but the trailing CRC
    size: int
    crc_offset: int
    # (name, start, stop, is_array, is_float) into body.unpack()'s tuple.
    slots: tuple[tuple[str, int, int, bool, bool], ...]


def _count(fmt: str) -> int:
    return int(fmt[:-1]) if len(fmt) > 1 else 1


def _make_layout(fields: tuple[Field, ...], size: int) -> _Layout:
    """The struct for ``fields``, after checking that they tile [0, size)."""
    offset = 0
    slots = []
    index = 0
    for f in fields:
        if f.offset != offset:
            raise RuntimeError(f"wire layout: {f.name} at {f.offset}, expected {offset}")
        offset += struct.calcsize("<" + f.format)
        n = _count(f.format)
        slots.append((f.name, index, index + n, len(f.format) > 1, f.format[-1] == "d"))
        index += n
    crc = fields[-1]
    if offset != size or crc.name != "crc" or crc.format != "I" or crc.offset != size - 4:
        raise RuntimeError(f"wire layout ends at {offset}, expected {size} with a final CRC")
    body = struct.Struct("<" + "".join(f.format for f in fields[:-1]))
    return _Layout(body, size, crc.offset, tuple(slots[:-1]))


_LAYOUTS = MappingProxyType({t: _make_layout(FIELDS[t], SIZES[t]) for t in MessageType})
_HEADER = struct.Struct("<" + "".join(f.format for f in HEADER_FIELDS))
assert _HEADER.size == HEADER_SIZE
_CRC = struct.Struct("<I")


# --------------------------------------------------------------------------
# Messages


def _vector(value, n: int, name: str) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise FieldError(f"{name}: not a vector of {n} floats ({error})", name) from None
    if array.shape != (n,):
        raise FieldError(f"{name}: expected shape ({n},), got {array.shape}", name)
    array.flags.writeable = False
    return array


class _Message:
    """Shared equality: every field equal, arrays element-wise."""

    __slots__ = ()
    __hash__ = None  # the arrays are mutable types; messages are compared, not hashed

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        for name in self.__dataclass_fields__:
            a, b = getattr(self, name), getattr(other, name)
            if isinstance(a, np.ndarray):
                if not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True


@dataclass(frozen=True, eq=False)
class ChaserState(_Message):
    """What saros_drake sends: the chaser's pose in the facility frame F.

    Arrays are stored as read-only float64 copies of the given shape; values
    (finite, unit quaternion, ranges) are checked by ``pack``.
    """

    sequence: int  # [0, 2^32)
    sim_time: float  # s
    send_time: float  # s, sender's monotonic clock
    p_FS: np.ndarray  # (3,) m, satellite CoM in F
    quaternion_FS: np.ndarray  # (4,) (w, x, y, z) of R_FS, unit norm
    attitude_angles: np.ndarray  # (3,) rad, 1-2-3 (roll, pitch, yaw) of R_FS
    w_FS_S: np.ndarray  # (3,) rad/s, angular velocity of S in F, expressed in S
    satellite_control: bool  # propulsion trigger
    robot: bool  # robot trigger
    status: Status = Status(0)

    def __post_init__(self):
        for name, n in (("p_FS", 3), ("quaternion_FS", 4), ("attitude_angles", 3), ("w_FS_S", 3)):
            object.__setattr__(self, name, _vector(getattr(self, name), n, name))

    @property
    def message_type(self) -> MessageType:
        return MessageType.CHASER_STATE


@dataclass(frozen=True, eq=False)
class TargetState(_Message):
    """What the facility sends back: the target point and, if valid, the
    chaser pose it measured, both in the facility frame F."""

    sequence: int  # [0, 2^32)
    sim_time: float  # s
    send_time: float  # s, sender's monotonic clock
    p_FT: np.ndarray  # (3,) m, target point in F
    chaser_pose_valid: bool  # flags bit 0
    measured_p_FS: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) m
    measured_quaternion_FS: np.ndarray = field(  # (4,) (w, x, y, z)
        default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0])
    )
    #: The applied echo (flags bit 1): the newest chaser-state sequence the
    #: facility has applied, and when (s, the facility's clock, as
    #: ``send_time``); 0 and 0.0 while ``applied_valid`` is False.
    applied_valid: bool = False
    applied_sequence: int = 0
    applied_time: float = 0.0

    def __post_init__(self):
        for name, n in (("p_FT", 3), ("measured_p_FS", 3), ("measured_quaternion_FS", 4)):
            object.__setattr__(self, name, _vector(getattr(self, name), n, name))

    @property
    def message_type(self) -> MessageType:
        return MessageType.TARGET_STATE


def next_sequence(sequence: int) -> int:
    """The sequence number after ``sequence`` (wraps from 2^32 − 1 to 0)."""
    return (sequence + 1) % SEQUENCE_MODULUS


def sequence_delta(newer: int, older: int) -> int:
    """``newer − older`` modulo 2^32, in [−2^31, 2^31): 1 is the next datagram,
    > 1 means datagrams were lost, ≤ 0 a duplicate or out-of-order one."""
    return (newer - older + 2**31) % SEQUENCE_MODULUS - 2**31


# --------------------------------------------------------------------------
# Checks shared by pack and unpack


def _check_finite(name: str, values) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            element = f"{name}[{i}]" if len(values) > 1 else name
            raise NonFiniteError(f"{element} is {v!r}: only finite floats go on the wire", element)


def _check_unit(name: str, q) -> None:
    norm = math.sqrt(sum(x * x for x in q))
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        raise FieldError(
            f"{name}: norm {norm!r}, expected 1 within {QUATERNION_NORM_TOLERANCE}", name
        )


def _check_zero(name: str, value: int) -> None:
    if value != 0:
        raise FieldError(f"{name}: expected 0, got {value}", name)


def _check_bits(name: str, value: int, mask: int) -> None:
    if value & ~mask:
        raise FieldError(
            f"{name}: undefined bits 0x{value & ~mask:08X} set in 0x{value:08X}"
            f" (defined: 0x{mask:08X})",
            name,
        )


# --------------------------------------------------------------------------
# pack


def _uint32(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise FieldError(f"{name}: expected an integer, got {value!r}", name)
    value = int(value)
    if not 0 <= value < SEQUENCE_MODULUS:
        raise FieldError(f"{name}: {value} outside [0, 2^32)", name)
    return value


def _real(name: str, value) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise FieldError(f"{name}: expected a float, got {value!r}", name)
    value = float(value)
    _check_finite(name, (value,))
    return value


def _flag(name: str, value) -> int:
    if not isinstance(value, bool | np.bool_):
        raise FieldError(f"{name}: expected a bool, got {value!r}", name)
    return int(bool(value))


def _floats(name: str, array: np.ndarray) -> list[float]:
    values = array.tolist()
    _check_finite(name, values)
    return values


def _chaser_values(m: ChaserState) -> dict:
    q = _floats("quaternion_FS", m.quaternion_FS)
    _check_unit("quaternion_FS", q)
    status = _uint32("status", m.status)
    _check_bits("status", status, _STATUS_MASK)
    return {
        "p_FS": _floats("p_FS", m.p_FS),
        "quaternion_FS": q,
        "attitude_angles": _floats("attitude_angles", m.attitude_angles),
        "w_FS_S": _floats("w_FS_S", m.w_FS_S),
        "satellite_control": _flag("satellite_control", m.satellite_control),
        "robot": _flag("robot", m.robot),
        "reserved_138": 0,
        "status": status,
        "reserved_144": 0,
    }


def _target_values(m: TargetState) -> dict:
    valid = _flag("chaser_pose_valid", m.chaser_pose_valid)
    q = _floats("measured_quaternion_FS", m.measured_quaternion_FS)
    if valid:
        _check_unit("measured_quaternion_FS", q)
    applied = _flag("applied_valid", m.applied_valid)
    applied_sequence = _uint32("applied_sequence", m.applied_sequence)
    applied_time = _real("applied_time", m.applied_time)
    if not applied:
        _check_zero("applied_sequence", applied_sequence)
        _check_zero("applied_time", applied_time)
    return {
        "p_FT": _floats("p_FT", m.p_FT),
        "flags": (_TARGET_FLAG_POSE_VALID if valid else 0)
        | (_TARGET_FLAG_APPLIED_VALID if applied else 0),
        "applied_sequence": applied_sequence,
        "measured_p_FS": _floats("measured_p_FS", m.measured_p_FS),
        "measured_quaternion_FS": q,
        "applied_time": applied_time,
        "reserved_128": 0,
    }


_PAYLOAD_VALUES = {ChaserState: _chaser_values, TargetState: _target_values}


def pack(message: ChaserState | TargetState) -> bytes:
    """The datagram for ``message``, after checking every field.

    Raises ``NonFiniteError`` for a NaN or infinity (naming the element, e.g.
    ``p_FS[2]``) and ``FieldError`` for any other value that may not be sent
    (sequence outside [0, 2^32), quaternion norm off by more than 1e-6,
    non-bool trigger, undefined status bits).
    """
    payload_values = _PAYLOAD_VALUES.get(type(message))
    if payload_values is None:
        raise TypeError(f"pack: expected ChaserState or TargetState, got {type(message).__name__}")
    message_type = message.message_type
    layout = _LAYOUTS[message_type]
    values = {
        "magic": MAGIC,
        "version": VERSION,
        "message_type": int(message_type),
        "sequence": _uint32("sequence", message.sequence),
        "size": layout.size,
        "sim_time": _real("sim_time", message.sim_time),
        "send_time": _real("send_time", message.send_time),
        **payload_values(message),
    }
    flat = []
    for name, _, _, is_array, _ in layout.slots:
        if is_array:
            flat.extend(values[name])
        else:
            flat.append(values[name])
    body = layout.body.pack(*flat)
    return body + _CRC.pack(zlib.crc32(body))


def _offset(message_type: MessageType, name: str) -> int:
    return next(f.offset for f in FIELDS[message_type] if f.name == name)


_CHASER = MessageType.CHASER_STATE
_SEQUENCE_AT = _offset(_CHASER, "sequence")
_SEND_TIME_AT = _offset(_CHASER, "send_time")
_STATUS_AT = _offset(_CHASER, "status")
_CHASER_CRC_AT = _LAYOUTS[_CHASER].crc_offset
_UINT32 = struct.Struct("<I")
_FLOAT64 = struct.Struct("<d")


def stamp_chaser_state(datagram: bytearray, sequence: int, send_time: float, status: int) -> None:
    """Fills in, in place, what only the moment of sending knows about a
    packed CHASER_STATE: its sequence number and send time, and ``status``
    bits OR-ed into its status word (DEADLINE_MISSED when slots before it
    were not sent); then its CRC. ``datagram`` comes from :func:`pack`."""
    _UINT32.pack_into(datagram, _SEQUENCE_AT, sequence % SEQUENCE_MODULUS)
    _FLOAT64.pack_into(datagram, _SEND_TIME_AT, send_time)
    if status:
        (word,) = _UINT32.unpack_from(datagram, _STATUS_AT)
        _UINT32.pack_into(datagram, _STATUS_AT, word | (status & _STATUS_MASK))
    _CRC.pack_into(datagram, _CHASER_CRC_AT, zlib.crc32(memoryview(datagram)[:_CHASER_CRC_AT]))


# --------------------------------------------------------------------------
# unpack


def _decode(layout: _Layout, body) -> dict:
    """Field name -> value (a tuple for arrays), floats checked finite."""
    flat = layout.body.unpack(body)
    values = {}
    for name, start, stop, is_array, is_float in layout.slots:
        if is_array:
            value = flat[start:stop]
            _check_finite(name, value)
        else:
            value = flat[start]
            if is_float:
                _check_finite(name, (value,))
        values[name] = value
    return values


def _byte_flag(name: str, value: int) -> bool:
    if value not in (0, 1):
        raise FieldError(f"{name}: expected 0 or 1, got {value}", name)
    return bool(value)


def _chaser_from(v: dict) -> ChaserState:
    _check_unit("quaternion_FS", v["quaternion_FS"])
    satellite_control = _byte_flag("satellite_control", v["satellite_control"])
    robot = _byte_flag("robot", v["robot"])
    _check_zero("reserved_138", v["reserved_138"])
    _check_bits("status", v["status"], _STATUS_MASK)
    _check_zero("reserved_144", v["reserved_144"])
    return ChaserState(
        sequence=v["sequence"],
        sim_time=v["sim_time"],
        send_time=v["send_time"],
        p_FS=v["p_FS"],
        quaternion_FS=v["quaternion_FS"],
        attitude_angles=v["attitude_angles"],
        w_FS_S=v["w_FS_S"],
        satellite_control=satellite_control,
        robot=robot,
        status=Status(v["status"]),
    )


def _target_from(v: dict) -> TargetState:
    _check_bits("flags", v["flags"], _TARGET_FLAGS_MASK)
    valid = bool(v["flags"] & _TARGET_FLAG_POSE_VALID)
    applied = bool(v["flags"] & _TARGET_FLAG_APPLIED_VALID)
    if not applied:
        _check_zero("applied_sequence", v["applied_sequence"])
    if valid:
        _check_unit("measured_quaternion_FS", v["measured_quaternion_FS"])
    if not applied:
        _check_zero("applied_time", v["applied_time"])
    _check_zero("reserved_128", v["reserved_128"])
    return TargetState(
        sequence=v["sequence"],
        sim_time=v["sim_time"],
        send_time=v["send_time"],
        p_FT=v["p_FT"],
        chaser_pose_valid=valid,
        measured_p_FS=v["measured_p_FS"],
        measured_quaternion_FS=v["measured_quaternion_FS"],
        applied_valid=applied,
        applied_sequence=v["applied_sequence"],
        applied_time=v["applied_time"],
    )


_FROM_VALUES = {MessageType.CHASER_STATE: _chaser_from, MessageType.TARGET_STATE: _target_from}


def unpack(datagram: bytes | bytearray | memoryview) -> ChaserState | TargetState:
    """The message in ``datagram``, or a ``WireError`` subclass saying why not.

    Checks in order: length >= header (``TruncatedError``), magic
    (``MagicError``), version (``VersionError``), type (``MessageTypeError``),
    declared size and datagram length against the type's fixed size
    (``SizeError``, ``TruncatedError`` if short), CRC (``CrcError``), fields
    (``NonFiniteError``, ``FieldError``). Every error's ``kind`` is one of
    ``REJECTION_KINDS``.
    """
    n = len(datagram)
    if n < HEADER_SIZE:
        raise TruncatedError(f"datagram of {n} bytes is shorter than the {HEADER_SIZE}-byte header")
    magic, version, message_type, _, size, _, _ = _HEADER.unpack_from(datagram)
    if magic != MAGIC:
        raise MagicError(f"magic 0x{magic:08X}, expected 0x{MAGIC:08X}")
    if version != VERSION:
        raise VersionError(f"version {version}, expected {VERSION}")
    if message_type not in _FROM_VALUES:
        known = ", ".join(f"{t.value} = {t.name}" for t in MessageType)
        raise MessageTypeError(f"message type {message_type}, expected one of {known}")
    message_type = MessageType(message_type)
    layout = _LAYOUTS[message_type]
    if size != layout.size:
        raise SizeError(f"declared size {size} bytes, {message_type.name} is {layout.size} bytes")
    if n != layout.size:
        error = TruncatedError if n < layout.size else SizeError
        raise error(f"datagram of {n} bytes, {message_type.name} is {layout.size} bytes")
    data = memoryview(datagram)
    body = data[: layout.crc_offset]
    (crc,) = _CRC.unpack_from(data, layout.crc_offset)
    computed = zlib.crc32(body)
    if crc != computed:
        raise CrcError(f"CRC 0x{crc:08X} in the datagram, computed 0x{computed:08X}")
    return _FROM_VALUES[message_type](_decode(layout, body))
