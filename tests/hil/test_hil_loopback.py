"""`saros hil` in real time against `saros epos-mock` on 127.0.0.1: real
sockets, real processes started through the `saros` command, every loop
bounded in count and time."""

import csv
import io
import math
import re
import shlex
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from saros_drake.config import ConfigError
from saros_drake.hil.diagram import HilLink
from saros_drake.hil.prediction import run_against_the_emulator
from saros_drake.hil.receiver import VERDICTS, AlertPrinter
from saros_drake.hil.record import RECORD_FILE, RecordedLink
from saros_drake.hil.replay import prepare_replay, replay_run
from saros_drake.hil.run import hil_config, run_hil, write_link_record
from saros_drake.hil.sockets import free_udp_port
from saros_drake.outputs.log_files import write_log
from saros_drake.scenarios import resolve_scenario

README = Path(__file__).resolve().parents[2] / "README.md"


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


def _assert_kept_pace(timing) -> None:
    """The run took as long as it simulated, never less; where the host let
    the loop keep every slot, it ended within 50 ms of its last one (a 1.6 s
    run once ended 3.7 ms late: a real-time factor of 0.9977). Where the
    host stalled it, it ends as late as the host's last stall: in CI,
    beside other work, a 1.6 s run missed 203 of 401 slots and ended 0.33 s
    late. That a stall is skipped and the run ends on its last slot is
    judged with a fake clock (tests/hil/test_link_systems.py), the factor
    itself by `saros bench hil`."""
    assert timing.sim_time <= timing.wall_time + 1e-3
    overrun = timing.wall_time - timing.sim_time
    if not _host_stalled(timing):
        assert overrun < 0.05, timing
    else:
        # A stall past the run's last slot has no slots left to skip (this
        # VM once held one cycle's compute for 2 s: a 1.6 s run ended 3.8 s
        # late). Only a hang would be the loop's (the reports are waited
        # for 1 s at most).
        assert overrun < 30.0, timing


def _host_stalled(timing) -> bool:
    """Whether the host held the loop up: a slot skipped, or a datagram out
    a period or more after its slot."""
    return timing.cycles_missed > 0 or timing.lateness_max >= timing.period


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as stream:
        return list(csv.DictReader(stream))


def _open(config, alerts=None, **fields):
    """The config with ``fields`` set and its link, opened here so that a
    test knows its sockets before the run (and can catch the alerts)."""
    config = hil_config(config, **fields)
    link = HilLink.open(config)
    if alerts is not None:
        link.alerts = AlertPrinter(stream=alerts)
    return config, link


def _run(config, link, **kwargs):
    try:
        return run_hil(config, link=link, **kwargs)
    finally:
        link.close()


def _go_at(process: subprocess.Popen, at_cycle: int):
    """A stall hook for run_hil that tells ``process`` (an attacker script
    waiting on its stdin) to start at cycle ``at_cycle`` of the loop, or at
    the first cycle after it if a stall of the host skipped that one."""
    told = []

    def go(cycle):
        if cycle >= at_cycle and not told:
            told.append(cycle)
            process.stdin.write("go\n")
            process.stdin.flush()

    return go


def _kernel_drops(port: int) -> int:
    """The datagrams the kernel dropped (receive buffer full) for the UDP
    socket bound to 127.0.0.1:``port``: /proc/net/udp's last column."""
    local = f"0100007F:{port:04X}"
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[1] == local:
            return int(fields[-1])
    raise AssertionError(f"no UDP socket on 127.0.0.1:{port} in /proc/net/udp")


def _readme_commands() -> list[str]:
    """The commands of the README's "Hardware in the loop" block, without
    their comments and the shell's trailing '&'."""
    text = README.read_text()
    section = text[text.index("## Hardware in the loop") :]
    block = section.split("\n\n")[1]
    return [line.split("#")[0].strip().rstrip("&").strip() for line in block.splitlines()]


def test_five_seconds_against_the_emulator(epos_mock):
    mock = epos_mock()
    hil = run_hil(_reach_config(5.0), epos=mock.epos)
    stats = mock.stop()
    expected = 5.0 * 250 + 1
    # Every cycle is sent or counted missed; how few are missed is timing,
    # measured by `saros bench hil`: this shared machine stalls (1226 of
    # 1251 sent once, on drake 1.58 beside other work), so the test only
    # asks that the loop kept up, where the host let it: one whose work on
    # a cycle (the simulation's advance and the publish) took more than
    # three quarters of the period at the median misses cycles however the
    # loop paces (this VM, on a day it ran 3.5-4x slower than usual: 2.6-3
    # ms of the 4 ms idle; beside other work, one run missed 877 of 1251).
    assert hil.timing.cycles_sent + hil.timing.cycles_missed == expected
    if hil.timing.compute_p50 < 0.75 * hil.timing.period:
        assert hil.timing.cycles_missed <= 0.1 * expected, hil.timing.lines()
    assert hil.sent.sent == hil.timing.cycles_sent and hil.sent.error_count == 0
    _assert_kept_pace(hil.timing)
    # The emulator saw every datagram, in order, and logged each one.
    assert int(stats["received"]) == hil.sent.sent
    assert int(stats["accepted"]) == hil.sent.sent
    assert int(stats["sequence_gaps"]) == 0 and int(stats["duplicates"]) == 0
    assert int(stats["rejected_non_finite"]) == 0  # no NaN ever on the wire
    rows = _rows(mock.log)
    assert len(rows) == hil.sent.sent
    sequences = [int(row["sequence"]) for row in rows]
    assert sequences == list(range(hil.sent.sent))
    # It answered to the socket the chaser states came from, and that socket
    # took its target states (~50 Hz) back: no port was agreed on.
    assert stats["reply"] == stats["peer"] == rows[0]["sender"]
    assert hil.receiver.accepted > 0.9 * 50 * 5.0
    assert sum(hil.receiver.rejected.values()) == 0 and not hil.receiver.alerts
    print("\n" + "\n".join(hil.summary_lines()))


def _aborted_on_misses(completed: subprocess.CompletedProcess) -> bool:
    """Whether a ``saros hil`` run aborted on consecutive deadline misses
    (exit 3): a stall of the host, which its default miss policy must end."""
    return completed.returncode == 3 and "consecutive deadline misses" in completed.stdout


def _readme_session(cwd: Path, saros: list[str], emulator: str, run: str):
    """The README's two commands in ``cwd``: the emulator, then the run
    (ended at 40 s: Test 6 has the arm at rest within 1 mm of the handle
    from ~30 s; its full 90 s would only hold it there)."""
    cwd.mkdir()
    mock = subprocess.Popen(
        [*saros, *shlex.split(emulator)[1:]],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert "listening on 127.0.0.1:25000" in mock.stderr.readline()
        return subprocess.run(
            [*saros, *shlex.split(run)[1:], "--duration", "40", "--out", "run", "--no-replay"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        mock.terminate()
        mock.communicate(timeout=10)


def test_the_readme_commands_reach_the_target(tmp_path, saros):
    emulator, run = _readme_commands()
    assert emulator == "saros epos-mock"
    assert run == "saros hil test6"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind(("127.0.0.1", 25000))
        except OSError:
            pytest.skip("127.0.0.1:25000, the README's port, is in use by another process")
    # As typed, so with the default miss policy: 100 consecutive deadline
    # misses abort, as KUKA RSI does. A shared VM once stalled the run for
    # 0.66 s (166 cycles, under SCHED_FIFO) at t = 36 s, and the run aborted
    # as it must (exit 3, its files written); such a stall of the host, and
    # only that, gets the commands a second session.
    for attempt in (1, 2):
        cwd = tmp_path / f"session{attempt}"
        hil = _readme_session(cwd, saros, emulator, run)
        print(hil.stdout)
        if not _aborted_on_misses(hil) or attempt == 2:
            break
        assert (cwd / "run" / "protocol.md").stat().st_size > 0
        assert (cwd / "run" / "timing.csv").stat().st_size > 0
    assert "Traceback" not in hil.stderr, hil.stderr
    assert hil.returncode == 0, hil.stdout + hil.stderr
    assert "pass target reached" in hil.stdout and "PASS: outputs in" in hil.stdout
    assert "OPEN LOOP" not in hil.stderr
    # The emulator's log went into a run folder of its own, not into the
    # current directory.
    (log,) = (cwd / "runs").glob("epos-mock-*/epos_mock_log.csv")
    assert log.stat().st_size > 0
    assert sorted(p.name for p in cwd.iterdir()) == ["run", "runs"]


def test_sigint_stops_a_hil_run_at_the_next_cycle_with_its_files(tmp_path, saros, epos_mock):
    """Ctrl-C during ``saros hil``: the facility gets its ABORTING datagram,
    the run's files are written (the protocol INTERRUPTED where it stopped)
    and the exit code is 130."""
    mock = epos_mock()
    out = tmp_path / "run"
    # The signal's, not a stall's: a run of misses on a busy host would
    # abort the run (exit 3) before it came.
    hil = subprocess.Popen(
        [*saros, "hil", "test6", "--epos", mock.epos, "--out", str(out), "--no-replay"]
        + ["--set", "hil.miss_policy=warn"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # The output folder is made once the link is open, just before the
        # run is built (~1 s, 1.8 s on a slow VM) and started.
        waited = time.monotonic() + 60.0
        while not out.exists() and hil.poll() is None and time.monotonic() < waited:
            time.sleep(0.05)
        time.sleep(3.0)  # well into the run
        hil.send_signal(signal.SIGINT)
        stdout, stderr = hil.communicate(timeout=60)
    finally:
        if hil.poll() is None:
            hil.kill()
            hil.communicate()
    assert hil.returncode == 130, stdout + stderr
    assert "Traceback" not in stderr
    protocol = (out / "protocol.md").read_text()
    reached = float(re.search(r"\*\*Run:\*\* INTERRUPTED at t = ([0-9.]+) s of 90 s", protocol)[1])
    assert 0.0 < reached < 20.0
    assert np.load(out / "log.npz")["time"][-1] == pytest.approx(reached, abs=0.2)
    for name in ("timing.csv", RECORD_FILE, "log.csv"):
        assert (out / name).stat().st_size > 0, name
    assert "| not evaluated |" in protocol


@pytest.mark.parametrize(
    "fault, counter",
    [
        ("--drop", "lost"),
        ("--duplicate", "duplicate"),
        ("--reorder", "out_of_order"),
        ("--corrupt", "crc"),
    ],
)
def test_emulator_faults_are_counted_exactly(epos_mock, fault, counter):
    # The emulator stops first, so that the receiver sees all it sent. It
    # sends once the run's first chaser state arrives, after the run is
    # built: 4 s leave 2 s and 28 faults even when building takes 2 s (on a
    # slow VM it took 1.8 s, and 2.5 s left 10).
    mock = epos_mock(fault, "7", "--rate", "100", "--duration", "4.0")
    hil = run_hil(_reach_config(5.0), epos=mock.epos)
    stats = mock.stop(interrupt=False)
    # faults_* counts what went on the wire (a state still held back at the
    # stop is in held_at_stop, not in faults_reorder).
    injected = int(stats[f"faults_{fault[2:]}"])
    if counter == "lost":
        # A drop is seen as a gap only when a later state arrives.
        newest = hil.receiver.newest
        injected = sum(1 for s in range(newest + 1) if (s + 1) % 7 == 0)
        measured = hil.receiver.lost
    else:
        measured = hil.receiver.rejected[counter]
    assert injected > 10
    assert measured == injected, (fault, stats, hil.receiver)


def test_a_silent_facility_rests_the_arm_and_valid_data_resumes(epos_mock):
    config = _reach_config(9.0)
    config.scenario.log_period = 1.0 / 32.0
    # The silence starts 1.2 s after the run's first chaser state (however
    # long the run took to build): at run time ~1.2 s.
    mock = epos_mock("--rate", "100", "--silent-after", "1.2", "--silent-for", "5.0")
    hil = run_hil(config, epos=mock.epos)
    mock.stop()
    log = hil.result.log
    t = log["time"]
    v = np.abs(log["desired_joint_velocities"]).max(axis=1)
    assert v[(t > 1.0) & (t < 1.5)].max() > 0.01  # reaching
    # Stale 0.25 s after the facility went quiet; the brake from 0.1 rad/s
    # takes v/a + a/j = 2.5 s within the ruckig limits, then rest.
    assert v[(t > 4.6) & (t < 5.6)].max() < 1e-12  # at rest (to rounding of the plan)
    # The brake is planned within ruckig's limits: at the generator's samples
    # (between them the servo's reference is the quintic through them, whose
    # acceleration may pass the plan's by < 1 %), and the plant follows.
    limits = config.joint_trajectory
    period = limits.period
    ticks = np.isclose(t / period, np.round(t / period), atol=1e-9)
    v_d = log["desired_joint_velocities"][ticks]
    a_d = log["desired_joint_accelerations"][ticks]
    assert (np.abs(v_d) / np.asarray(limits.max_velocity)).max() <= 1.0001
    assert (np.abs(a_d) / np.asarray(limits.max_acceleration)).max() <= 1.0001
    jerk = np.diff(a_d, axis=0) / np.diff(t[ticks])[:, None]
    assert (np.abs(jerk) / np.asarray(limits.max_jerk)).max() <= 1.0001
    assert log["joint_acceleration_limit_ratio"].max() <= 1.05
    # The silence was reported once, and the loop's closing again.
    silence = [a for a in hil.receiver.alerts if "OPEN LOOP" in a]
    assert len(silence) == 1 and "nothing arrived" in silence[0]
    (again,) = [a for a in hil.receiver.alerts if "valid target states again" in a]
    # Moving again once data is back: at ~6.2 s, or later if the emulator
    # itself was stalled (a busy host's).
    back = float(re.match(r"t = ([0-9.]+) s", again)[1])
    assert v[t > back].max() > 0.01


class _Recorder(io.StringIO):
    """A stream that notes when each line was written."""

    def __init__(self):
        super().__init__()
        self.times = []

    def write(self, text):
        if text.strip():
            self.times.append(time.monotonic())
        return super().write(text)


def test_no_facility_is_reported_at_once_and_the_run_does_not_pass():
    stream = _Recorder()
    # Nothing listens where the chaser states go.
    config, link = _open(_reach_config(1.6), stream, epos_address=f"127.0.0.1:{free_udp_port()}")
    started = []
    wall = time.monotonic()
    hil = _run(
        config, link, stall=lambda cycle: started.append(time.monotonic()) if cycle == 0 else None
    )
    wall = time.monotonic() - wall
    # Every cycle sent or (on a machine stall) skipped; every send counted
    # (refused, with nobody listening), and nothing blocked.
    assert hil.timing.cycles_sent + hil.timing.cycles_missed == 401
    assert hil.sent.sent + hil.sent.error_count == hil.timing.cycles_sent
    _assert_kept_pace(hil.timing)
    stalled = _host_stalled(hil.timing)
    if not stalled:
        assert wall < 6.0  # building, 1.6 s of run, closing
    # One line at 1 s (the alerts are printed every 0.1 s), what to check.
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "OPEN LOOP" in lines[0] and "nothing arrived on" in lines[0]
    print(f"\nopen loop reported {stream.times[0] - started[0]:.3f} s after the start")
    # At 1 s, or (the host stalled) at least while the run went on.
    late = hil.timing.wall_time if stalled else 0.3
    assert 1.0 <= stream.times[0] - started[0] <= 1.0 + late
    # The run never had facility data: it does not pass.
    assert "no target state from the facility" in hil.result.error
    assert not hil.result.passed


def test_saros_hil_without_a_facility_says_so_and_exits_1(tmp_path, saros):
    out = tmp_path / "run"
    run = subprocess.run(
        [
            *saros,
            "hil",
            "test6",
            "--epos",
            f"127.0.0.1:{free_udp_port()}",
            "--duration",
            "1.5",
            "--out",
            str(out),
            "--no-replay",
            # Open loop's exit code, not a stall's (3, a run of misses).
            "--set",
            "hil.miss_policy=warn",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 1, run.stdout + run.stderr
    assert "Traceback" not in run.stderr
    (alert,) = run.stderr.splitlines()
    assert alert.startswith("saros hil: t = 1.0") and "OPEN LOOP" in alert, alert
    assert "FATAL" in run.stdout and "ran open loop" in run.stdout
    protocol = (out / "protocol.md").read_text()
    assert "OPEN LOOP" in protocol and "[x] Fail" in protocol
    assert "\n  miss_policy: warn\n" in protocol  # the --set, in the run's scenario


def test_a_200_ms_stall_is_skipped_without_a_burst(epos_mock):
    mock = epos_mock()

    def stall(cycle):
        if cycle == 300:
            time.sleep(0.2)

    hil = run_hil(_reach_config(2.0), epos=mock.epos, stall=stall)
    mock.stop()
    assert hil.timing.cycles_missed >= 49  # the 200 ms, and what catching up took
    assert hil.timing.cycles_missed + hil.timing.cycles_sent == 501
    # At the sender: one datagram per 4 ms slot at most, each sent within its
    # slot, so a 20 ms window can hold 6 (5 slots and part of a sixth).
    sent = hil.cycles["sent"]
    sent_windows = [np.sum((sent >= t0) & (sent < t0 + 0.020)) for t0 in sent]
    # At the emulator the same datagrams, by the send stamps they carry: when
    # they went on the wire. (Its receive times are its own scheduling: a
    # busy host bunched 9 into 20 ms once.)
    received = np.array([float(row["send_time"]) for row in _rows(mock.log)])
    windows = [np.sum((received >= t0) & (received < t0 + 0.020)) for t0 in received]
    print(
        f"\nstall: {hil.timing.cycles_missed} cycles skipped; at most {max(sent_windows)} "
        f"datagrams sent and {max(windows)} stamped in any 20 ms at the emulator"
    )
    assert max(sent_windows) <= 6 and max(windows) <= 6
    assert len(received) == hil.sent.sent  # nothing queued up and lost either


_STEERER = textwrap.dedent(
    """
    import socket, sys, time
    import numpy as np
    from saros_drake.hil.wire import TargetState, pack
    host, port, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    print(sock.getsockname()[1], flush=True)
    sys.stdin.readline()  # go
    start = time.monotonic()
    for i in range(count):  # well-formed, plausible, newer: only the port is wrong
        p = np.array([1.8, 0.3, 1.5])
        sock.sendto(pack(TargetState(i + 10, 0.0, time.monotonic(), p, False)), (host, port))
        time.sleep(max(0.0, start + (i + 1) / 2000.0 - time.monotonic()))
    """
)


def test_a_foreign_sender_cannot_steer_the_arm(epos_mock, tmp_path):
    """The issue's attack: well-formed target states from another port of
    the facility's host, during a run, at 2 kHz: none accepted, each counted,
    one line printed at once."""
    script = tmp_path / "steerer.py"
    script.write_text(_STEERER)
    stream = _Recorder()
    mock = epos_mock("--rate", "100", "--duration", "3.0")
    config, link = _open(_reach_config(4.0), stream, epos_address=mock.epos)
    steerer = subprocess.Popen(
        [sys.executable, str(script), "127.0.0.1", str(link.receiver.address[1]), "5000"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        foreign_port = int(steerer.stdout.readline())

        start_steering = _go_at(steerer, 100)

        hil = run_hil(config, link=link, stall=start_steering)
        dropped = _kernel_drops(link.receiver.address[1])  # before the socket closes
        steerer.wait(timeout=20)
    finally:
        link.close()
        if steerer.poll() is None:
            steerer.kill()
    stats = mock.stop(interrupt=False)
    receiver = hil.receiver
    assert steerer.returncode == 0
    genuine = int(stats["datagrams_sent"])
    assert sum(receiver.rejected.values()) == receiver.rejected["foreign"]
    # Every datagram accepted, rejected, or dropped by the kernel (its
    # receive buffer full in a stall of the host of 0.5 s or more; which
    # ones is unknown, so then only the sum is exact).
    assert receiver.accepted + receiver.rejected["foreign"] + dropped == genuine + 5000
    if not dropped:
        assert receiver.rejected["foreign"] == 5000
        assert receiver.accepted == genuine  # every genuine one
    # The arm's target never left the facility's point.
    targets = hil.result.log["target_position_W"]
    np.testing.assert_array_equal(targets, np.tile([1.8, 0.0, 1.5], (len(targets), 1)))
    # (The emulator stopped before the run did: its silence is reported too.)
    lines = stream.getvalue().splitlines()
    (line,) = [line for line in lines if "the configured peer is" in line]
    assert f"127.0.0.1:{foreign_port}" in line and "--peer 127.0.0.1" in line, line
    _assert_kept_pace(hil.timing)
    assert not hil.timing.aborted


_FUZZER = textwrap.dedent(
    """
    import random, socket, struct, sys, time, zlib
    import numpy as np
    from saros_drake.hil.wire import TargetState, pack
    target, peer_port, foreign_port = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    deadline = float(sys.argv[4])  # s after the go: the run must still be reading
    # 20 000 fuzzed datagrams (2 500 of each kind) and 400 replays, a
    # genuine state with its three attacks after every 40 (100 Hz): 5.1 s.
    # Not a flood: a busy 2-core machine's receiver judges ~8 000 a second
    # beside the fuzzer (measured), and one it cannot read in time is a
    # speed figure, not a rejection to count.
    FUZZED, BATCH = 20_000, 40
    rng = random.Random(7)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); peer.bind(("127.0.0.1", peer_port))
    foreign = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    foreign.bind(("127.0.0.1", foreign_port))
    HANDLE = np.array([1.8, 0.0, 1.5])
    def valid(seq, p=HANDLE, t=0.0):
        return pack(TargetState(seq, 0.0, t, np.asarray(p, dtype=float), False))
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
    sent = dict.fromkeys(("fuzz", "foreign", "genuine", "far", "absurd", "fast"), 0)
    fuzzed = [fuzz(i) for i in range(FUZZED)]
    replays = [fuzzed[rng.randrange(len(fuzzed))] for _ in range(FUZZED // 50)]
    send = lambda sock, datagram, kind: (sock.sendto(datagram, ("127.0.0.1", target)),
                                         sent.__setitem__(kind, sent[kind] + 1))
    sys.stdin.readline()  # go: the run is under way
    start = time.monotonic()
    batch = 0
    sequence = 0
    for i, datagram in enumerate(fuzzed + replays):
        send(peer, datagram, "fuzz")
        if i % 10 == 0 and i < FUZZED:
            send(foreign, valid(i), "foreign")
        if i % BATCH == BATCH - 1:  # ~4 500 datagrams per second
            if time.monotonic() - start > deadline:
                break
            # The peer's genuine stream at ~100 Hz, and around each genuine
            # state three attacks from the peer's own address: the next
            # number with a point 1 m away (too fast), a number 10^9 (then
            # 2^31 - 1) ahead, never two consecutive ones, and a point 1e30 m
            # away (outside the workspace).
            now = time.monotonic()
            if sequence > 0:  # the attacks need a stream to attack
                send(peer, valid(sequence, HANDLE + [0, 1.0, 0], now), "fast")
                ahead = 10**9 + 3 * batch if batch % 2 else 2**31 - 1 - 3 * batch
                send(peer, valid((sequence + ahead) % 2**32, HANDLE, now), "far")
                send(peer, valid(sequence, [1e30, 0, 0], now), "absurd")
            send(peer, valid(sequence, HANDLE, now), "genuine")
            sequence += 1
            batch += 1
            time.sleep(max(0.0, start + batch * 0.01 - time.monotonic()))
    print(" ".join(f"{k}={v}" for k, v in sent.items()))
    """
)


#: How long the fuzzer sends, from the run's start (the run lasts 8 s).
FUZZ_SECONDS = 6.0


def test_fuzzed_foreign_and_forged_datagrams_are_all_rejected_and_counted(tmp_path):
    """The fuzzer is the peer: up to 20 000 fuzzed datagrams and replays of
    them, 2 000 well-formed ones from a foreign port, and, around a genuine
    stream, the far-ahead-sequence, absurd-target and too-fast attacks from
    the peer's own address. Exactly the genuine stream is accepted; every
    other datagram is counted, each attack under its own kind.

    The fuzzer stops sending FUZZ_SECONDS into the 8 s run, whatever it has
    sent by then (all of it, in 5.1 s, unless the machine is slower than
    that): what is judged is every datagram sent while the run reads, not
    the machine's speed."""
    listen, peer_port, foreign_port = free_udp_port(), free_udp_port(), free_udp_port()
    script = tmp_path / "fuzzer.py"
    script.write_text(_FUZZER)
    # The chaser states go to a port nobody reads; the fuzzer is the peer,
    # and starts when the run does (its receiving socket bound before).
    config, link = _open(
        _reach_config(8.0),
        io.StringIO(),
        epos_address=f"127.0.0.1:{free_udp_port()}",
        listen_address=f"127.0.0.1:{listen}",
        peer=f"127.0.0.1:{peer_port}",
    )
    fuzzer = subprocess.Popen(
        [
            sys.executable,
            str(script),
            str(listen),
            str(peer_port),
            str(foreign_port),
            str(FUZZ_SECONDS),
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )

    go = _go_at(fuzzer, 0)

    try:
        hil = run_hil(config, link=link, stall=go)
        dropped = _kernel_drops(listen)  # before the socket closes
        out, err = fuzzer.communicate(timeout=60)
    finally:
        link.close()
        if fuzzer.poll() is None:
            fuzzer.kill()
    assert fuzzer.returncode == 0, err
    sent = {k: int(v) for k, v in (item.split("=") for item in out.split())}
    assert sent["fuzz"] >= 10_000 and sent["foreign"] >= 1_000 and sent["genuine"] > 250
    assert sent["fast"] == sent["far"] == sent["absurd"] == sent["genuine"] - 1
    state = hil.receiver
    print(
        f"\nfuzz: sent {sent}; accepted {state.accepted}; rejected "
        f"{ {k: v for k, v in state.rejected.items() if v} }; dropped by the kernel "
        f"{dropped}; real-time factor {hil.timing.realtime_factor:.5f}"
    )
    # Every datagram is accepted, counted as rejected, or was dropped by the
    # kernel: ~4400 a second fill the receive buffer (1 MB asked; it held
    # ~2500 of these measured) within a stall of the host longer than ~0.5
    # s, and which ones it dropped is unknown, so then only the sum is exact.
    assert state.accepted + sum(state.rejected.values()) + dropped == sum(sent.values())
    if dropped:
        return
    assert state.accepted == sent["genuine"] and state.lost == 0
    assert state.rejected["foreign"] == sent["foreign"]
    assert state.rejected["too_fast"] == sent["fast"]
    assert state.rejected["sequence_jump"] == sent["far"]
    assert state.rejected["outside_workspace"] == sent["absurd"]
    wire = ("size", "magic", "version", "type", "crc", "non_finite", "field")
    assert sum(state.rejected[kind] for kind in wire) == sent["fuzz"]
    assert sum(state.rejected.values()) == sum(sent.values()) - sent["genuine"]
    assert state.resynchronized == 0
    np.testing.assert_allclose(hil.result.log["target_position_W"][-1], [1.8, 0.0, 1.5])
    _assert_kept_pace(hil.timing)
    assert not math.isnan(hil.timing.lateness_p99)


_FORGER = textwrap.dedent(
    """
    import socket, sys, time
    import numpy as np
    from saros_drake.hil.auth import Signer
    from saros_drake.hil.wire import TargetState, pack
    port, count = int(sys.argv[1]), int(sys.argv[2])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sign = Signer(b"not the key, but long enough for one" * 2)
    sys.stdin.readline()  # go
    for i in range(count):  # newer, plausible, signed: with the wrong key
        p = np.array([1.8, 0.3, 1.5])
        datagram = sign(pack(TargetState(10**6 + i, 0.0, time.monotonic(), p, False)))
        sock.sendto(datagram, ("127.0.0.1", port))
        time.sleep(0.0002)
    """
)


def test_with_a_key_the_loop_closes_and_forgeries_are_counted(epos_mock, tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text("0123456789abcdef" * 4 + "\n")
    script = tmp_path / "forger.py"
    script.write_text(_FORGER)
    # The emulator stops 1 s before the run ends (so every state it sent
    # arrived while the run listened); its 3 s leave 2.5 s to build the run.
    mock = epos_mock("--rate", "100", "--duration", "3.0", "--key-file", str(key_file))
    # Any port of 127.0.0.1 is let through the address check, so that the
    # forgeries meet the signature check.
    config, link = _open(
        _reach_config(4.0),
        io.StringIO(),
        epos_address=mock.epos,
        peer="127.0.0.1",
        key_file=str(key_file),
    )
    forger = subprocess.Popen(
        [sys.executable, str(script), str(link.receiver.address[1]), "2000"],
        stdin=subprocess.PIPE,
        text=True,
    )

    go = _go_at(forger, 50)

    try:
        hil = _run(config, link, stall=go)
        forger.wait(timeout=20)
    finally:
        if forger.poll() is None:
            forger.kill()
    stats = mock.stop(interrupt=False)
    assert int(stats["accepted"]) == int(stats["received"]) > 0  # our chaser states, signed
    receiver = hil.receiver
    assert receiver.accepted == int(stats["datagrams_sent"]) > 50
    assert receiver.rejected["signature"] == 2000
    assert sum(receiver.rejected.values()) == 2000
    targets = hil.result.log["target_position_W"]
    np.testing.assert_array_equal(targets, np.tile([1.8, 0.0, 1.5], (len(targets), 1)))


# --------------------------------------------------------------------------
# Record and replay; the loop's delay and the predictor

#: Every fault the emulator injects on the target states but corruption.
FAULTS = ("--drop", "7", "--duplicate", "5", "--delay", "11:0.006", "--reorder", "13")


def _compare_logs(original: Path, replayed: Path) -> dict[str, float]:
    """max |Δ| of every signal of two log.npz files (the same signals)."""
    with np.load(original) as a, np.load(replayed) as b:
        assert sorted(a.files) == sorted(b.files)
        return {name: float(np.max(np.abs(a[name] - b[name]), initial=0.0)) for name in a.files}


def test_a_run_with_faults_is_replayed_offline_exactly(epos_mock, tmp_path, saros):
    """saros hil against an emulator dropping, duplicating, delaying and
    reordering target states; saros replay of its folder reproduces every
    logged signal within 1e-9, with the same verdict."""
    # saros hil with its default miss policy: a stall of this shared VM once
    # aborted it (130 consecutive misses, exit 3), as the policy must; such a
    # run, and only that, gets a second session with an emulator of its own.
    for attempt in (1, 2):
        mock = epos_mock("--rate", "250", "--latency", "0.01", *FAULTS)
        run = tmp_path / f"run{attempt}"
        hil = subprocess.run(
            [*saros, "hil", "test6", "--epos", mock.epos, "--duration", "3", "--out", str(run)]
            + ["--no-replay"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        stats = mock.stop()
        if not _aborted_on_misses(hil):
            break
    assert "Traceback" not in hil.stderr and hil.returncode in (0, 1), hil.stdout + hil.stderr
    for fault in ("drop", "duplicate", "delay", "reorder"):
        assert int(stats[f"faults_{fault}"]) >= 5, stats
    # The record kept every datagram, each with the receiver's verdict.
    record = RecordedLink.load(run / RECORD_FILE)
    verdicts = record["in_verdict"].tolist()  # (it went on sending after the run)
    assert -1 not in verdicts and verdicts.count(0) > 300
    assert verdicts.count(VERDICTS["duplicate"]) >= 20
    assert verdicts.count(VERDICTS["out_of_order"]) >= 5
    assert len(record["out_size"]) == int(stats["received"])
    replay = subprocess.run(
        [*saros, "replay", str(run), "--out", str(tmp_path / "replay"), "--no-replay"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    print(replay.stdout)
    assert "Traceback" not in replay.stderr, replay.stderr
    assert "REPRODUCED" in replay.stdout and "NOT REPRODUCED" not in replay.stdout
    assert replay.returncode == hil.returncode  # the same verdict of the same run
    differences = _compare_logs(run / "log.npz", tmp_path / "replay" / "log.npz")
    print(f"max |Δ| over {len(differences)} signals: {max(differences.values()):.3g}")
    assert max(differences.values()) <= 1e-9, differences
    protocol = (tmp_path / "replay" / "protocol.md").read_text()
    assert "Replay of a HIL run" in protocol and "REPRODUCED" in protocol
    # The run's protocol and timing.csv say the loop's delay: 10 ms of
    # latency, the wait for our next cycle (< 4 ms), the emulator's grid.
    text = (run / "protocol.md").read_text()
    (line,) = [row for row in text.splitlines() if row.startswith("| round-trip delay")]
    p50 = float(line.split("|")[2].split("/")[0])
    assert 10.0 <= p50 <= 16.0, line
    rows = _rows(run / "timing.csv")
    delays = [float(row["round_trip_s"]) for row in rows if row["round_trip_s"]]
    assert len(delays) > 0.9 * len(rows) and 0.010 <= np.median(delays) <= 0.016


def test_a_signed_run_with_a_stall_is_replayed_exactly(epos_mock, tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text("fedcba9876543210" * 4 + "\n")
    mock = epos_mock(
        "--rate", "100", "--key-file", str(key_file), "--drop", "9", "--duplicate", "4"
    )
    config, link = _open(
        _reach_config(3.0), io.StringIO(), epos_address=mock.epos, key_file=str(key_file)
    )

    def stall(cycle):
        if cycle == 250:
            time.sleep(0.15)

    hil = _run(config, link, stall=stall)
    mock.stop()
    assert hil.timing.cycles_missed >= 30 and hil.receiver.accepted > 100
    run = tmp_path / "run"
    run.mkdir()
    write_log(hil.result.log, run)
    write_link_record(hil, run / RECORD_FILE)
    replay = replay_run(run)
    print("\n" + "\n".join(replay.lines()))
    assert replay.reproduced and replay.max_difference <= 1e-9
    assert replay.chaser_states == hil.sent.sent and replay.verdicts_differing == 0
    for name, values in hil.result.log.items():
        assert np.max(np.abs(replay.result.log[name] - values), initial=0.0) <= 1e-9, name
    with pytest.raises(ConfigError, match="signed"):
        prepare_replay(run, key_file=str(tmp_path / "no-such-key"))


def _prediction_verdicts(without, with_) -> dict[str, bool]:
    # 20 ms of latency, the wait for our next cycle (< 4 ms), the grid (1 ms).
    verdicts = {
        f"round trip p50 and samples, {run.prediction and 'with' or 'without'}": (
            0.020 <= run.round_trip_p50 <= 0.026 and run.samples >= 90
        )
        for run in (without, with_)
    }
    # Measured 20-120x on a quiet host, 6-8x with three busy processes.
    verdicts["target error 3x smaller"] = with_.target_rms * 3 <= without.target_rms
    # The arm follows the better target: the loop's part of its error is
    # measured 8-30x smaller; a stall once left it only 1.1x (0.37 against
    # 0.41 mm).
    verdicts["arm's loop error smaller"] = with_.arm_loop_rms < without.arm_loop_rms
    verdicts["arm's error smaller"] = with_.arm_rms < without.arm_rms
    return verdicts


def test_the_predictor_takes_the_loop_delay_out_of_the_arms_target():
    """The shorter form of `saros bench hil --prediction`: 4 s of motion at
    1 cm/s against 20 ms of latency, with and without the predictor.

    A stall of this shared VM (it steals whole tenths of a second now and
    then) puts millimetres into either run's error, or 0.36 s into its
    round trip: a pair of runs is judged as a whole, and up to three pairs
    are run. A predictor that does not take the delay out fails all three;
    the figures are `saros bench hil --prediction`'s."""
    tries = []
    for _ in range(3):
        without = run_against_the_emulator(False, 4.0)
        with_ = run_against_the_emulator(True, 4.0)
        print("\n" + "\n".join(without.lines() + with_.lines()))
        verdicts = _prediction_verdicts(without, with_)
        tries.append([name for name, passed in verdicts.items() if not passed])
        if not tries[-1]:
            return
    pytest.fail(f"every pair of runs failed: {tries}")


def test_an_aborted_run_is_replayed_to_the_same_abort(epos_mock, tmp_path):
    mock = epos_mock()
    config = _reach_config(3.0)
    config.hil.miss_policy, config.hil.abort_after_misses = "abort", 10
    hil = run_hil(config, epos=mock.epos, stall=lambda c: time.sleep(0.2) if c == 200 else None)
    mock.stop()
    assert hil.timing.aborted and hil.result.sim_time < 1.5
    run = tmp_path / "run"
    run.mkdir()
    write_log(hil.result.log, run)
    write_link_record(hil, run / RECORD_FILE)
    replay = replay_run(run)
    assert replay.reproduced, replay.lines()
    assert replay.result.stopped == hil.result.stopped and replay.result.error == hil.result.error
    assert replay.result.sim_time == hil.result.sim_time
    assert replay.chaser_states == hil.sent.sent  # the last one flagged ABORTING too
