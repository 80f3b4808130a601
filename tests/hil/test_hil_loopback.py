"""`saros hil` in real time against `saros epos-mock` on 127.0.0.1: real
sockets, real processes, every loop bounded in count and time."""

import csv
import math
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from saros_drake.hil.diagram import HilLink
from saros_drake.hil.publisher import LinkFlags
from saros_drake.hil.run import run_hil
from saros_drake.hil.sockets import UdpReceiver, UdpSender, free_udp_port
from saros_drake.scenarios import resolve_scenario


class Mock:
    """`python -m saros_drake.hil.epos_mock` as a subprocess, replying to a
    link whose receiving socket is bound before the emulator starts (no
    port races)."""

    def __init__(self, tmp_path, *extra):
        self.link = HilLink(sender=None, receiver=UdpReceiver(("127.0.0.1", 0)), flags=LinkFlags())
        self.reply_port = self.link.receiver.address[1]
        self.log = tmp_path / f"epos_mock_{self.reply_port}.csv"
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "saros_drake.hil.epos_mock",
                "--listen",
                "127.0.0.1:0",
                "--reply",
                f"127.0.0.1:{self.reply_port}",
                "--log",
                str(self.log),
                *extra,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        # It says where it listens once it is bound.
        line = self.process.stderr.readline()
        match = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
        assert match, line + self.process.stderr.read()
        self.port = int(match.group(1))
        self.link.sender = UdpSender(("127.0.0.1", self.port))

    @property
    def epos(self) -> str:
        return f"127.0.0.1:{self.port}"

    def run(self, config, **kwargs):
        return run_hil(config, epos=self.epos, link=self.link, **kwargs)

    def stop(self, *, interrupt: bool = True) -> dict[str, str]:
        """Its statistics, after SIGINT (or, with ``interrupt=False``, after
        it stopped by itself at its --duration: a SIGINT then could land
        while it exits)."""
        if interrupt and self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        out, err = self.process.communicate(timeout=20)
        assert self.process.returncode == 0, err
        return dict(line.split(": ", 1) for line in out.splitlines() if ": " in line)

    def kill(self):
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)
        self.link.receiver.close()
        if self.link.sender is not None:
            self.link.sender.close()

    def rows(self) -> list[dict[str, str]]:
        with self.log.open(newline="") as stream:
            return list(csv.DictReader(stream))


@pytest.fixture
def mock_factory(tmp_path):
    started = []

    def start(*extra):
        mock = Mock(tmp_path, *extra)
        started.append(mock)
        return mock

    yield start
    for mock in started:
        mock.kill()


def _reach_config(duration: float):
    """Test 6 from rest at the identity attitude: the handle (1.8, 0, 1.5) m
    is 0.2 m from the stretched arm's end, a reach of a few seconds."""
    config = resolve_scenario("test6")
    config.initial_state.attitude = [0.0, 0.0, 0.0]
    config.scenario.name = "test6-hil"
    config.scenario.duration = duration
    for event in config.scenario.events:
        if event.attitude_command is not None:
            event.attitude_command = [0.0, 0.0, 0.0]
    config.scenario.events[1].time = 0.5
    config.scenario.criteria = [
        c for c in config.scenario.criteria if c.name in ("target reached", "arm at rest")
    ]
    config.hil.stale_timeout = 0.25
    # A shared VM stalls now and then for 50-100 ms (the bare loop of `saros
    # bench hil` shows it); these tests are about the link, not the abort
    # policy (tests/hil/test_link_systems.py tests that).
    config.hil.miss_policy = "warn"
    return config


def test_five_seconds_against_the_emulator(mock_factory):
    mock = mock_factory()
    hil = mock.run(_reach_config(5.0))
    stats = mock.stop()
    expected = 5.0 * 250 + 1
    assert abs(hil.timing.cycles_sent - expected) <= 0.01 * expected
    assert hil.sent.sent == hil.timing.cycles_sent and hil.sent.error_count == 0
    assert abs(hil.timing.realtime_factor - 1.0) < 0.002
    # The emulator saw every datagram, in order, and logged each one.
    assert int(stats["received"]) == hil.sent.sent
    assert int(stats["accepted"]) == hil.sent.sent
    assert int(stats["sequence_gaps"]) == 0 and int(stats["duplicates"]) == 0
    assert int(stats["rejected_non_finite"]) == 0  # no NaN ever on the wire
    rows = mock.rows()
    assert len(rows) == hil.sent.sent
    sequences = [int(row["sequence"]) for row in rows]
    assert sequences == list(range(hil.sent.sent))
    assert hil.receiver.accepted > 0.9 * 50 * 5.0  # its target states at ~50 Hz
    print("\n" + "\n".join(hil.summary_lines()))


def test_closed_loop_reaches_the_facility_target(mock_factory):
    mock = mock_factory("--target", "1.8,0,1.5", "--rate", "100")
    hil = mock.run(_reach_config(20.0))
    stats = mock.stop()
    error = hil.result.log["distance_error"][-1]
    print(f"\nclosed loop Test 6: final distance error {error * 1e3:.4f} mm")
    assert error < 1e-3
    assert not hil.result.error
    np.testing.assert_allclose(hil.result.log["target_position_W"][-1], [1.8, 0.0, 1.5])
    assert int(stats["rejected_non_finite"]) == 0


@pytest.mark.parametrize(
    "fault, counter",
    [
        ("--drop", "lost"),
        ("--duplicate", "duplicate"),
        ("--reorder", "out_of_order"),
        ("--corrupt", "crc"),
    ],
)
def test_emulator_faults_are_counted_exactly(mock_factory, fault, counter):
    # The emulator stops first, so that the receiver sees all it sent.
    mock = mock_factory(fault, "7", "--rate", "100", "--duration", "2.5")
    hil = mock.run(_reach_config(3.5))
    stats = mock.stop(interrupt=False)
    injected = int(stats[f"faults_{fault[2:]}"]) - int(stats["held_at_stop"])
    if counter == "lost":
        # A drop is seen as a gap only when a later state arrives.
        newest = hil.receiver.newest
        injected = sum(1 for s in range(newest + 1) if (s + 1) % 7 == 0)
        measured = hil.receiver.lost
    else:
        measured = hil.receiver.rejected[counter]
    assert injected > 10
    assert measured == injected, (fault, stats, hil.receiver)


def test_a_silent_facility_rests_the_arm_and_valid_data_resumes(mock_factory):
    config = _reach_config(9.0)
    config.scenario.log_period = 1.0 / 32.0
    # Emulator time runs ~0.3 s ahead of the run's (it starts first).
    mock = mock_factory("--rate", "100", "--silent-after", "1.5", "--silent-for", "5.0")
    hil = mock.run(config)
    mock.stop()
    log = hil.result.log
    t = log["time"]
    v = np.abs(log["desired_joint_velocities"]).max(axis=1)
    assert v[(t > 1.0) & (t < 1.5)].max() > 0.01  # reaching
    # Stale 0.25 s after the facility went quiet; the brake from 0.1 rad/s
    # takes v/a + a/j = 2.5 s within the ruckig limits, then rest.
    assert v[(t > 4.6) & (t < 5.6)].max() == 0.0
    for ratio in (
        "joint_velocity_limit_ratio",
        "joint_acceleration_limit_ratio",
        "joint_jerk_limit_ratio",
    ):
        assert log[ratio].max() <= 1.0 + 1e-9
    assert v[t > 7.5].max() > 0.01  # moving again once data is back


def test_no_peer_listening_neither_blocks_nor_fails():
    port = free_udp_port()  # nothing listens there
    config = _reach_config(1.0)
    start = time.monotonic()
    hil = run_hil(config, epos=f"127.0.0.1:{port}", listen=f"127.0.0.1:{free_udp_port()}")
    wall = time.monotonic() - start
    # Every cycle sent or (on a machine stall) skipped; every send counted.
    assert hil.timing.cycles_sent + hil.timing.cycles_missed == 251
    assert hil.sent.sent + hil.sent.error_count == hil.timing.cycles_sent
    assert abs(hil.timing.realtime_factor - 1.0) < 0.002
    assert wall < 5.0
    assert not hil.result.error


def test_a_200_ms_stall_is_skipped_without_a_burst(mock_factory):
    mock = mock_factory()

    def stall(cycle):
        if cycle == 300:
            time.sleep(0.2)

    hil = mock.run(_reach_config(2.0), stall=stall)
    mock.stop()
    assert hil.timing.cycles_missed >= 49  # the 200 ms, and what catching up took
    assert hil.timing.cycles_missed + hil.timing.cycles_sent == 501
    # At the sender: one datagram per 4 ms slot at most, each sent within its
    # slot, so a 20 ms window can hold 6 (5 slots and part of a sixth).
    sent = hil.cycles["sent"]
    sent_windows = [np.sum((sent >= t0) & (sent < t0 + 0.020)) for t0 in sent]
    # At the emulator the same datagrams, read by another process whose own
    # scheduling adds a few milliseconds of jitter: looser there.
    received = np.array([float(row["receive_time"]) for row in mock.rows()])
    windows = [np.sum((received >= t0) & (received < t0 + 0.020)) for t0 in received]
    print(
        f"\nstall: {hil.timing.cycles_missed} cycles skipped; at most {max(sent_windows)} "
        f"datagrams sent and {max(windows)} received in any 20 ms"
    )
    assert max(sent_windows) <= 6
    assert max(windows) <= 8
    assert len(received) == hil.sent.sent  # nothing queued up and lost either


_FUZZER = textwrap.dedent(
    """
    import random, socket, struct, sys, time, zlib
    import numpy as np
    from saros_drake.hil.wire import TargetState, pack
    target, peer_port, foreign_port = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    rng = random.Random(7)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); peer.bind(("127.0.0.1", peer_port))
    foreign = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    foreign.bind(("127.0.0.1", foreign_port))
    def valid(seq):
        return pack(TargetState(seq, 0.0, 0.0, np.array([1.8, 0.0, 1.5]), False))
    def fuzz(i):
        kind = i % 8
        good = bytearray(valid(1000 + i))
        if kind == 0: return bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 300)))
        if kind == 1: return bytes(good[: rng.randrange(0, len(good))])
        if kind == 2: return bytes(good) + bytes(rng.randrange(1, 200))
        if kind == 3:
            j = rng.randrange(len(good) * 8); good[j // 8] ^= 1 << (j % 8); return bytes(good)
        if kind == 4: good[-1] ^= 0xFF; return bytes(good)
        if kind == 5: good[4] = 9; return bytes(good)
        if kind == 6: good[0] ^= 0x5A; return bytes(good)
        struct.pack_into("<I", good, 12, 64); return bytes(good)
    sent = {"peer": 0, "foreign": 0}
    fuzzed = [fuzz(i) for i in range(100_000)]
    replays = [fuzzed[rng.randrange(len(fuzzed))] for _ in range(2_000)]
    start = time.monotonic()
    batch = 0
    for i, datagram in enumerate(fuzzed + replays):
        peer.sendto(datagram, ("127.0.0.1", target)); sent["peer"] += 1
        if i % 10 == 0 and i < 100_000:
            foreign.sendto(valid(i), ("127.0.0.1", target)); sent["foreign"] += 1
        if i % 200 == 199:  # ~22 000 datagrams per second
            batch += 1
            time.sleep(max(0.0, start + batch * 0.01 - time.monotonic()))
    print(sent["peer"], sent["foreign"])
    """
)


def test_fuzzed_and_foreign_datagrams_are_all_rejected_and_counted(mock_factory, tmp_path):
    listen, peer_port, foreign_port = free_udp_port(), free_udp_port(), free_udp_port()
    script = tmp_path / "fuzzer.py"
    script.write_text(_FUZZER)
    config = _reach_config(8.0)
    config.hil.peer = f"127.0.0.1:{peer_port}"
    # The chaser states go to a port nobody reads; the fuzzer is the peer.
    fuzzer = subprocess.Popen(
        [sys.executable, str(script), str(listen), str(peer_port), str(foreign_port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        hil = run_hil(config, epos=f"127.0.0.1:{free_udp_port()}", listen=f"127.0.0.1:{listen}")
        out, err = fuzzer.communicate(timeout=60)
    finally:
        if fuzzer.poll() is None:
            fuzzer.kill()
    assert fuzzer.returncode == 0, err
    sent_peer, sent_foreign = (int(x) for x in out.split())
    assert sent_peer >= 100_000 and sent_foreign == 10_000
    state = hil.receiver
    print(
        f"\nfuzz: {sent_peer} from the peer, {sent_foreign} foreign; rejected {state.rejected}; "
        f"real-time factor {hil.timing.realtime_factor:.5f}"
    )
    assert state.accepted == 0
    assert sum(state.rejected.values()) == sent_peer + sent_foreign
    assert state.rejected["foreign"] == sent_foreign
    assert abs(hil.timing.realtime_factor - 1.0) < 0.001
    assert not math.isnan(hil.timing.lateness_p99)
