"""Wire format version 2 (saros_drake.hil.wire): layout, round trips, rejections."""

import math
import re
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

from saros_drake.hil import (
    CHASER_STATE_SIZE,
    FIELDS,
    HEADER_SIZE,
    MAGIC,
    REJECTION_KINDS,
    TARGET_STATE_SIZE,
    VERSION,
    ChaserState,
    CrcError,
    FieldError,
    MagicError,
    MessageType,
    MessageTypeError,
    NonFiniteError,
    SizeError,
    Status,
    TargetState,
    TruncatedError,
    VersionError,
    WireError,
    next_sequence,
    pack,
    sequence_delta,
    unpack,
    wire,
)

CHASER, TARGET = MessageType.CHASER_STATE, MessageType.TARGET_STATE
SIZE = {CHASER: CHASER_STATE_SIZE, TARGET: TARGET_STATE_SIZE}

# The layout as the interface agreement states it, written out independently
# of FIELDS: (offset, struct format) of every field, header first.
SPEC = {
    CHASER: [
        (0, "I"), (4, "H"), (6, "H"), (8, "I"), (12, "I"), (16, "d"), (24, "d"),
        (32, "3d"), (56, "4d"), (88, "3d"), (112, "3d"), (136, "B"), (137, "B"),
        (138, "H"), (140, "I"), (144, "I"), (148, "I"),
    ],
    TARGET: [
        (0, "I"), (4, "H"), (6, "H"), (8, "I"), (12, "I"), (16, "d"), (24, "d"),
        (32, "3d"), (56, "I"), (60, "I"), (64, "3d"), (88, "4d"), (120, "d"), (128, "I"),
        (132, "I"),
    ],
}  # fmt: skip
TYPE_NAMES = {"B": "uint8", "H": "uint16", "I": "uint32", "d": "float64"}
FLOAT_ARRAYS = {
    CHASER: ["sim_time", "send_time", "p_FS", "quaternion_FS", "attitude_angles", "w_FS_S"],
    TARGET: [
        "sim_time",
        "send_time",
        "p_FT",
        "measured_p_FS",
        "measured_quaternion_FS",
        "applied_time",
    ],
}


def field_of(message_type, name):
    (found,) = [f for f in FIELDS[message_type] if f.name == name]
    return found


def with_crc(datagram) -> bytes:
    """``datagram`` with its CRC field recomputed (the last 4 bytes)."""
    body = bytes(datagram[:-4])
    return body + struct.pack("<I", zlib.crc32(body))


def put(datagram, offset, fmt, *values) -> bytes:
    """``datagram`` with ``values`` written at ``offset`` and the CRC fixed."""
    data = bytearray(datagram)
    struct.pack_into("<" + fmt, data, offset, *values)
    return with_crc(data)


def rejection(datagram) -> WireError:
    with pytest.raises(WireError) as info:
        unpack(datagram)
    assert info.value.kind in REJECTION_KINDS
    return info.value


def random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def random_float(rng, n):
    # Mantissas and exponents both vary: values from 1e-300 to 1e300, either sign.
    return rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-300, 300, n)


def random_chaser(rng) -> ChaserState:
    return ChaserState(
        sequence=int(rng.integers(0, 2**32)),
        sim_time=float(random_float(rng, 1)[0]),
        send_time=float(rng.uniform(0, 1e6)),
        p_FS=random_float(rng, 3),
        quaternion_FS=random_quaternion(rng),
        attitude_angles=rng.uniform(-math.pi, math.pi, 3),
        w_FS_S=random_float(rng, 3),
        satellite_control=bool(rng.integers(2)),
        robot=bool(rng.integers(2)),
        status=Status(int(rng.integers(0, 256))),
    )


def random_target(rng) -> TargetState:
    valid = bool(rng.integers(2))
    applied = bool(rng.integers(2))
    return TargetState(
        sequence=int(rng.integers(0, 2**32)),
        sim_time=float(random_float(rng, 1)[0]),
        send_time=float(rng.uniform(0, 1e6)),
        p_FT=random_float(rng, 3),
        chaser_pose_valid=valid,
        measured_p_FS=random_float(rng, 3) if valid else np.zeros(3),
        measured_quaternion_FS=random_quaternion(rng) if valid else [1.0, 0.0, 0.0, 0.0],
        applied_valid=applied,
        applied_sequence=int(rng.integers(0, 2**32)) if applied else 0,
        applied_time=float(rng.uniform(0, 1e6)) if applied else 0.0,
    )


def chaser_example() -> ChaserState:
    """Every field a distinct value, so a field at a wrong offset shows."""
    q = np.array([0.5, -0.5, 0.5, 0.5])
    return ChaserState(
        sequence=0x01020304,
        sim_time=12.5,
        send_time=98765.25,
        p_FS=[1.25, -2.5, 3.75],
        quaternion_FS=q,
        attitude_angles=[0.125, -0.25, 0.375],
        w_FS_S=[-0.0625, 0.03125, -0.015625],
        satellite_control=True,
        robot=False,
        status=Status.TARGET_STALE | Status.SPEED_CLAMPED | Status.ABORTING,
    )


def target_example() -> TargetState:
    return TargetState(
        sequence=0xA0B0C0D0,
        sim_time=7.75,
        send_time=4321.5,
        p_FT=[10.5, -20.25, 30.125],
        chaser_pose_valid=True,
        measured_p_FS=[-1.5, 2.25, -3.125],
        measured_quaternion_FS=[0.0, 0.6, 0.0, 0.8],
        applied_valid=True,
        applied_sequence=0x01020304,
        applied_time=4321.375,
    )


EXAMPLES = {CHASER: chaser_example, TARGET: target_example}


# --------------------------------------------------------------------------
# Layout


def test_constants():
    assert struct.pack("<I", MAGIC) == b"SROS"
    assert MAGIC == 0x534F5253
    assert VERSION == 2
    assert HEADER_SIZE == 32
    assert (CHASER_STATE_SIZE, TARGET_STATE_SIZE) == (152, 136)
    assert (int(CHASER), int(TARGET)) == (1, 2)
    assert [int(s) for s in Status] == [1, 2, 4, 8, 16, 32, 64, 128]
    assert [s.name for s in Status] == [
        "POSITION_CLAMPED",
        "SPEED_CLAMPED",
        "ACCELERATION_CLAMPED",
        "TARGET_STALE",
        "SAFETY_HOLD",
        "NON_FINITE_REPLACED",
        "DEADLINE_MISSED",
        "ABORTING",
    ]
    kinds = {
        SizeError: "size",
        TruncatedError: "size",
        MagicError: "magic",
        VersionError: "version",
        MessageTypeError: "type",
        CrcError: "crc",
        FieldError: "field",
        NonFiniteError: "non_finite",
    }
    for error, kind in kinds.items():
        assert issubclass(error, WireError) and issubclass(error, ValueError)
        assert error.kind == kind
    assert set(REJECTION_KINDS) == set(kinds.values())


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_fields_are_the_agreed_layout_and_tile_the_datagram(message_type):
    fields = FIELDS[message_type]
    assert [(f.offset, f.format) for f in fields] == SPEC[message_type]
    end = 0
    for f in fields:
        assert f.offset == end
        end += struct.calcsize("<" + f.format)
    assert end == SIZE[message_type]
    assert struct.calcsize("<" + "".join(f.format for f in fields)) == SIZE[message_type]
    header = fields[:7]
    assert header[-1].offset + 8 == HEADER_SIZE
    assert fields[-1].name == "crc" and fields[-1].offset == SIZE[message_type] - 4
    assert len({f.name for f in fields}) == len(fields)
    assert FIELDS[CHASER][:7] == FIELDS[TARGET][:7]


def test_docstring_tables_are_fields():
    doc = wire.__doc__
    row = re.compile(r"^\| (\d+) \| (\S+) \| (\S+) \| (.+) \|$")

    def table(after: str):
        start = doc.index(after)
        rows = []
        for line in doc[start:].splitlines()[1:]:
            match = row.match(line)
            if match:
                rows.append((int(match[1]), match[2], match[3], match[4]))
            elif rows:
                break
        return rows

    def documented(fields):
        out = []
        for f in fields:
            base = TYPE_NAMES[f.format[-1]]
            count = f.format[:-1]
            out.append((f.offset, f"{base}[{count}]" if count else base, f.unit, f.meaning))
        return out

    header = table("Header, 32 bytes")
    chaser = table(f"CHASER_STATE payload (type 1), total size {CHASER_STATE_SIZE} bytes")
    target = table(f"TARGET_STATE payload (type 2), total size {TARGET_STATE_SIZE} bytes")
    assert header == documented(FIELDS[CHASER][:7])
    assert chaser == documented(FIELDS[CHASER][7:])
    assert target == documented(FIELDS[TARGET][7:])
    # Every table row in the docstring is one of those (no stray, stale row).
    all_rows = [line for line in doc.splitlines() if row.match(line)]
    assert len(all_rows) == len(header) + len(chaser) + len(target) == 7 + 10 + 8


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_every_documented_field_is_at_its_offset(message_type):
    message = EXAMPLES[message_type]()
    datagram = pack(message)
    assert len(datagram) == SIZE[message_type]
    crc_offset = SIZE[message_type] - 4
    expected = {
        "magic": (MAGIC,),
        "version": (2,),
        "message_type": (int(message_type),),
        "size": (SIZE[message_type],),
        "crc": (zlib.crc32(datagram[:crc_offset]),),
    }
    if message_type is CHASER:
        expected.update(
            sequence=(0x01020304,),
            sim_time=(12.5,),
            send_time=(98765.25,),
            p_FS=(1.25, -2.5, 3.75),
            quaternion_FS=(0.5, -0.5, 0.5, 0.5),
            attitude_angles=(0.125, -0.25, 0.375),
            w_FS_S=(-0.0625, 0.03125, -0.015625),
            satellite_control=(1,),
            robot=(0,),
            reserved_138=(0,),
            status=(2 | 8 | 128,),
            reserved_144=(0,),
        )
    else:
        expected.update(
            sequence=(0xA0B0C0D0,),
            sim_time=(7.75,),
            send_time=(4321.5,),
            p_FT=(10.5, -20.25, 30.125),
            flags=(3,),
            applied_sequence=(0x01020304,),
            measured_p_FS=(-1.5, 2.25, -3.125),
            measured_quaternion_FS=(0.0, 0.6, 0.0, 0.8),
            applied_time=(4321.375,),
            reserved_128=(0,),
        )
    assert set(expected) == {f.name for f in FIELDS[message_type]}
    for f in FIELDS[message_type]:
        assert struct.unpack_from("<" + f.format, datagram, f.offset) == expected[f.name], f.name
    # The header, read with the layout written out by hand.
    assert datagram[:4] == b"SROS"
    assert datagram[4:6] == b"\x02\x00"
    assert datagram[6:8] == bytes([int(message_type), 0])
    assert int.from_bytes(datagram[12:16], "little") == SIZE[message_type]


def test_chaser_byte_flags_and_status_on_the_wire():
    message = chaser_example()
    for control, robot in [(False, False), (True, False), (False, True), (True, True)]:
        for status in [Status(0), Status.ABORTING, Status(255)]:
            datagram = pack(
                ChaserState(**{**vars(message), "satellite_control": control, "robot": robot,
                               "status": status})
            )  # fmt: skip
            assert datagram[136:138] == bytes([control, robot])
            assert struct.unpack_from("<I", datagram, 140) == (int(status),)


# --------------------------------------------------------------------------
# Round trips


def check_round_trip(message):
    datagram = pack(message)
    decoded = unpack(datagram)
    assert type(decoded) is type(message)
    assert decoded == message
    for name in message.__dataclass_fields__:
        a, b = getattr(message, name), getattr(decoded, name)
        if isinstance(a, np.ndarray):
            # Bit for bit, not merely close.
            assert a.tobytes() == b.tobytes(), name
        else:
            assert type(a) is type(b) and a == b, name
    assert pack(decoded) == datagram
    return decoded


def test_chaser_round_trip_random():
    rng = np.random.default_rng(20240611)
    for _ in range(1000):
        decoded = check_round_trip(random_chaser(rng))
        assert decoded.message_type is CHASER
        assert isinstance(decoded.status, Status)


def test_target_round_trip_random():
    rng = np.random.default_rng(20240612)
    valid = 0
    for _ in range(1000):
        decoded = check_round_trip(random_target(rng))
        assert decoded.message_type is TARGET
        valid += decoded.chaser_pose_valid
    assert 400 < valid < 600


def test_round_trip_extremes():
    message = chaser_example()
    tiny = 5e-324  # the smallest subnormal
    huge = float(np.finfo(np.float64).max)
    extreme = ChaserState(
        **{
            **vars(message),
            "sequence": 2**32 - 1,
            "sim_time": -0.0,
            "send_time": huge,
            "p_FS": [tiny, -tiny, -0.0],
            "w_FS_S": [huge, -huge, 0.0],
        }
    )
    decoded = check_round_trip(extreme)
    assert math.copysign(1.0, decoded.sim_time) == -1.0
    assert decoded.p_FS[0] == tiny and decoded.send_time == huge


def test_target_without_measurement_needs_no_unit_quaternion():
    message = TargetState(1, 2.0, 3.0, [1.0, 2.0, 3.0], False, [0.0] * 3, [0.0] * 4)
    datagram = pack(message)
    assert struct.unpack_from("<I", datagram, 56) == (0,)
    assert struct.unpack_from("<4d", datagram, 88) == (0.0, 0.0, 0.0, 0.0)
    assert unpack(datagram) == message
    defaults = TargetState(1, 2.0, 3.0, [1.0, 2.0, 3.0], False)
    assert defaults.measured_p_FS.tolist() == [0.0, 0.0, 0.0]
    assert defaults.measured_quaternion_FS.tolist() == [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(FieldError) as info:
        pack(TargetState(1, 2.0, 3.0, [1.0, 2.0, 3.0], True, [0.0] * 3, [0.0] * 4))
    assert info.value.field == "measured_quaternion_FS"
    with pytest.raises(FieldError) as info:
        unpack(put(datagram, 56, "I", 1))
    assert info.value.kind == "field" and info.value.field == "measured_quaternion_FS"


def test_sequence_wraps_at_2_32():
    message = chaser_example()
    last = ChaserState(**{**vars(message), "sequence": 2**32 - 1})
    assert struct.unpack_from("<I", pack(last), 8) == (0xFFFFFFFF,)
    following = ChaserState(**{**vars(message), "sequence": next_sequence(last.sequence)})
    assert following.sequence == 0
    assert struct.unpack_from("<I", pack(following), 8) == (0,)
    assert unpack(pack(following)).sequence == 0
    assert next_sequence(41) == 42
    assert sequence_delta(0, 2**32 - 1) == 1
    assert sequence_delta(3, 2**32 - 2) == 5
    assert sequence_delta(2**32 - 1, 0) == -1
    assert sequence_delta(7, 7) == 0
    assert sequence_delta(10, 4) == 6
    assert sequence_delta(4, 10) == -6


# --------------------------------------------------------------------------
# pack refuses what may not be sent


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_pack_refuses_non_finite_in_every_float(message_type, bad):
    message = EXAMPLES[message_type]()
    refused = 0
    for name in FLOAT_ARRAYS[message_type]:
        value = getattr(message, name)
        if isinstance(value, np.ndarray):
            elements = [(f"{name}[{i}]", i) for i in range(value.size)]
        else:
            elements = [(name, None)]
        for element, i in elements:
            if i is None:
                changed = bad
            else:
                changed = value.copy()
                changed[i] = bad
            with pytest.raises(NonFiniteError) as info:
                pack(type(message)(**{**vars(message), name: changed}))
            assert info.value.kind == "non_finite"
            assert info.value.field == element
            assert element in str(info.value) and repr(bad) in str(info.value)
            refused += 1
    assert refused == {CHASER: 15, TARGET: 13}[message_type]


def test_pack_refuses_a_quaternion_that_is_not_unit():
    message = chaser_example()
    for scale in [1 + 2e-6, 1 - 2e-6, 2.0, 0.0]:
        q = message.quaternion_FS * scale
        with pytest.raises(FieldError) as info:
            pack(ChaserState(**{**vars(message), "quaternion_FS": q}))
        assert info.value.kind == "field" and info.value.field == "quaternion_FS"
        assert repr(float(np.linalg.norm(q))) in str(info.value)
    for scale in [1 + 0.9e-6, 1 - 0.9e-6]:
        q = message.quaternion_FS * scale
        decoded = unpack(pack(ChaserState(**{**vars(message), "quaternion_FS": q})))
        assert decoded.quaternion_FS.tolist() == q.tolist()


@pytest.mark.parametrize("sequence", [-1, 2**32, 2**40, True, 1.0, "1", None])
def test_pack_refuses_a_sequence_out_of_range(sequence):
    for message in (chaser_example(), target_example()):
        with pytest.raises(FieldError) as info:
            pack(type(message)(**{**vars(message), "sequence": sequence}))
        assert info.value.kind == "field" and info.value.field == "sequence"
        assert repr(sequence) in str(info.value) or str(sequence) in str(info.value)


def test_pack_refuses_non_bool_triggers_and_undefined_status_bits():
    message = chaser_example()
    for name in ["satellite_control", "robot"]:
        for bad in [1, 0, 2, 1.0, "yes", None]:
            with pytest.raises(FieldError) as info:
                pack(ChaserState(**{**vars(message), name: bad}))
            assert info.value.field == name
        ok = pack(ChaserState(**{**vars(message), name: np.bool_(True)}))
        assert ok[FIELDS[CHASER][11 if name == "satellite_control" else 12].offset] == 1
    for bad in [256, 2**31, -1, 2**32]:
        with pytest.raises(FieldError) as info:
            pack(ChaserState(**{**vars(message), "status": bad}))
        assert info.value.field == "status"
    assert struct.unpack_from("<I", pack(ChaserState(**{**vars(message), "status": 5})), 140) == (
        5,
    )
    target = target_example()
    with pytest.raises(FieldError) as info:
        pack(TargetState(**{**vars(target), "chaser_pose_valid": 1}))
    assert info.value.field == "chaser_pose_valid"


def test_messages_have_fixed_shapes_and_are_read_only():
    message = chaser_example()
    for name, n in [("p_FS", 3), ("quaternion_FS", 4), ("attitude_angles", 3), ("w_FS_S", 3)]:
        for bad in [np.zeros(n - 1), np.zeros(n + 1), np.zeros((n, 1)), "abc"]:
            with pytest.raises(FieldError) as info:
                ChaserState(**{**vars(message), name: bad})
            assert info.value.field == name
        array = getattr(message, name)
        assert array.dtype == np.float64 and array.shape == (n,)
        with pytest.raises(ValueError):
            array[0] = 1.0
    source = np.array([1.0, 2.0, 3.0])
    copy = ChaserState(**{**vars(message), "p_FS": source})
    source[0] = 99.0
    assert copy.p_FS.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(TypeError):
        pack(b"not a message")


# --------------------------------------------------------------------------
# unpack rejects each kind


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_rejects_wrong_magic_version_and_type(message_type):
    good = pack(EXAMPLES[message_type]())
    for magic in [0, 0x53524F53, MAGIC ^ 1, 0xFFFFFFFF]:
        error = rejection(put(good, 0, "I", magic))
        assert isinstance(error, MagicError) and error.kind == "magic"
        assert f"0x{magic:08X}" in str(error) and "0x534F5253" in str(error)
    for version in [0, 1, 3, 256, 0xFFFF]:
        error = rejection(put(good, 4, "H", version))
        assert isinstance(error, VersionError) and error.kind == "version"
        assert f"version {version}" in str(error)
    for type_ in [0, 3, 0x0100, 0xFFFF]:
        error = rejection(put(good, 6, "H", type_))
        assert isinstance(error, MessageTypeError) and error.kind == "type"
        assert f"type {type_}" in str(error)
    # A CHASER_STATE header on a TARGET_STATE body (and back) is a size error.
    other = TARGET if message_type is CHASER else CHASER
    error = rejection(put(good, 6, "H", int(other)))
    assert isinstance(error, SizeError) and error.kind == "size"
    # Magic is checked before version, version before type.
    error = rejection(put(put(put(good, 0, "I", 0), 4, "H", 9), 6, "H", 9))
    assert error.kind == "magic"
    assert rejection(put(put(good, 4, "H", 9), 6, "H", 9)).kind == "version"


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_rejects_truncated_and_oversized(message_type):
    good = pack(EXAMPLES[message_type]())
    size = SIZE[message_type]
    for n in range(size):
        error = rejection(good[:n])
        assert isinstance(error, TruncatedError) and error.kind == "size"
        assert f"{n} bytes" in str(error)
    for extra in [b"\x00", good[-4:], bytes(100), good]:
        error = rejection(good + extra)
        assert type(error) is SizeError and error.kind == "size"
        assert f"{size + len(extra)} bytes" in str(error) and f"{size} bytes" in str(error)
    # A declared size that is not the type's, even with a correct CRC.
    for declared in [0, size - 1, size + 1, 2**32 - 1]:
        error = rejection(put(good, 12, "I", declared))
        assert type(error) is SizeError and f"declared size {declared}" in str(error)


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_rejects_a_bad_crc(message_type):
    good = pack(EXAMPLES[message_type]())
    size = SIZE[message_type]
    (crc,) = struct.unpack_from("<I", good, size - 4)
    for wrong in [0, crc ^ 1, crc ^ 0x80000000, (crc + 1) % 2**32]:
        data = bytearray(good)
        struct.pack_into("<I", data, size - 4, wrong)
        error = rejection(bytes(data))
        assert isinstance(error, CrcError) and error.kind == "crc"
        assert f"0x{wrong:08X}" in str(error) and f"0x{crc:08X}" in str(error)
    # The CRC covers the payload: swapping two payload bytes is caught.
    data = bytearray(good)
    data[38], data[39] = data[39], data[38]
    assert data != good and rejection(bytes(data)).kind == "crc"


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_every_single_bit_flip_is_rejected(message_type):
    good = pack(EXAMPLES[message_type]())
    size = SIZE[message_type]
    kinds = {}
    for byte in range(size):
        for bit in range(8):
            data = bytearray(good)
            data[byte] ^= 1 << bit
            error = rejection(bytes(data))
            if byte < 4:
                expected = "magic"
            elif byte < 6:
                expected = "version"
            elif byte < 8:
                expected = "type"
            elif 12 <= byte < 16:
                expected = "size"
            else:
                expected = "crc"
            assert error.kind == expected, (byte, bit)
            kinds[expected] = kinds.get(expected, 0) + 1
    assert sum(kinds.values()) == size * 8
    assert kinds == {
        "magic": 32,
        "version": 16,
        "type": 16,
        "size": 32,
        "crc": size * 8 - 96,
    }


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_unpack_rejects_non_finite_with_a_correct_crc(message_type):
    good = pack(EXAMPLES[message_type]())
    # NaN with a payload and a negative quiet NaN besides the usual ones.
    odd_nans = [struct.unpack("<d", struct.pack("<Q", bits))[0]
                for bits in (0x7FF0000000000001, 0xFFF8000000000000)]  # fmt: skip
    rejected = 0
    for name in FLOAT_ARRAYS[message_type]:
        f = field_of(message_type, name)
        count = int(f.format[:-1] or 1)
        for i in range(count):
            element = f"{name}[{i}]" if count > 1 else name
            for bad in [math.nan, math.inf, -math.inf, *odd_nans]:
                error = rejection(put(good, f.offset + 8 * i, "d", bad))
                assert isinstance(error, NonFiniteError) and error.kind == "non_finite"
                assert error.field == element and element in str(error)
                rejected += 1
    assert rejected == {CHASER: 15, TARGET: 13}[message_type] * 5


def test_unpack_rejects_bad_fields_with_a_correct_crc():
    chaser = pack(chaser_example())
    target = pack(target_example())
    cases = [
        (put(chaser, 56, "d", 0.6), "quaternion_FS"),  # norm of (0.6, -.5, .5, .5) ≠ 1
        (put(chaser, 56, "4d", 0.0, 0.0, 0.0, 0.0), "quaternion_FS"),
        (put(chaser, 136, "B", 2), "satellite_control"),
        (put(chaser, 137, "B", 0xFF), "robot"),
        (put(chaser, 138, "H", 1), "reserved_138"),
        (put(chaser, 140, "I", 0x100), "status"),
        (put(chaser, 140, "I", 0x80000000), "status"),
        (put(chaser, 144, "I", 7), "reserved_144"),
        (put(target, 56, "I", 4), "flags"),
        (put(target, 56, "I", 0x80000001), "flags"),
        (put(put(target, 56, "I", 1), 60, "I", 1), "applied_sequence"),
        (put(target, 88, "d", 1.0), "measured_quaternion_FS"),
        (put(put(target, 56, "I", 1), 60, "I", 0), "applied_time"),
        (put(target, 128, "I", 1), "reserved_128"),
    ]
    for datagram, name in cases:
        error = rejection(datagram)
        assert type(error) is FieldError and error.kind == "field"
        assert error.field == name and name in str(error)
    # Non-finite is checked before the quaternion norm.
    error = rejection(put(chaser, 64, "d", math.nan))
    assert error.kind == "non_finite" and error.field == "quaternion_FS[1]"
    # Bytes 0/1 and every defined status bit are accepted.
    decoded = unpack(put(put(chaser, 136, "BB", 0, 1), 140, "I", 0xFF))
    assert (decoded.satellite_control, decoded.robot, int(decoded.status)) == (False, True, 255)


# --------------------------------------------------------------------------
# Fuzzing


def test_random_byte_strings_are_all_rejected():
    rng = np.random.default_rng(7)
    lengths = rng.integers(0, 301, 100_000)
    blob = rng.bytes(int(lengths.sum()))
    kinds = dict.fromkeys(REJECTION_KINDS, 0)
    start = 0
    for n in lengths.tolist():
        datagram = blob[start : start + n]
        start += n
        try:
            unpack(datagram)
        except WireError as error:
            kinds[error.kind] += 1
        else:
            raise AssertionError(f"accepted random bytes {datagram.hex()}")
    assert sum(kinds.values()) == 100_000
    # Shorter than a header: 32 of the 301 lengths; the rest fail the magic.
    assert kinds["size"] == int(np.count_nonzero(lengths < HEADER_SIZE))
    assert kinds["magic"] == 100_000 - kinds["size"]


@pytest.mark.parametrize("message_type", [CHASER, TARGET])
def test_random_valid_headers_and_crcs_never_crash_and_accepted_ones_repack(message_type):
    """Random bytes behind a valid header, with a correct CRC: field checks only."""
    rng = np.random.default_rng(int(message_type))
    good = pack(EXAMPLES[message_type]())
    size = SIZE[message_type]
    kinds = dict.fromkeys(REJECTION_KINDS, 0)
    accepted = 0
    for trial in range(20_000):
        data = bytearray(good)
        if trial % 2:
            # A few random bytes changed anywhere after the header's size field.
            for position in rng.integers(16, size - 4, rng.integers(1, 4)).tolist():
                data[position] = int(rng.integers(256))
        else:
            data[16 : size - 4] = rng.bytes(size - 20)
        datagram = with_crc(data)
        try:
            decoded = unpack(datagram)
        except WireError as error:
            kinds[error.kind] += 1
        else:
            accepted += 1
            assert pack(decoded) == datagram
    assert accepted + sum(kinds.values()) == 20_000
    assert kinds["magic"] == kinds["version"] == kinds["type"] == kinds["size"] == 0
    assert kinds["crc"] == 0
    assert accepted > 1000 and kinds["field"] > 1000 and kinds["non_finite"] > 10


# --------------------------------------------------------------------------
# Packaging


def test_package_import_does_not_load_pydrake():
    code = (
        "import sys, saros_drake.hil;"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pydrake', 'matplotlib')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
