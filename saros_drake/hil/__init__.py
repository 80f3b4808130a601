"""Hardware in the loop: saros_drake against DLR's EPOS 2.0 facility.

``saros_drake.hil.wire`` is the wire format (version 2) of the UDP datagrams
exchanged with the facility; its module docstring is the one description of
the layout. This package import stays light (standard library and numpy, no
pydrake), so that tools outside the simulator can decode datagrams.
"""

from saros_drake.hil.wire import (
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
)

__all__ = [
    "CHASER_STATE_SIZE",
    "FIELDS",
    "HEADER_SIZE",
    "MAGIC",
    "REJECTION_KINDS",
    "TARGET_STATE_SIZE",
    "VERSION",
    "ChaserState",
    "CrcError",
    "FieldError",
    "MagicError",
    "MessageType",
    "MessageTypeError",
    "NonFiniteError",
    "SizeError",
    "Status",
    "TargetState",
    "TruncatedError",
    "VersionError",
    "WireError",
    "next_sequence",
    "pack",
    "sequence_delta",
    "unpack",
]
