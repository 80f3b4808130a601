"""The link record (saros_drake.hil.record): what it keeps and what it
costs per datagram. Loopback sockets only, bounded in count and time
(``saros replay``'s bad input: test_bad_input.py; a replay of a real run:
test_hil_loopback.py)."""

import math
import socket
import sys
import time

import numpy as np
import pytest

from saros_drake.hil.record import MAX_READ, OUT_SLOT, LinkRecord, RecordedLink
from saros_drake.hil.sockets import UdpReceiver, UdpSender, bind_udp
from saros_drake.hil.wire import ChaserState, TargetState, pack


def _chaser(sequence: int) -> bytes:
    return pack(
        ChaserState(
            sequence=sequence,
            sim_time=sequence / 250.0,
            send_time=time.monotonic(),
            p_FS=[0.1 * sequence, 0.0, 1.0],
            quaternion_FS=[1.0, 0.0, 0.0, 0.0],
            attitude_angles=[0.0, 0.0, 0.0],
            w_FS_S=[0.0, 0.0, 0.0],
            satellite_control=True,
            robot=False,
        )
    )


def _target(sequence: int) -> bytes:
    return pack(TargetState(sequence, 0.0, time.monotonic(), np.array([1.8, 0.0, 1.5]), False))


def _wait_readable(sock, timeout=1.0):
    import select

    select.select([sock], [], [], timeout)


@pytest.fixture
def pair():
    """A sender and a receiver on loopback, both recording, RSI style (the
    receiver drains the socket the sender sends from), and the peer."""
    record = LinkRecord(cycles=100, inbound=64)
    peer = bind_udp(("127.0.0.1", 0))
    sender = UdpSender(peer.getsockname(), record=record)
    receiver = UdpReceiver(sock=sender.socket, record=record)
    yield record, sender, receiver, peer
    sender.close()
    peer.close()


def test_every_datagram_in_and_out_is_kept_with_its_times(pair, tmp_path):
    record, sender, receiver, peer = pair
    before = time.monotonic()
    for sequence in range(5):
        assert sender.send(_chaser(sequence))
    after = time.monotonic()
    foreign = bind_udp(("127.0.0.1", 0))
    try:
        for sequence in range(3):
            peer.sendto(_target(sequence), sender.socket.getsockname())
        foreign.sendto(b"not a datagram", sender.socket.getsockname())
        peer.sendto(bytes(3000), sender.socket.getsockname())  # longer than a read
        _wait_readable(sender.socket)
        time.sleep(0.05)
        wall, batch = receiver.drain(0.012)
    finally:
        foreign_address = foreign.getsockname()
        foreign.close()
    assert len(batch) == 5 and abs(wall / 1e6 - time.time()) < 5.0
    for data, _, clock, index in batch:
        assert isinstance(data, memoryview)  # read straight into the record
        assert before <= clock <= time.monotonic() and index >= 0
        receiver.judged(index, 3, math.nan if index else 0.0217)
    # Out: under the sequence numbers, with the sender's clock after sendto.
    assert record.n_out == 5
    for s in range(5):
        assert bytes(record.out_data[s * OUT_SLOT : s * OUT_SLOT + 152]) == _chaser_bytes(record, s)
        assert before <= record.sent_at(s) <= after
    assert math.isnan(record.sent_at(5)) and math.isnan(record.sent_at(-1))
    path = record.save(tmp_path / "link_record.npz", config_yaml="x: 1", peer_port=-1)
    back = RecordedLink.load(path)
    assert back.meta("config_yaml") == "x: 1" and back.meta("peer_port") == -1
    assert [back.inbound(i) for i in range(3)] == [bytes(d) for d, *_ in batch[:3]]
    assert back.inbound(3) == b"not a datagram"
    assert len(back.inbound(4)) == MAX_READ  # truncated by the read, rejected by its size
    assert back.address(0) == peer.getsockname() and back.address(3) == foreign_address
    np.testing.assert_array_equal(back["in_sim"], [0.012] * 5)
    np.testing.assert_array_equal(back["in_wall"], [wall] * 5)
    np.testing.assert_array_equal(back["in_verdict"], [3] * 5)
    assert back["in_round_trip"][0] == 0.0217 and np.isnan(back["in_round_trip"][1:]).all()
    np.testing.assert_array_equal(back["out_sim"], np.arange(5) / 250.0)
    assert [back.outbound(i) for i in range(5)] == [_chaser_bytes(record, s) for s in range(5)]
    assert back.sent_at(2) == record.sent_at(2)
    assert back.unrecorded == (0, 0)


def _chaser_bytes(record, s):
    return record.out_data[s * OUT_SLOT : s * OUT_SLOT + int(record.out_size[s])].tobytes()


def test_a_full_record_still_receives_and_says_it_is_incomplete(pair):
    record, sender, receiver, peer = pair
    for sequence in range(100):  # the inbound capacity is 64
        peer.sendto(_target(sequence), sender.socket.getsockname())
    _wait_readable(sender.socket)
    time.sleep(0.05)
    _, batch = receiver.drain(0.0)
    assert len(batch) == 100
    assert record.n_in == 64 and record.in_unrecorded == 36
    assert [index for *_, index in batch[64:]] == [-1] * 36
    assert bytes(batch[99][0]) == _target_bytes_sequence(batch[99][0], 99)
    assert record.arrays()["unrecorded"].tolist() == [0, 36]


def _target_bytes_sequence(data, sequence):
    assert int.from_bytes(bytes(data)[8:12], "little") == sequence
    return bytes(data)


def test_recording_costs_about_a_microsecond_and_keeps_no_objects():
    """The record's own work per datagram (the socket read aside): a copy
    into a preallocated slot and a few scalars; no object outlives a call."""
    n = 20_000
    record = LinkRecord(cycles=n, inbound=n)
    datagram = _chaser(7)
    address = ("127.0.0.1", 40000)
    record.consumed(0, address, 1.0, 0.0, 1)  # the host table's first entry
    blocks = sys.getallocatedblocks()
    start = time.perf_counter()
    for i in range(n):
        record.sent(datagram, 1.0, True)
        record.consumed(i, address, 1.0, 0.004, 5)
        record.judged(i, 0, 0.02)
    per_datagram = (time.perf_counter() - start) / n
    grown = sys.getallocatedblocks() - blocks
    print(f"\nrecord: {per_datagram * 1e6:.2f} µs per datagram out + in, {grown} blocks kept")
    assert grown < 50  # nothing per datagram (a few are the interpreter's own)
    assert per_datagram < 20e-6  # measured ~1-2 µs; bounded loosely for a busy machine
    assert record.n_out == n and record.out_unrecorded == 0


def test_recvfrom_into_the_record_costs_no_more_than_recvfrom():
    """A read into the record against a plain read of the same datagrams."""
    n = 2_000
    sink = bind_udp(("127.0.0.1", 0))
    source = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    record = LinkRecord(cycles=n, inbound=2 * n)
    datagram = _target(1)
    times = {}
    try:
        for label in ("recvfrom", "record"):
            for _ in range(n):
                source.sendto(datagram, sink.getsockname())
            _wait_readable(sink)
            time.sleep(0.05)
            start = time.perf_counter()
            for _ in range(n):
                if label == "recvfrom":
                    sink.recvfrom(MAX_READ)
                else:
                    _, address, index = record.read_into(sink)
                    record.consumed(index, address, 0.0, 0.0, 0)
            times[label] = (time.perf_counter() - start) / n
    finally:
        sink.close()
        source.close()
    print(
        f"\nread: recvfrom {times['recvfrom'] * 1e6:.2f} µs, into the record "
        f"{times['record'] * 1e6:.2f} µs per datagram"
    )
    assert record.n_in == n
    assert times["record"] < times["recvfrom"] + 20e-6
