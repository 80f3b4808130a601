"""The EPOS 2.0 facility emulator, over real UDP sockets on 127.0.0.1.

The emulator runs as a subprocess (``saros epos-mock``, the installed command)
wherever signals, exit codes and printed statistics matter, and in a thread
for the programmatic entry. Every loop here is bounded in count and in time,
and every process started is killed in a ``finally`` if it did not stop.
"""

import csv
import math
import select
import signal
import socket
import struct
import subprocess
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from saros_drake.hil import epos_mock
from saros_drake.hil.auth import Signer, load_key, verify
from saros_drake.hil.epos_mock import (
    LOG_COLUMNS,
    STEP,
    EmulatedRobot,
    MockOptions,
    MockStatistics,
    TargetScript,
    main,
    run_mock,
)
from saros_drake.hil.sockets import free_udp_port
from saros_drake.hil.wire import ChaserState, Status, TargetState, WireError, pack, unpack

LOCALHOST = "127.0.0.1"
STARTUP_TIMEOUT = 10.0  # s, for the subprocess to print its "listening on" line
EXIT_TIMEOUT = 5.0  # s, for it to exit after a signal or its --duration


# --------------------------------------------------------------------------
# Helpers


def _udp_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCALHOST, 0))
    sock.setblocking(False)
    return sock


def _receive(sock: socket.socket, until: float, out: list, max_count: int = 20_000) -> None:
    """Appends (monotonic receive time, datagram) to ``out`` until ``until``."""
    while len(out) < max_count:
        remaining = until - time.monotonic()
        if remaining <= 0.0:
            return
        readable, _, _ = select.select([sock], [], [], min(0.002, remaining))
        for _ in range(256 if readable else 0):
            try:
                data = sock.recv(65536)
            except BlockingIOError:
                break
            out.append((time.monotonic(), data))


def _decode(datagrams: list) -> list:
    """(receive time, TargetState or the WireError kind, raw bytes) per datagram."""
    out = []
    for t, data in datagrams:
        try:
            out.append((t, unpack(data), data))
        except WireError as error:
            out.append((t, error.kind, data))
    return out


def _parse_statistics(stdout: str) -> dict[str, str]:
    stats = {}
    for line in stdout.splitlines():
        key, sep, value = line.partition(": ")
        assert sep, f"not a key: value line: {line!r}"
        assert key not in stats, f"{key} printed twice"
        stats[key] = value
    return stats


def _read_log(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == LOG_COLUMNS
        return list(reader)


def _vector(row: dict, prefix: str, axes: str) -> np.ndarray:
    return np.array([float(row[f"{prefix}_{a}"]) for a in axes])


def _quaternion_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """The rotation angle between two unit quaternions (pydrake's, not the
    emulator's own helper)."""
    R_01 = RotationMatrix(Quaternion(q0)).InvertAndCompose(RotationMatrix(Quaternion(q1)))
    return R_01.ToAngleAxis().angle()


def _chaser(sequence: int, p_FS, quaternion_FS, *, robot=True) -> ChaserState:
    return ChaserState(
        sequence=sequence,
        sim_time=sequence / 250.0,
        send_time=time.monotonic(),
        p_FS=p_FS,
        quaternion_FS=quaternion_FS,
        attitude_angles=[0.0, 0.0, 0.0],
        w_FS_S=[0.0, 0.0, 0.0],
        satellite_control=sequence % 2 == 0,
        robot=robot,
        status=Status.TARGET_STALE if sequence == 5 else Status(0),
    )


def _with_crc(data: bytearray) -> bytes:
    data[-4:] = struct.pack("<I", zlib.crc32(bytes(data[:-4])))
    return bytes(data)


class _MockProcess:
    """``saros epos-mock`` on a free loopback port."""

    def __init__(self, saros: list[str], cwd: Path, *args: str):
        # With --quiet there is no "listening on" line to wait for; those runs
        # send to a --reply socket and need not wait.
        wait = "--quiet" not in args
        self.port = free_udp_port()
        self.address = (LOCALHOST, self.port)
        self.log = cwd / "epos_mock_log.csv"
        command = [*saros, "epos-mock"]
        command += ["--listen", f"{LOCALHOST}:{self.port}", "--log", str(self.log), *args]
        self.stderr_lines: list[str] = []
        self._ready = threading.Event()
        self.proc = subprocess.Popen(
            command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self._reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._reader.start()
        if wait and (not self._ready.wait(STARTUP_TIMEOUT) or self.proc.poll() is not None):
            self.kill()
            pytest.fail(f"epos_mock did not start: {''.join(self.stderr_lines)}")

    def _read_stderr(self) -> None:
        for line in self.proc.stderr:
            self.stderr_lines.append(line)
            if "listening on" in line:
                self._ready.set()
        self._ready.set()

    def finish(self, sig: signal.Signals | None = None) -> tuple[int, dict[str, str]]:
        """Sends ``sig`` (None: waits for --duration), returns (exit code, statistics)."""
        if sig is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
        code = self.proc.wait(timeout=EXIT_TIMEOUT)
        stdout = self.proc.stdout.read()
        self._reader.join(timeout=1.0)
        return code, _parse_statistics(stdout)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=EXIT_TIMEOUT)
        for stream in (self.proc.stdout, self.proc.stderr):
            stream.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.kill()


# --------------------------------------------------------------------------
# The main run: valid states at 250 Hz, garbage, a foreign sender, SIGINT

CHASER_RATE = 250.0  # Hz, the HIL link's rate
N_SEQUENCES = 300  # 1.2 s at 250 Hz
STEP_AT = 10  # the first sequence commanding the second pose
P0 = np.array([0.5, 0.2, 1.0])  # m, first commanded p_FS
P1 = P0 + np.array([0.12, -0.16, 0.0])  # m, 0.2 m away
Q0 = np.array([1.0, 0.0, 0.0, 0.0])
Q1 = np.array([math.cos(0.15), 0.0, 0.0, math.sin(0.15)])  # 0.3 rad about z
MAX_SPEED, MAX_ACCELERATION, MAX_ANGULAR_SPEED = 0.3, 2.0, 0.5  # m/s, m/s², rad/s
LATENCY = 0.02  # s
RATE = 50.0  # Hz, target states
TARGET = (1.8, -0.25, 1.5)  # m


def _sent_sequences() -> list[int]:
    """0..299 with 100 lost, 150 sent twice and 200/201 swapped."""
    sequences = [s for s in range(N_SEQUENCES) if s != 100]
    sequences.insert(sequences.index(150) + 1, 150)
    i = sequences.index(200)
    sequences[i], sequences[i + 1] = 201, 200
    return sequences


def _expected_event(index: int, sequences: list[int]) -> str:
    s = sequences[index]
    if index == 0:
        return "first"
    if s == 101 or (s == 201 and sequences[index - 1] == 199):
        return "gap"
    if s == 150 and sequences[index - 1] == 150:
        return "duplicate"
    if s == 200:
        return "out_of_order"
    return "next"


def _garbage() -> list[tuple[bytes, str]]:
    """Datagrams that must be rejected, with the kind each must be rejected as."""
    valid = bytearray(pack(_chaser(7, P0, Q0)))
    version = bytearray(valid)
    version[4] = 1  # wire version 1 (this end speaks 2)
    message_type = bytearray(valid)
    message_type[6] = 7
    crc = bytearray(valid)
    crc[60] ^= 0x01
    non_finite = bytearray(valid)
    non_finite[32:40] = struct.pack("<d", math.nan)
    field = bytearray(valid)
    field[137] = 2  # robot trigger byte
    target = TargetState(
        sequence=3, sim_time=0.0, send_time=0.0, p_FT=TARGET, chaser_pose_valid=False
    )
    return [
        (b"garbage", "size"),
        (bytes(152), "magic"),
        (bytes(version), "version"),
        (bytes(message_type), "type"),
        (bytes(crc), "crc"),
        (_with_crc(non_finite), "non_finite"),
        (_with_crc(field), "field"),
        (bytes(valid) + b"\x00", "size"),
        (pack(target), "unexpected_type"),
    ]


def _pose(sequence: int):
    return (P0, Q0) if sequence < STEP_AT else (P1, Q1)


@pytest.fixture(scope="module")
def main_run(tmp_path_factory, saros):
    """Runs the emulator once; the tests below check what it received, logged and sent."""
    cwd = tmp_path_factory.mktemp("epos_mock_main")
    client, foreign = _udp_socket(), _udp_socket()
    sequences = _sent_sequences()
    # plan[i]: the datagrams sent in chaser slot i, as (socket, bytes, expected result, seq)
    plan = []
    for index, sequence in enumerate(sequences):
        p, q = _pose(sequence)
        slot = []
        if index == 0:  # before the peer is known: counted by its wire kind, not as foreign
            slot.append((foreign, b"\x00" * 10, "size", None))
        slot.append((client, pack(_chaser(sequence, p, q)), "accepted", sequence))
        if index == 30:
            slot += [(client, data, kind, None) for data, kind in _garbage()]
        if index == 60:  # from another address once the peer is known
            for s in range(1000, 1005):
                slot.append((foreign, pack(_chaser(s, P1, Q1)), "foreign", s))
            slot.append((foreign, b"junk", "foreign", None))
        plan.append(slot)
    client_address = "{}:{}".format(*client.getsockname())
    received: list = []
    sent_times: list[float] = []
    try:
        with _MockProcess(
            saros,
            cwd,
            "--rate", f"{RATE}",
            "--target", ",".join(map(str, TARGET)),
            "--max-speed", f"{MAX_SPEED}",
            "--max-acceleration", f"{MAX_ACCELERATION}",
            "--max-angular-speed", f"{MAX_ANGULAR_SPEED}",
            "--latency", f"{LATENCY}",
        ) as mock:  # fmt: skip
            start = time.monotonic()
            for i, slot in enumerate(plan):
                _receive(client, start + i / CHASER_RATE, received)
                sent_times.append(time.monotonic())
                for sock, data, _, _ in slot:
                    sock.sendto(data, mock.address)
            _receive(client, time.monotonic() + 0.1, received)
            stop_time = time.monotonic()
            code, stats = mock.finish(signal.SIGINT)
            _receive(client, time.monotonic() + 0.05, received)
            log = _read_log(mock.log)
            stderr = "".join(mock.stderr_lines)
    finally:
        client.close()
        foreign.close()
    return {
        "plan": plan,
        "sequences": sequences,
        "sent_times": sent_times,
        "stop_time": stop_time,
        "client_address": client_address,
        "code": code,
        "stats": stats,
        "log": log,
        "stderr": stderr,
        "targets": _decode(received),
    }


def test_exits_0_on_sigint_with_statistics(main_run):
    assert main_run["code"] == 0, main_run["stderr"]
    stats = main_run["stats"]
    assert stats["stopped_by"] == "SIGINT"
    assert "stopped by SIGINT" in main_run["stderr"]
    expected_keys = ["received", "accepted", "rejected"]
    expected_keys += [f"rejected_{k}" for k in epos_mock.MOCK_REJECTION_KINDS]
    assert list(stats)[: len(expected_keys)] == expected_keys
    assert list(stats) == [key for key, _ in MockStatistics().items()]


def test_statistics_count_exactly_what_was_sent(main_run):
    stats, plan = main_run["stats"], main_run["plan"]
    datagrams = [d for slot in plan for d in slot]
    results = [result for _, _, result, _ in datagrams]
    assert int(stats["received"]) == len(datagrams)
    assert int(stats["accepted"]) == results.count("accepted") == len(main_run["sequences"])
    assert int(stats["rejected"]) == len(datagrams) - results.count("accepted")
    for kind in epos_mock.MOCK_REJECTION_KINDS:
        assert int(stats[f"rejected_{kind}"]) == results.count(kind), kind
    assert int(stats["rejected_foreign"]) == 6
    assert int(stats["rejected_size"]) == 3
    # 100 never sent, 150 twice, 201 before 200:
    assert int(stats["sequence_gaps"]) == 2  # 99 -> 101 and 199 -> 201
    assert int(stats["sequence_skipped"]) == 2  # 100 and 200
    assert int(stats["sequence_lost"]) == 1  # 200 came late, 100 never
    assert int(stats["duplicates"]) == 1
    assert int(stats["out_of_order"]) == 1
    assert stats["peer"] == stats["reply"] == main_run["client_address"]
    assert sum(int(stats[f"faults_{k}"]) for k in epos_mock.FAULT_KINDS) == 0
    assert int(stats["held_at_stop"]) == 0
    assert int(stats["send_errors"]) == 0


def test_log_has_one_row_per_datagram_in_arrival_order(main_run):
    log, plan, sequences = main_run["log"], main_run["plan"], main_run["sequences"]
    datagrams = [d for slot in plan for d in slot]
    assert len(log) == len(datagrams)
    # One sender's datagrams arrive in order on loopback, and the two sockets
    # here send from one thread, so the log order is the send order.
    assert [row["result"] for row in log] == [result for _, _, result, _ in datagrams]
    times = [float(row["receive_time"]) for row in log]
    assert all(b >= a for a, b in zip(times, times[1:], strict=False))
    assert main_run["sent_times"][0] <= times[0] and times[-1] <= main_run["stop_time"]
    accepted = [row for row in log if row["result"] == "accepted"]
    assert [int(row["sequence"]) for row in accepted] == sequences
    events = [row["sequence_event"] for row in accepted]
    assert events == [_expected_event(i, sequences) for i in range(len(sequences))]
    for row in accepted:
        s = int(row["sequence"])
        p, q = _pose(s)
        assert np.array_equal(_vector(row, "p_FS", "xyz"), p)
        assert np.array_equal(_vector(row, "q_FS", "wxyz"), q)
        assert float(row["sim_time"]) == s / 250.0
        assert int(row["satellite_control"]) == (s % 2 == 0)
        assert int(row["robot"]) == 1
        assert int(row["status"]) == (int(Status.TARGET_STALE) if s == 5 else 0)
    foreign = [row for row in log if row["result"] == "foreign"]
    assert [row["sequence"] for row in foreign] == ["1000", "1001", "1002", "1003", "1004", ""]
    assert len({row["sender"] for row in foreign}) == 1
    assert {row["sender"] for row in accepted} == {main_run["stats"]["peer"]}
    rejected = [row for row in log if row["result"] not in ("accepted", "foreign")]
    assert all(row["sequence_event"] == "" for row in rejected)


def _robot_rows(log):
    rows = [row for row in log if row["robot_valid"] == "1"]
    t = np.array([float(row["receive_time"]) for row in rows])
    p = np.array([_vector(row, "robot_p_FS", "xyz") for row in rows])
    v = np.array([_vector(row, "robot_v_FS", "xyz") for row in rows])
    q = np.array([_vector(row, "robot_q_FS", "wxyz") for row in rows])
    return rows, t, p, v, q


def test_robot_tracks_the_command_within_the_limits(main_run):
    log = main_run["log"]
    rows, t, p, v, q = _robot_rows(log)
    assert log[0]["robot_valid"] == "0"  # the foreign garbage came before any command
    assert log[1]["robot_valid"] == "0"  # the first command is due LATENCY after it arrived
    # Limits between every pair of consecutive logged rows (the whole log):
    dt = np.diff(t)
    moving = dt > 0.0
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() <= MAX_SPEED * (1 + 1e-12)
    assert speed.max() >= 0.999 * MAX_SPEED  # 0.2 m: the speed limit is reached
    assert np.all(
        np.linalg.norm(np.diff(p, axis=0), axis=1)[moving]
        <= MAX_SPEED * dt[moving] * (1 + 1e-9) + 1e-15
    )
    assert np.all(
        np.linalg.norm(np.diff(v, axis=0), axis=1)[moving]
        <= MAX_ACCELERATION * dt[moving] * (1 + 1e-9) + 1e-15
    )
    angles = np.array([_quaternion_angle(a, b) for a, b in zip(q, q[1:], strict=False)])
    assert np.all(angles[moving] <= MAX_ANGULAR_SPEED * dt[moving] * (1 + 1e-6) + 1e-12)
    # Straight line from P0 to P1 (a step command from rest):
    along = (p - P0) @ (P1 - P0) / np.linalg.norm(P1 - P0) ** 2
    off_line = p - P0 - np.outer(along, P1 - P0)
    assert np.abs(off_line).max() < 1e-12
    assert along.min() >= 0.0 and along.max() <= 1.0 + 1e-6
    # Latency: nothing moves until the command of STEP_AT is due.
    step_row = next(r for r in log if r["result"] == "accepted" and r["sequence"] == f"{STEP_AT}")
    due = float(step_row["receive_time"]) + LATENCY
    assert np.all(p[t <= due] == P0) and np.all(q[t <= due] == Q0)
    assert np.all([r["command_sequence"] == "" or int(r["command_sequence"]) < STEP_AT
                   for r, ti in zip(rows, t, strict=True) if ti <= due])  # fmt: skip
    assert np.any(p[t <= due + 0.05] != P0)
    # Arrival: d/v + v/a after the command is due (trapezoid), to a few ms.
    d = np.linalg.norm(P1 - P0)
    optimum = d / MAX_SPEED + MAX_SPEED / MAX_ACCELERATION
    arrived = t[np.all(p == P1, axis=1)]
    assert arrived.size and optimum <= arrived[0] - due <= optimum + 0.02
    assert np.all(p[t >= arrived[0]] == P1)  # and it stays there
    assert np.array_equal(q[-1], Q1) and np.array_equal(v[-1], np.zeros(3))
    stats = main_run["stats"]
    assert stats["robot_valid"] == "1"
    assert np.array_equal(np.array(stats["robot_p_FS"].split(","), dtype=float), P1)
    assert np.array_equal(np.array(stats["robot_quaternion_FS"].split(","), dtype=float), Q1)


def test_target_states_arrive_at_the_rate(main_run):
    targets, stats = main_run["targets"], main_run["stats"]
    messages = [m for _, m, _ in targets]
    assert all(isinstance(m, TargetState) for m in messages)
    assert len(messages) == int(stats["target_states"]) == int(stats["datagrams_sent"])
    assert [m.sequence for m in messages] == list(range(len(messages)))
    assert all(np.array_equal(m.p_FT, TARGET) for m in messages)
    # Every tick of the emulator's run (by its own clock, so that a stall of
    # this test's process does not count) is a target state, a tick before
    # the first chaser state (the reply address) or a missed one (skipped and
    # counted only if the host stalls for a period); ~1.3 s from the first
    # chaser state to SIGINT.
    without_reply, missed = int(stats["ticks_without_reply"]), int(stats["missed_ticks"])
    ticks = without_reply + len(messages) + missed
    assert abs(ticks - float(stats["elapsed"]) * RATE) <= 2
    span = main_run["stop_time"] - main_run["sent_times"][0]
    assert len(messages) >= 0.5 * span * RATE
    start = float(stats["start_time"])
    send = np.array([m.send_time for m in messages])
    # Tick n is due at start + n/RATE and is sent at or after that. The k-th
    # target state is at least tick k + ticks_without_reply (those came
    # first): never early.
    k = np.arange(len(messages)) + without_reply
    assert np.all(send >= start + k / RATE)
    # Never a burst of the ticks a stall made due: at most two sends in one
    # period (a tick stamped late, descheduled after its clock reading, then
    # the next one due). How late a tick goes out is a timing figure of a
    # busy host, not asserted here (one CI run had a tick 10.0 ms late at
    # 50 Hz, one loaded run a tick stamped 160 ms after its reading).
    _, per_period = np.unique(np.floor((send - start) * RATE), return_counts=True)
    assert per_period.max() <= 2
    arrival = np.array([t for t, _, _ in targets])
    # The same monotonic clock on both ends; the upper bound only catches a
    # datagram held back (loopback delivery is microseconds, a busy host
    # may deschedule the receiver for tens of ms).
    assert np.all(arrival >= send) and np.all(arrival - send < 0.5)


def test_target_states_carry_the_emulated_robot_pose(main_run):
    messages = [m for _, m, _ in main_run["targets"]]
    valid = [m.chaser_pose_valid for m in messages]
    first_valid = valid.index(True)
    assert not any(valid[:first_valid]) and all(valid[first_valid:])
    first_chaser = main_run["sent_times"][0]
    assert messages[first_valid].send_time >= first_chaser + LATENCY
    for m in messages[:first_valid]:
        assert np.array_equal(m.measured_p_FS, np.zeros(3))
    poses = [m for m in messages if m.chaser_pose_valid]
    along = [(m.measured_p_FS - P0) @ (P1 - P0) / np.linalg.norm(P1 - P0) ** 2 for m in poses]
    # Monotone towards P1, but for the braking curve's documented overshoot
    # of at most a·h²/8 on the 1/1024 s grid (then it settles back onto P1).
    overshoot = MAX_ACCELERATION * STEP**2 / 8.0 / np.linalg.norm(P1 - P0)
    drops = [a - b for a, b in zip(along, along[1:], strict=False) if b < a]
    assert not drops or max(drops) <= 2.0 * overshoot, (max(drops), overshoot)
    assert np.array_equal(poses[-1].measured_p_FS, P1)
    assert np.array_equal(poses[-1].measured_quaternion_FS, Q1)
    # sim_time echoes the command being tracked: the last one, 0.1 s after it was sent.
    assert poses[-1].sim_time == main_run["sequences"][-1] / 250.0


def test_a_wrong_wire_version_is_said_at_once_in_one_line(main_run):
    lines = [line for line in main_run["stderr"].splitlines() if "wire version" in line]
    assert len(lines) == 1, lines
    assert "version 1, expected 2" in lines[0] and "update the other end" in lines[0]
    assert int(main_run["stats"]["rejected_version"]) == 1


def test_target_states_echo_the_applied_chaser_state(main_run):
    """Wire version 2: each target state names the chaser state the robot
    tracks (the newest of the stream) and when it became active: its
    arrival plus the latency, rounded up to the robot's 1/1024 s grid."""
    messages = [m for _, m, _ in main_run["targets"]]
    arrived = {
        int(row["sequence"]): float(row["receive_time"])
        for row in main_run["log"]
        if row["result"] == "accepted" and row["sequence_event"] in ("first", "next", "gap")
    }
    echoed = [m for m in messages if m.applied_valid]
    assert len(echoed) > 0.8 * len(messages)
    assert all(m.applied_valid == m.chaser_pose_valid for m in messages)
    for m in messages:
        if not m.applied_valid:
            assert (m.applied_sequence, m.applied_time) == (0, 0.0)
    previous = -1
    for m in echoed:
        assert m.applied_sequence in arrived
        due = arrived[m.applied_sequence] + LATENCY
        assert due - 1e-9 <= m.applied_time <= due + STEP + 1e-9
        assert m.applied_time <= m.send_time  # applied before it was said
        assert m.applied_sequence >= previous  # the newest, never an older one
        previous = m.applied_sequence
    assert echoed[-1].applied_sequence == main_run["sequences"][-1]


def test_move_moves_the_target_from_the_first_chaser_state(tmp_path):
    after, velocity, duration = 0.05, (0.0, 0.5, -0.25), 0.1
    options = MockOptions(
        listen=(LOCALHOST, 0),
        rate=FAULT_RATE,
        target=TARGET,
        move=(after, velocity, duration),
        log=None,
        quiet=True,
    )
    server, client = _udp_socket(), _udp_socket()
    stop, thread, result = _run_in_thread(options, server)
    received: list = []
    try:
        time.sleep(0.05)  # the motion's clock starts with the first chaser state, not here
        client.sendto(pack(_chaser(0, P0, Q0)), server.getsockname())
        _receive(client, time.monotonic() + 0.3, received)
    finally:
        stop.set()
        thread.join(timeout=EXIT_TIMEOUT)
        client.close()
        server.close()
    stats = result["stats"]
    first = stats.first_chaser_time
    assert first is not None and first - stats.start_time >= 0.05
    messages = [m for _, m, _ in _decode(received)]
    assert len(messages) >= 40
    for m in messages:
        # Where the target is at the state's send stamp.
        moved = min(max(m.send_time - first - after, 0.0), duration)
        np.testing.assert_allclose(m.p_FT, np.add(TARGET, np.multiply(moved, velocity)), atol=1e-12)
    assert messages[0].p_FT.tolist() == list(TARGET)
    np.testing.assert_allclose(
        messages[-1].p_FT, np.add(TARGET, np.multiply(duration, velocity)), atol=1e-12
    )
    with pytest.raises(ValueError, match="--move"):
        MockOptions(move=(0.0, (0.0, 0.0, 0.0), 0.0)).validate()


# --------------------------------------------------------------------------
# Faults on the target states, counted at the receiving socket

FAULT_RATE = 200.0  # Hz
FAULT_DURATION = 0.6  # s: 120 target states


def _fault_run(saros, tmp_path, *args, duration=FAULT_DURATION, chaser_state=False):
    """Runs the emulator with --reply to a test socket (with ``chaser_state``,
    one chaser state sent to it first: the run's start); returns (stats,
    decoded)."""
    client = _udp_socket()
    received: list = []
    try:
        host, port = client.getsockname()
        with _MockProcess(
            saros,
            tmp_path,
            "--reply", f"{host}:{port}",
            "--rate", f"{FAULT_RATE}",
            "--duration", f"{duration}",
            "--quiet",
            *args,
        ) as mock:  # fmt: skip
            if chaser_state:
                # --quiet: no "listening on" line, so until the emulator
                # answers with the chaser's pose (one is then accepted).
                for sequence in range(int(STARTUP_TIMEOUT / 0.01)):
                    client.sendto(pack(_chaser(sequence, P0, Q0)), mock.address)
                    _receive(client, time.monotonic() + 0.01, received)
                    if any(m.chaser_pose_valid for _, m, _ in _decode(received[-5:])
                           if isinstance(m, TargetState)):  # fmt: skip
                        break
            deadline = time.monotonic() + duration + EXIT_TIMEOUT
            while mock.proc.poll() is None and time.monotonic() < deadline:
                _receive(client, time.monotonic() + 0.05, received)
            code, stats = mock.finish()
            _receive(client, time.monotonic() + 0.05, received)
            assert mock.stderr_lines == []  # --quiet
    finally:
        client.close()
    assert code == 0
    assert stats["stopped_by"] == "duration"
    return stats, _decode(received)


def _header_sequence(data: bytes) -> int:
    return struct.unpack_from("<I", data, 8)[0]


def _check_accounting(stats, decoded):
    produced = int(stats["target_states"])
    # Ticks are skipped (and counted) only if the host stalls for a period.
    assert abs(produced + int(stats["missed_ticks"]) - FAULT_RATE * FAULT_DURATION) <= 1
    assert len(decoded) == int(stats["datagrams_sent"])
    assert len(decoded) == (
        produced
        - int(stats["faults_drop"])
        - int(stats["held_at_stop"])
        + int(stats["faults_duplicate"])
    )
    return produced


def _every(n: int, produced: int) -> list[int]:
    """Sequences of the target states k = sequence + 1 divisible by n."""
    return [s for s in range(produced) if (s + 1) % n == 0]


def test_fault_drop(saros, tmp_path):
    stats, decoded = _fault_run(saros, tmp_path, "--drop", "7")
    produced = _check_accounting(stats, decoded)
    sequences = [m.sequence for _, m, _ in decoded]
    assert sequences == sorted(set(sequences))
    missing = sorted(set(range(produced)) - set(sequences))
    assert missing == _every(7, produced)
    assert int(stats["faults_drop"]) == len(missing) == produced // 7


def test_fault_duplicate(saros, tmp_path):
    stats, decoded = _fault_run(saros, tmp_path, "--duplicate", "5")
    produced = _check_accounting(stats, decoded)
    sequences = [m.sequence for _, m, _ in decoded]
    twice = [s for s, after in zip(sequences, sequences[1:], strict=False) if s == after]
    assert twice == _every(5, produced)
    assert int(stats["faults_duplicate"]) == len(twice) == produced // 5
    assert sorted(set(sequences)) == list(range(produced))


def test_fault_reorder(saros, tmp_path):
    stats, decoded = _fault_run(saros, tmp_path, "--reorder", "6")
    produced = _check_accounting(stats, decoded)
    sequences = [m.sequence for _, m, _ in decoded]
    backwards = [b for a, b in zip(sequences, sequences[1:], strict=False) if b < a]
    held = int(stats["held_at_stop"])
    assert backwards == _every(6, produced)[: len(backwards)]
    assert int(stats["faults_reorder"]) == len(backwards) == produced // 6 - held
    for s in backwards:  # swapped with the next one, nothing else moved
        i = sequences.index(s)
        assert sequences[i - 1] == s + 1
    assert sorted(sequences) == [
        s for s in range(produced) if s not in _every(6, produced)[len(backwards) :]
    ]


def test_fault_corrupt(saros, tmp_path):
    stats, decoded = _fault_run(saros, tmp_path, "--corrupt", "4")
    produced = _check_accounting(stats, decoded)
    bad = [(kind, data) for _, kind, data in decoded if not isinstance(kind, TargetState)]
    assert {kind for kind, _ in bad} == {"crc"}
    assert [_header_sequence(data) for _, data in bad] == _every(4, produced)
    assert int(stats["faults_corrupt"]) == len(bad) == produced // 4
    good = [m.sequence for _, m, _ in decoded if isinstance(m, TargetState)]
    assert good == [s for s in range(produced) if (s + 1) % 4]


def test_fault_delay(saros, tmp_path):
    delay = 0.05  # s: ten periods at 200 Hz
    stats, decoded = _fault_run(saros, tmp_path, "--delay", f"5:{delay}")
    produced = _check_accounting(stats, decoded)
    # Every fifth target state is held back; the rest go out on their tick.
    late = [(t, m) for t, m, _ in decoded if (m.sequence + 1) % 5 == 0]
    prompt = [t - m.send_time for t, m, _ in decoded if (m.sequence + 1) % 5]
    assert int(stats["faults_delay"]) == len(late)
    assert len(late) + int(stats["held_at_stop"]) == produced // 5
    assert [m.sequence for _, m in late] == _every(5, produced)[: len(late)]
    # Held for the delay (never less), then sent within the emulator's next
    # ticks (5 ms at 200 Hz): the typical one. A stall of this shared VM
    # (29-52 ms seen with nothing else running) can hold up a single
    # datagram further, so the largest is only bounded loosely.
    lateness = np.array([t - m.send_time - delay for t, m in late])
    assert lateness.min() >= 0.0, lateness
    assert np.median(lateness) < 0.01, lateness
    assert lateness.max() < 0.25, lateness
    assert np.median(prompt) < 0.01
    sequences = [m.sequence for _, m, _ in decoded]
    newest, out_of_order = -1, 0
    for s in sequences:
        out_of_order += s < newest
        newest = max(newest, s)
    assert out_of_order == len(late)
    # What was still held when it stopped: the last ones, younger than the delay.
    held = _every(5, produced)[len(late) :]
    assert set(held).isdisjoint(sequences)
    assert len(held) == int(stats["held_at_stop"]) <= math.ceil(delay * FAULT_RATE / 5) + 1


def test_silent_window(saros, tmp_path):
    silent_after, silent_for = 0.25, 0.3  # s after the first chaser state
    stats, decoded = _fault_run(
        saros,
        tmp_path,
        "--silent-after", f"{silent_after}",
        "--silent-for", f"{silent_for}",
        duration=0.8,
        chaser_state=True,
    )  # fmt: skip
    messages = [m for _, m, _ in decoded]
    assert [m.sequence for m in messages] == list(range(len(messages)))  # silence, no gap
    t = np.array([m.send_time for m in messages]) - float(stats["first_chaser_time"])
    missed = int(stats["missed_ticks"])  # 0 unless the host stalls for a period
    # A tick just before the window may be sent late: within its period, a
    # period more for every tick a stall of the emulator's host cost it, and
    # a descheduling between its clock reading and its stamp (50 ms here: a
    # busy host; a send inside the window would be 0.3 s off).
    late = 0.05 + (1 + missed) / FAULT_RATE
    assert not np.any((t >= silent_after + late) & (t < silent_after + silent_for))
    assert np.any(t < silent_after) and np.any(t >= silent_after + silent_for)
    assert abs(int(stats["faults_silent"]) - silent_for * FAULT_RATE) <= 1 + missed
    assert len(messages) == int(stats["target_states"])
    ticks = int(stats["target_states"]) + int(stats["faults_silent"]) + missed
    assert abs(ticks - 0.8 * FAULT_RATE) <= 1
    # The silence in the emulator's own send times (a stall of this test's
    # process would only bunch the arrival times).
    gap = np.diff(t).max()
    assert silent_for - 1 / FAULT_RATE <= gap <= silent_for + 2 / FAULT_RATE + late


def test_with_a_key_only_signed_fresh_chaser_states_count(saros, tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text("s" * 64 + "\n")
    key = load_key(key_file)
    signer = Signer(key)
    client = _udp_socket()
    try:
        with _MockProcess(saros, tmp_path, "--rate", "100", "--key-file", str(key_file)) as mock:
            genuine = [signer(pack(_chaser(s, P0, Q0))) for s in range(20)]
            forged = Signer(b"w" * 32)
            for s, datagram in enumerate(genuine):
                client.sendto(datagram, mock.address)
                client.sendto(forged(pack(_chaser(100 + s, P1, Q1))), mock.address)
                client.sendto(pack(_chaser(200 + s, P1, Q1)), mock.address)  # unsigned
                time.sleep(0.004)
            for datagram in genuine[:5]:  # replayed
                client.sendto(datagram, mock.address)
            received: list = []
            _receive(client, time.monotonic() + 0.1, received)
            code, stats = mock.finish(signal.SIGINT)
    finally:
        client.close()
    assert code == 0
    assert int(stats["accepted"]) == 20
    assert int(stats["rejected_signature"]) == 40
    assert int(stats["rejected_replayed"]) == 5
    assert stats["robot_p_FS"] == ",".join(repr(float(x)) for x in P0)  # never followed P1
    # What it sends back is signed with the key, with increasing timestamps.
    stamps = [verify(key, data)[1] for _, data in received]
    assert len(stamps) >= 5 and all(b > a for a, b in zip(stamps, stamps[1:], strict=False))


def test_sigterm_stops_cleanly(saros, tmp_path):
    client = _udp_socket()
    try:
        with _MockProcess(saros, tmp_path, "--rate", "100") as mock:
            for s in range(20):
                client.sendto(pack(_chaser(s, P0, Q0)), mock.address)
                time.sleep(0.004)
            received: list = []
            _receive(client, time.monotonic() + 0.1, received)
            code, stats = mock.finish(signal.SIGTERM)
            log = _read_log(mock.log)
    finally:
        client.close()
    assert code == 0
    assert stats["stopped_by"] == "SIGTERM"
    assert int(stats["received"]) == int(stats["accepted"]) == 20 == len(log)
    assert [int(row["sequence"]) for row in log] == list(range(20))
    assert len(received) >= 10 and int(stats["datagrams_sent"]) >= len(received)


# --------------------------------------------------------------------------
# Bad arguments: tests/hil/test_bad_input.py (through the saros command)


def test_help_exits_0(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--listen", "--reply", "--rate", "--target-script", "--delay", "--silent-for"):
        assert option in out


def test_main_in_process_with_a_csv_target_script(tmp_path, capsys):
    script = tmp_path / "target.csv"
    script.write_text("time,x,y,z\n0.0,2.0,0.0,1.0\n0.05,2.0,0.5,1.0\n")
    client = _udp_socket()
    try:
        host, port = client.getsockname()
        argv = ["--listen", f"{LOCALHOST}:0", "--reply", f"{host}:{port}", "--rate", "100"]
        argv += ["--target-script", str(script), "--duration", "0.1", "--quiet"]
        argv += ["--log", str(tmp_path / "log.csv")]
        handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
        assert main(argv) == 0
        assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers
        received: list = []
        _receive(client, time.monotonic() + 0.05, received)
    finally:
        client.close()
    out, err = capsys.readouterr()
    stats = _parse_statistics(out)
    assert err == "" and stats["stopped_by"] == "duration"
    messages = [m for _, m, _ in _decode(received)]
    assert len(messages) == int(stats["target_states"])
    # Ticks at 0, 10, ..., 90 ms (one fewer if a stall ran the last past the
    # end, missed ones counted).
    assert 9 <= int(stats["target_states"]) + int(stats["missed_ticks"]) <= 10
    # Script time starts with the first chaser state (the run's start), not
    # with the emulator: none came, so every state holds the first row.
    assert stats["first_chaser_time"] == "none" and messages
    assert all(np.array_equal(m.p_FT, [2.0, 0.0, 1.0]) for m in messages)


def test_without_log_it_writes_into_a_new_run_folder(tmp_path, saros):
    """``saros epos-mock`` as the README types it, but for its port and
    duration: the log goes into runs/epos-mock-<timestamp>/, which the
    startup line names, and nothing into the current directory."""
    command = [*saros, "epos-mock", "--listen", f"{LOCALHOST}:0", "--duration", "0.05"]
    runs = [subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=30)]
    runs.append(subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=30))
    assert [run.returncode for run in runs] == [0, 0], runs[0].stderr + runs[1].stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
    folders = sorted((tmp_path / "runs").iterdir())
    assert len(folders) == 2  # one each, also when started in the same second
    for run in runs:
        logged = run.stderr.splitlines()[0].rpartition(", log ")[2]
        assert Path(logged).parent.name.startswith("epos-mock-")
        assert (tmp_path / logged).parent in folders
        assert (tmp_path / logged).read_text().splitlines() == [",".join(LOG_COLUMNS)]


# --------------------------------------------------------------------------
# The programmatic entry, in a thread


def _run_in_thread(options, sock):
    stop = threading.Event()
    result = {}

    def target():
        result["stats"] = run_mock(options, stop, sock=sock)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    return stop, thread, result


def test_run_mock_in_a_thread_with_a_target_script(tmp_path):
    script = tmp_path / "target.yaml"
    script.write_text(
        "waypoints:\n  - [0.0, 0.0, 0.0, 1.0]\n  - {time: 0.2, x: 1.0, y: 0.0, z: 1.0}\n"
    )
    options = MockOptions(
        listen=(LOCALHOST, 0),
        rate=FAULT_RATE,
        target_script=TargetScript.load(script),
        log=tmp_path / "log.csv",
        quiet=True,
    )
    server, client = _udp_socket(), _udp_socket()
    address = client.getsockname()
    stop, thread, result = _run_in_thread(options, server)
    received: list = []
    try:
        for s in range(5):
            client.sendto(pack(_chaser(s, P0, Q0)), server.getsockname())
            _receive(client, time.monotonic() + 0.004, received)
        _receive(client, time.monotonic() + 0.3, received)
    finally:
        stop.set()
        thread.join(timeout=EXIT_TIMEOUT)
        # A tick between the last wait and the stop: on loopback its datagram
        # is in the client's buffer once the thread has ended.
        _receive(client, time.monotonic() + 0.05, received)
        client.close()
        server.close()
    assert not thread.is_alive()
    stats = result["stats"]
    assert isinstance(stats, MockStatistics)
    assert stats.accepted == stats.received == 5 and stats.stopped_by == "stop_event"
    assert stats.peer == stats.reply == address
    messages = [m for _, m, _ in _decode(received)]
    assert len(messages) == stats.datagrams_sent == stats.target_states >= 50
    # p_FT.x = t/0.2 up to 1, t the state's send stamp from the first
    # chaser state (the run's start, not the emulator's).
    for m in messages:
        t = m.send_time - stats.first_chaser_time
        assert m.p_FT[0] == pytest.approx(min(1.0, t / 0.2), abs=1e-12)
        assert m.p_FT[1] == 0.0 and m.p_FT[2] == 1.0
        assert m.chaser_pose_valid and np.array_equal(m.measured_p_FS, P0)
    assert messages[-1].p_FT[0] == 1.0
    assert len(_read_log(tmp_path / "log.csv")) == 5


def test_run_mock_stops_after_its_duration():
    server = _udp_socket()
    try:
        options = MockOptions(rate=100.0, duration=0.1, log=None, reply=(LOCALHOST, 9))
        t0 = time.monotonic()
        stats = run_mock(options, sock=server)
        elapsed = time.monotonic() - t0
    finally:
        server.close()
    # The lower bound is the duration; the upper one only a hang guard.
    assert stats.stopped_by == "duration" and 0.1 <= elapsed < 10.0
    # Ticks at 0, 10, ..., 90 ms (one fewer if a stall ran the last past the
    # end, missed ones counted).
    assert 9 <= stats.target_states + stats.missed_ticks <= 10
    assert stats.received == 0 and not stats.robot_valid


def test_options_validate_names_the_option():
    with pytest.raises(ValueError, match="--drop"):
        MockOptions(drop=-1).validate()
    with pytest.raises(ValueError, match="--silent-for"):
        MockOptions(silent_for=1.0).validate()
    with pytest.raises(ValueError, match="--rate"):
        MockOptions(rate=math.inf).validate()
    MockOptions().validate()


# --------------------------------------------------------------------------
# The robot model and the target script, alone


@pytest.mark.parametrize(
    ("distance", "v_max", "a_max", "optimum"),
    [
        (1.0, 0.5, 1.0, 1.0 / 0.5 + 0.5 / 1.0),  # trapezoid: cruises at v_max
        (0.1, 0.5, 1.0, 2.0 * math.sqrt(0.1 / 1.0)),  # triangle: never reaches v_max
    ],
)
def test_robot_step_response(distance, v_max, a_max, optimum):
    robot = EmulatedRobot(v_max, a_max, 0.5)
    robot.command(0.0, _chaser(0, [0.0, 0.0, 0.0], Q0))
    robot.advance(0.0)  # at rest at the first command; the grid starts here
    robot.command(0.0, _chaser(1, [distance, 0.0, 0.0], Q0))  # active from grid point 1
    robot.advance(0.0)
    assert robot.valid and robot.command_sequence == 0
    rng = np.random.default_rng(0)
    t, times, x, speed = 0.0, [], [], []
    for _ in range(5000):  # irregular sampling, as the loop does
        t += rng.uniform(1e-5, 4e-3)
        robot.advance(t)
        times.append(t)
        x.append(robot.p_FS[0])
        speed.append(np.linalg.norm(robot.v_FS))
        if t > optimum + 0.5:
            break
    times, x = np.array(times), np.array(x)
    arrived = times[np.argmax(x == distance)]
    assert optimum + STEP <= arrived <= optimum + 5 * STEP
    assert x.max() - distance <= a_max * STEP**2 / 8 + 1e-15
    assert max(speed) <= v_max and np.all(x[times >= arrived] == distance)


def test_robot_latency_and_rotation():
    robot = EmulatedRobot(0.5, 1.0, 0.5, latency=0.1)
    robot.command(1.0, _chaser(0, P0, Q0))
    robot.advance(1.05)
    assert not robot.valid  # due at 1.1
    robot.advance(1.1)
    assert robot.valid and np.array_equal(robot.p_FS, P0)
    robot.command(1.1, _chaser(1, P0, Q1))
    robot.advance(1.2)
    assert np.array_equal(robot.q_FS, Q0)  # not before 1.2
    robot.advance(1.2 + 0.3)
    angle = _quaternion_angle(Q0, robot.q_FS)
    assert 0.5 * (0.3 - 2 * STEP) <= angle <= 0.5 * 0.3 + 1e-12
    robot.advance(2.0)
    assert np.array_equal(robot.q_FS, Q1)


def test_target_script_csv(tmp_path):
    path = tmp_path / "target.csv"
    path.write_text("# scripted target\ntime,x,y,z\n0.0, 1.0, 0.0, 1.5\n2.0, 3.0, -2.0, 1.5\n")
    script = TargetScript.load(path)
    assert np.array_equal(script.at(-1.0), [1.0, 0.0, 1.5])
    assert np.allclose(script.at(0.5), [1.5, -0.5, 1.5], rtol=0, atol=1e-15)
    assert np.array_equal(script.at(9.0), [3.0, -2.0, 1.5])
    path.write_text("0,1,2\n")
    with pytest.raises(ValueError, match="4 values"):
        TargetScript.load(path)
