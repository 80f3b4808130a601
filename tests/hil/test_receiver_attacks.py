"""Who can steer the arm: the receiver's ``judge`` (a pure function) under
attack, datagram by datagram, with exact counts; and the signature of
``saros_drake.hil.auth``. No sockets, no clock."""

import resource
import time

import numpy as np
import pytest

from saros_drake.config import HilConfig
from saros_drake.hil.auth import (
    FRESHNESS,
    MIN_KEY_SIZE,
    SignatureError,
    Signer,
    load_key,
    sign,
    verify,
)
from saros_drake.hil.receiver import REJECTION_KINDS, REPLAY_WINDOW, LinkRules, ReceiverState, judge
from saros_drake.hil.wire import TargetState, pack

PEER = ("127.0.0.1", 25000)
HANDLE = np.array([1.8, 0.0, 1.5])
KEY = b"k" * MIN_KEY_SIZE
WALL = 1_800_000_000 * 10**6  # µs, "now" on the receiver's wall clock
PERIOD = 0.02  # s between the facility's target states (50 Hz)


def _rules(key=None, peer=PEER):
    return LinkRules.from_config(HilConfig(), peer, key)


def _state():
    return ReceiverState(p_FT=HANDLE.copy())


def _frame(sequence, p=HANDLE, send_time=None):
    send_time = sequence * PERIOD if send_time is None else send_time
    return pack(TargetState(sequence, 0.0, send_time, np.asarray(p, dtype=float), False))


def _feed(state, rules, datagrams, *, address=PEER, wall=WALL):
    """Judges each datagram as the receiver's update does; the counts."""
    accepted = 0
    rejected = dict.fromkeys(REJECTION_KINDS, 0)
    for datagram in datagrams:
        kind = judge(state, rules, datagram, address, 0.0, wall)
        if kind is None:
            accepted += 1
        else:
            rejected[kind] += 1
    return accepted, {k: v for k, v in rejected.items() if v}


def _genuine_stream(state, rules, count, start=0, sign_with=None):
    frames = [_frame(s) for s in range(start, start + count)]
    if sign_with is not None:
        frames = [sign_with(f) for f in frames]
    accepted, rejected = _feed(state, rules, frames)
    assert (accepted, rejected) == (count, {})
    return frames


def test_a_foreign_address_or_port_is_rejected_before_anything_is_read():
    state, rules = _state(), _rules()
    _genuine_stream(state, rules, 10)
    steer = [_frame(10 + i, p=[0.5, 0.5, 0.5]) for i in range(5000)]
    for address in (("127.0.0.1", 25001), ("10.0.0.9", 25000)):
        assert _feed(state, rules, steer, address=address) == (0, {"foreign": 5000})
    np.testing.assert_array_equal(state.p_FT, HANDLE)
    # Any port of the host only when asked for.
    any_port = _rules(peer=("127.0.0.1", None))
    assert _feed(_state(), any_port, steer[:1], address=("127.0.0.1", 25001)) == (1, {})


def test_a_far_ahead_frame_costs_o1_and_never_moves_the_window():
    state, rules = _state(), _rules()
    _genuine_stream(state, rules, 100)
    # 10,000 well-formed frames from the peer's own address, each 10^9 (or
    # 2^31 - 1) ahead, never two consecutive numbers, interleaved with the
    # facility's own stream, which goes on being accepted.
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    took = []
    counts = {"accepted": 0, "sequence_jump": 0}
    for i in range(10_000):
        ahead = 10**9 + 2 * i if i % 2 else 2**31 - 1 - 2 * i
        far = _frame((state.newest + ahead) % 2**32, send_time=state.send_time + 1e-4)
        # The thread's CPU time: the work of judging, not a preemption of a
        # busy host in the middle of it.
        start = time.thread_time()
        kind = judge(state, rules, far, PEER, 0.0, WALL)
        took.append(time.thread_time() - start)
        counts[kind or "accepted"] += 1
        assert state.seen.bit_length() <= REPLAY_WINDOW
        if i % 10 == 9:  # the facility's next state
            assert judge(state, rules, _frame(state.newest + 1), PEER, 0.0, WALL) is None
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss) / 1024
    p99, slowest = np.percentile(took, 99), max(took)
    slow = sum(t > 5e-3 for t in took)
    print(
        f"\nfar-ahead frames judged in p99 {p99 * 1e6:.0f} µs, slowest {slowest * 1e6:.0f} µs "
        f"({slow} over 5 ms), max RSS +{grown:.1f} MB"
    )
    assert counts == {"accepted": 0, "sequence_jump": 10_000}
    assert state.newest == 99 + 1000 and state.lost == 0 and state.resynchronized == 0
    # O(1): each frame as cheap as any other (the bug cost 173 ms and 267 MB
    # for one). A few of 10,000 may still be slow by what CPU time does not
    # leave out (this VM stealing its core, for up to 1.5 s): they are
    # counted, not the slowest one's time judged.
    assert p99 < 5e-4 and slow <= 10 and grown < 20


def test_a_restarted_facility_is_followed_after_three_consecutive_frames():
    state, rules = _state(), _rules()
    _genuine_stream(state, rules, 5000)
    lost = state.lost
    # It starts again from 0, its clock going on; the target has moved on.
    moved = HANDLE + [0.0, 0.2, 0.0]
    restart = [_frame(s, p=moved, send_time=200.0 + s * PERIOD) for s in range(4)]
    assert _feed(state, rules, restart[:2]) == (0, {"sequence_jump": 2})
    np.testing.assert_array_equal(state.p_FT, HANDLE)
    assert _feed(state, rules, restart[2:]) == (2, {})
    assert state.newest == 3 and state.resynchronized == 1 and state.lost == lost
    np.testing.assert_array_equal(state.p_FT, moved)
    # Its first two, replayed, are duplicates now.
    assert _feed(state, rules, restart[:2]) == (0, {"duplicate": 2})


def test_a_jump_needs_consistent_frames_not_just_consecutive_numbers():
    state, rules = _state(), _rules()
    _genuine_stream(state, rules, 10)
    far = 10**6
    jumps = [
        _frame(far, send_time=1.0),
        _frame(far + 1, send_time=0.9),  # its send time goes back
        _frame(far + 2, p=HANDLE + [1.0, 0, 0], send_time=1.1),  # 1 m in 0.2 s
        _frame(far + 3, send_time=1.2),
    ]
    assert _feed(state, rules, jumps) == (0, {"sequence_jump": 4})
    assert state.newest == 9


def test_an_absurd_or_impossible_target_is_never_acted_on():
    state, rules = _state(), _rules()
    _genuine_stream(state, rules, 10)
    absurd = [_frame(10 + i, p=p) for i, p in enumerate(([1e30, 0, 0], [0, 0, -5.5], [6, 0, 0]))]
    assert _feed(state, rules, absurd) == (0, {"outside_workspace": 3})
    # 2 m/s is the target robot's limit: 5 cm in one 20 ms period is not.
    assert _feed(state, rules, [_frame(10, p=HANDLE + [0, 0.05, 0])]) == (0, {"too_fast": 1})
    assert _feed(state, rules, [_frame(10, p=HANDLE + [0, 0.03, 0])]) == (1, {})
    assert state.accepted == 11


def test_wrong_key_and_replays_are_never_accepted():
    rules = _rules(KEY)
    state = _state()
    signer = Signer(KEY, clock=lambda: WALL)
    genuine = _genuine_stream(state, rules, 100, sign_with=signer)
    # 10,000 frames signed with another key: rejected before any field is read.
    forger = Signer(b"x" * MIN_KEY_SIZE, clock=lambda: WALL + 10**6)
    forged = [forger(_frame(100 + i, p=[0.5, 0.5, 0.5])) for i in range(10_000)]
    assert _feed(state, rules, forged) == (0, {"signature": 10_000})
    # Unsigned frames too.
    assert _feed(state, rules, [_frame(100)] * 10) == (0, {"signature": 10})
    # 10,000 replays of genuine frames: the newest 64 are duplicates, older
    # ones cannot pass for a restart (their timestamps are old).
    replays = [genuine[i % 100] for i in range(10_000)]
    accepted, rejected = _feed(state, rules, replays)
    assert accepted == 0 and sum(rejected.values()) == 10_000
    assert set(rejected) == {"duplicate", "replayed"}
    # ... and in a later run (a fresh receiver, a minute on): not fresh.
    later = _state()
    assert _feed(later, rules, genuine[:10], wall=WALL + int((FRESHNESS + 1) * 1e6)) == (
        0,
        {"replayed": 10},
    )
    # The facility's own next frame is still accepted.
    assert _feed(state, rules, [signer(_frame(100))]) == (1, {})


def test_signature_covers_every_byte_and_the_timestamp():
    datagram = _frame(7)
    signed = sign(KEY, datagram, 123)
    body, stamp = verify(KEY, signed)
    assert bytes(body) == datagram and stamp == 123
    for index in range(len(signed)):
        tampered = bytearray(signed)
        tampered[index] ^= 0x01
        with pytest.raises(SignatureError):
            verify(KEY, bytes(tampered))
    with pytest.raises(SignatureError):
        verify(KEY, b"short")


def test_signer_timestamps_strictly_increase():
    signer = Signer(KEY, clock=lambda: 5)
    stamps = [verify(KEY, signer(_frame(s)))[1] for s in range(3)]
    assert stamps == [5, 6, 7]


def test_load_key(tmp_path):
    path = tmp_path / "key"
    path.write_text("a" * 64 + "\n")
    assert load_key(path) == b"a" * 64
    path.write_text("short\n")
    with pytest.raises(ValueError, match="at least 32"):
        load_key(path)
    with pytest.raises(ValueError, match="cannot read"):
        load_key(tmp_path / "missing")
