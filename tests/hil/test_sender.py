"""The sender process (saros_drake.hil.sender) and the send-time stamp
(wire.stamp_chaser_state): what goes on the wire, numbered and flagged by
the sender, what is dropped, and what the record and the counts say.
Loopback only, a handful of datagrams; no wall-clock thresholds (the
deadlines are far apart, the period 1 s: a busy machine changes nothing
that is asserted; the timing itself is saros bench hil's)."""

import dataclasses
import select
import socket
import time

import numpy as np
import pytest

from saros_drake.config import ConfigError
from saros_drake.hil.auth import TRAILER_SIZE, Signer, verify
from saros_drake.hil.record import LinkRecord
from saros_drake.hil.sender import ProcessSender
from saros_drake.hil.sockets import UdpSender, bind_udp
from saros_drake.hil.wire import ChaserState, Status, pack, stamp_chaser_state, unpack

KEY = bytes(range(32))


def _chaser(cycle: int, status: int = 0) -> ChaserState:
    return ChaserState(
        sequence=0,
        sim_time=cycle / 250.0,
        send_time=0.0,
        p_FS=[0.1 * cycle, 0.0, 1.0],
        quaternion_FS=[1.0, 0.0, 0.0, 0.0],
        attitude_angles=[0.0, 0.0, 0.0],
        w_FS_S=[0.0, 0.0, 0.0],
        satellite_control=True,
        robot=False,
        status=Status(status),
    )


def test_the_stamp_is_what_pack_makes_of_those_fields():
    message = _chaser(3, Status.SPEED_CLAMPED)
    datagram = bytearray(pack(message))
    stamp_chaser_state(datagram, 2**32 + 7, 12.25, Status.DEADLINE_MISSED)
    expected = dataclasses.replace(
        message, sequence=7, send_time=12.25, status=Status.SPEED_CLAMPED | Status.DEADLINE_MISSED
    )
    assert bytes(datagram) == pack(expected)  # the CRC too: unpack accepts it
    assert unpack(bytes(datagram)).status == expected.status
    plain = bytearray(pack(message))
    stamp_chaser_state(plain, 1, 1.0, 0)
    assert unpack(bytes(plain)).status == Status.SPEED_CLAMPED


@pytest.fixture(params=[None, KEY], ids=["unsigned", "signed"])
def link(request):
    """A ProcessSender on loopback to a sink, recording; period 1 s."""
    sink = bind_udp(("127.0.0.1", 0))
    record = LinkRecord(cycles=16)
    key = request.param
    udp = UdpSender(sink.getsockname(), record=record, signer=Signer(key) if key else None)
    sender = ProcessSender(udp, key=key, period=1.0, priority=0)
    yield sender, sink, record, key
    sender.close()
    sink.close()


def _received(sink, count, key):
    messages = []
    while len(messages) < count:
        ready, _, _ = select.select([sink], [], [], 10.0)
        assert ready, f"{len(messages)} of {count} datagrams arrived"
        data = sink.recv(4096)
        if key is not None:
            data, _ = verify(key, data)
        messages.append(unpack(bytes(data)))
    return messages


def test_the_sender_numbers_stamps_and_flags_what_it_sends(link):
    sender, sink, record, key = link
    assert "SCHED_FIFO" not in sender.start()  # not asked for (priority 0)
    now = time.monotonic()
    # Cycles 0, 1 and 3 (the loop skipped 2), each at its own deadline, 0.4
    # s apart: a child woken up to that late still finds one due at a time
    # (two due at once, the older is superseded and dropped).
    for cycle, offset in ((0, 0.4), (1, 0.8), (3, 1.2)):
        sender.plan(cycle, now + offset)
        sender.send(pack(_chaser(cycle)))
    messages = _received(sink, 3, key)
    assert sender.wait_reports(time.monotonic() + 10.0)
    # Numbered by the sender, +1 per datagram on the wire; the one after
    # the skipped slot says so.
    assert [m.sequence for m in messages] == [0, 1, 2]
    assert [m.sim_time for m in messages] == [0.0, 1 / 250, 3 / 250]
    assert [bool(m.status & Status.DEADLINE_MISSED) for m in messages] == [False, False, True]
    # Each went out at (not before) its deadline; the send time it carries
    # is the one recorded, and the sent cycles are reported with it.
    assert all(
        m.send_time >= now + offset for m, offset in zip(messages, (0.4, 0.8, 1.2), strict=True)
    )
    assert record.n_out == 3
    assert list(record.out_time[:3]) == [m.send_time for m in messages]
    assert [cycle for cycle, _ in sender.take_sent()] == [0, 1, 3]
    assert sender.counters.sent == 3 and not sender.counters.errors
    size = 152 + (TRAILER_SIZE if key else 0)
    assert list(record.out_size[:3]) == [size] * 3
    assert sender.next_sequence == 3 and sender.dropped == 0


def test_a_datagram_handed_over_too_late_or_superseded_is_dropped(link):
    sender, sink, record, key = link
    sender.start()
    now = time.monotonic()
    sender.plan(0, now - 5.0)  # five periods late: dropped
    sender.send(pack(_chaser(0)))
    sender.plan(1, now - 0.6)  # due, but a newer one is due as well: dropped
    sender.send(pack(_chaser(1)))
    sender.plan(2, now - 0.5)  # the newest due: sent at once, late
    sender.send(pack(_chaser(2)))
    (message,) = _received(sink, 1, key)
    assert sender.wait_reports(time.monotonic() + 10.0)
    assert message.sequence == 0 and message.sim_time == 2 / 250
    assert message.status & Status.DEADLINE_MISSED
    assert sender.dropped == 2 and sender.counters.sent == 1 and record.n_out == 1
    assert [cycle for cycle, _ in sender.take_sent()] == [2]


def test_the_last_word_goes_at_once_and_supersedes_what_waits(link):
    sender, sink, record, key = link
    sender.start()
    now = time.monotonic()
    sender.plan(0, now + 30.0)  # far ahead: never sent
    sender.send(pack(_chaser(0)))
    sender.plan_final()
    sender.send(pack(_chaser(0, Status.ABORTING)))
    (message,) = _received(sink, 1, key)
    assert sender.wait_reports(time.monotonic() + 10.0)
    assert message.status == Status.ABORTING  # no DEADLINE_MISSED on the last word
    assert sender.final_sent and sender.dropped == 0 and sender.take_sent() == []
    assert sender.reported == sender.handed == 2  # the one superseded is reported on


def test_a_refused_send_is_counted_and_recorded_as_refused():
    record = LinkRecord(cycles=4)
    # A broadcast address without SO_BROADCAST: the OS refuses every send.
    udp = UdpSender(("255.255.255.255", 9), record=record)
    sender = ProcessSender(udp, key=None, period=1.0, priority=0)
    try:
        sender.start()
        now = time.monotonic()
        for cycle in range(3):
            sender.plan(cycle, now + 0.4 * (cycle + 1))
            sender.send(pack(_chaser(cycle)))
        assert sender.wait_reports(time.monotonic() + 10.0)
    finally:
        sender.close()
    assert sender.counters.sent == 0 and sender.counters.errors == {"EACCES": 3}
    # Recorded as tried, numbered, and refused: no round trip can start there.
    assert record.n_out == 3 and not record.out_ok[:3].any()
    assert all(np.isnan(record.sent_at(s)) for s in range(3))


def test_closing_the_link_ends_the_process():
    sink = bind_udp(("127.0.0.1", 0))
    sender = ProcessSender(UdpSender(sink.getsockname()), key=None, period=1.0, priority=0)
    sender.start()
    process = sender._process
    sender.close()
    assert process.poll() is not None
    with pytest.raises(OSError):
        sender.socket.send(b"")
    sink.close()


@pytest.mark.parametrize(
    ("name", "value"),
    [("sender", "thread"), ("compute_ahead", -1), ("compute_ahead", 5), ("compute_ahead", True)],
)
def test_bad_sender_settings_are_named(name, value):
    from saros_drake.scenarios import resolve_scenario

    config = resolve_scenario("test6")
    setattr(config.hil, name, value)
    with pytest.raises(ConfigError, match=f"hil.{name}"):
        resolve_scenario(config)


def test_the_loopback_socket_is_shared_with_the_receiver():
    # RSI style: the receiver drains the socket the sender process sends
    # from, so the answer to a chaser state comes back to it.
    echo = bind_udp(("127.0.0.1", 0))
    udp = UdpSender(echo.getsockname())
    sender = ProcessSender(udp, key=None, period=1.0, priority=0)
    try:
        sender.start()
        sender.plan(0, time.monotonic() + 0.01)
        sender.send(pack(_chaser(0)))
        select.select([echo], [], [], 10.0)
        data, address = echo.recvfrom(4096)
        assert address == udp.socket.getsockname()
        echo.sendto(b"answer", address)
        udp.socket.setblocking(True)
        udp.socket.settimeout(10.0)
        assert udp.socket.recv(64) == b"answer"
    finally:
        sender.close()
        echo.close()
    assert isinstance(udp.socket, socket.socket)
