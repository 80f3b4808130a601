"""The EPOS publisher, receiver, safety supervisor and pacing, each alone,
with fake sockets and a fake clock: exact, fast, deterministic."""

import io
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from saros_drake.config import HilConfig
from saros_drake.hil.publisher import EposPublisher, LinkFlags
from saros_drake.hil.realtime import DeadlineMonitor, run_ahead, run_paced
from saros_drake.hil.receiver import REJECTION_KINDS, AlertPrinter, EposReceiver, LinkRules
from saros_drake.hil.safety import SafetySupervisor
from saros_drake.hil.wire import ChaserState, Status, TargetState, pack, unpack
from saros_drake.kinematics import rotation_from_attitude_angles

PERIOD = 1.0 / 250.0


class FakeSender:
    def __init__(self):
        self.datagrams = []
        self.last_sent_at = math.nan
        self.next_sequence = 0

    def send(self, datagram):
        self.datagrams.append(datagram)
        self.next_sequence += 1
        return True


class FakeSocket:
    """What the receiver reads through: (datagram, sender) pairs put in
    ``waiting``, read at the simulated time of the update, as the record
    does; chaser state s "sent" at s/1000 s."""

    address = ("127.0.0.1", 40001)

    def __init__(self):
        self.waiting = []
        self.verdicts = []

    def drain(self, sim_time, limit=1024):
        out, self.waiting = self.waiting[:limit], self.waiting[limit:]
        return 0, [(data, address, sim_time, -1) for data, address in out]

    def judged(self, index, verdict, round_trip):
        self.verdicts.append((verdict, round_trip))

    def sent_at(self, sequence):
        return sequence / 1000.0


def _publisher(config=None):
    config = config or HilConfig()
    sender = FakeSender()
    publisher = EposPublisher(config, sender, LinkFlags())
    context = publisher.CreateDefaultContext()
    publisher.GetInputPort("w_WS_S").FixValue(context, [0.01, -0.02, 0.03])
    publisher.GetInputPort("satellite_control_enable").FixValue(context, [1.0])
    publisher.GetInputPort("robot_enable").FixValue(context, [0.0])
    publisher.GetInputPort("status").FixValue(context, [0.0])
    return publisher, context, sender


def _cycle(publisher, context, X_WS, k):
    """Cycle k: the pose at t_k, a send, then the update at t_k."""
    context.SetTime(k * PERIOD)
    publisher.GetInputPort("X_WS").FixValue(context, X_WS)
    publisher.ForcedPublish(context)
    update = publisher.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update.get_vector().value().copy())
    return unpack(publisher._sender.datagrams[-1])


def test_publisher_maps_W_into_the_facility_frame():
    config = HilConfig(p_FW=[1.0, -2.0, 0.5], attitude_FW=[0.0, 0.0, math.pi / 2])
    publisher, context, _ = _publisher(config)
    R_WS = rotation_from_attitude_angles([0.1, -0.05, 0.2])
    X_WS = RigidTransform(RotationMatrix(R_WS), [0.3, 0.2, -0.1])
    message = _cycle(publisher, context, X_WS, 0)
    R_FW = rotation_from_attitude_angles(config.attitude_FW)
    np.testing.assert_allclose(message.p_FS, R_FW @ [0.3, 0.2, -0.1] + [1.0, -2.0, 0.5], atol=1e-12)
    expected_q = RotationMatrix(R_FW @ R_WS).ToQuaternion().wxyz()
    assert abs(abs(np.dot(message.quaternion_FS, expected_q)) - 1.0) < 1e-12
    np.testing.assert_allclose(message.w_FS_S, [0.01, -0.02, 0.03])
    assert message.satellite_control and not message.robot
    assert message.status == Status(0)
    assert message.sequence == 0 and message.sim_time == 0.0


def test_publisher_clamps_position_speed_and_acceleration():
    config = HilConfig(
        workspace_min_F=[-1, -1, -1], workspace_max_F=[1, 1, 1], max_speed=0.5, max_acceleration=1.0
    )
    publisher, context, _ = _publisher(config)
    first = _cycle(publisher, context, RigidTransform([3.0, 0.0, 0.0]), 0)
    assert first.p_FS[0] == 1.0 and first.status & Status.POSITION_CLAMPED
    # Jump back to the origin: the command walks there within the envelope.
    positions = [first.p_FS]
    for k in range(1, 800):
        message = _cycle(publisher, context, RigidTransform([0.0, 0.0, 0.0]), k)
        positions.append(message.p_FS)
        assert message.sequence == k
    positions = np.array(positions)
    velocity = np.diff(positions, axis=0) / PERIOD
    acceleration = np.diff(velocity, axis=0) / PERIOD
    assert np.max(np.linalg.norm(velocity, axis=1)) <= 0.5 + 1e-9
    assert np.max(np.linalg.norm(acceleration, axis=1)) <= 1.0 + 1e-6
    assert np.max(np.linalg.norm(velocity, axis=1)) > 0.49  # it did hit the limit
    assert abs(positions[-1, 0]) < 1e-9  # and arrived
    counts = publisher.GetOutputPort("clamp_counts").Eval(context)
    assert counts[0] == 1 and counts[1] > 0 and counts[2] > 0 and counts[3] == 0


def test_publisher_never_sends_a_non_finite_pose():
    publisher, context, sender = _publisher()
    good = _cycle(publisher, context, RigidTransform([0.2, 0.1, 0.0]), 0)
    bad = RigidTransform()
    bad.set_translation([math.nan, 0.0, 0.0])
    message = _cycle(publisher, context, bad, 1)
    np.testing.assert_array_equal(message.p_FS, good.p_FS)
    assert message.status & Status.NON_FINITE_REPLACED
    assert publisher.GetOutputPort("clamp_counts").Eval(context)[3] == 1
    for datagram in sender.datagrams:
        assert np.all(np.isfinite(np.frombuffer(datagram[16:136], dtype="<f8")))


def _receiver(config=None, alerts=None):
    """The receiver alone in a Simulator: its periodic update drains the fake
    socket every 4 ms of simulated time."""
    config = config or HilConfig(epos_address="127.0.0.1:25000", stale_timeout=0.2)
    socket = FakeSocket()
    receiver = EposReceiver(
        config,
        socket,
        initial_target_W=[1.0, 2.0, 3.0],
        rules=LinkRules.from_config(config, PEER),
        alerts=alerts,
    )
    simulator = Simulator(receiver)
    simulator.Initialize()
    return receiver, simulator, socket


def _step(simulator, t):
    simulator.AdvanceTo(t + PERIOD / 2)  # past the update at t


def _target(sequence, p=(1.8, 0.0, 1.5), send_time=None):
    send_time = sequence * 0.02 if send_time is None else send_time
    return pack(TargetState(sequence, 0.0, send_time, np.array(p, dtype=float), False))


PEER = ("127.0.0.1", 40000)


def test_receiver_accepts_newer_and_counts_every_rejection_by_kind():
    receiver, simulator, socket = _receiver()
    context = simulator.get_context()
    corrupt = bytearray(_target(7))
    corrupt[40] ^= 0x01
    chaser = pack(
        ChaserState(
            3,
            0.0,
            0.0,
            np.zeros(3),
            np.array([1.0, 0, 0, 0]),
            np.zeros(3),
            np.zeros(3),
            False,
            False,
        )
    )
    socket.waiting = [
        (_target(5), PEER),  # accepted
        (_target(5), PEER),  # duplicate
        (_target(8), PEER),  # accepted: 6 and 7 lost so far
        (_target(6), PEER),  # out of order (late, not lost)
        (_target(6), PEER),  # now a duplicate
        (_target(3), PEER),  # before the stream's first number: a duplicate
        (bytes(corrupt), PEER),  # crc
        (_target(9), ("10.0.0.9", 40000)),  # foreign host
        (_target(9), ("127.0.0.1", 40002)),  # foreign port
        (chaser, PEER),  # wrong message for this end
        (b"\x00" * 10, PEER),  # size
        (_target(9, p=(1e30, 0.0, 0.0)), PEER),  # outside the workspace
        (_target(9, p=(1.8, 0.5, 1.5)), PEER),  # 0.5 m in 0.02 s: too fast
        (_target(200, p=(0.5, 0.5, 0.5)), PEER),  # a jump: not on one frame
        (_target(100), PEER),  # another jump, not consecutive with 200
        (_target(9, p=(1.8, 0.01, 1.5)), PEER),  # accepted: 1 cm in 0.02 s
    ]
    _step(simulator, 0.0)
    state = receiver.receiver_state(context)
    assert state.accepted == 3
    expected = dict.fromkeys(REJECTION_KINDS, 0)
    expected.update(
        duplicate=3,
        out_of_order=1,
        crc=1,
        foreign=2,
        wrong_message=1,
        size=1,
        outside_workspace=1,
        too_fast=1,
        sequence_jump=2,
    )
    assert state.rejected == expected
    assert state.accepted + sum(state.rejected.values()) == 16  # every datagram counted
    assert state.lost == 1  # 7 (6 came late)
    np.testing.assert_allclose(
        receiver.GetOutputPort("target_position_W").Eval(context), [1.8, 0.01, 1.5]
    )
    rejections = receiver.GetOutputPort("rejections").Eval(context)
    assert rejections.sum() == 13


def test_receiver_goes_stale_and_maps_F_into_W():
    config = HilConfig(
        epos_address="127.0.0.1:25000",
        stale_timeout=0.2,
        p_FW=[1.0, 0.0, 0.0],
        attitude_FW=[0.0, 0.0, math.pi / 2],
    )
    receiver, simulator, socket = _receiver(config)
    context = simulator.get_mutable_context()
    assert receiver.GetOutputPort("stale").Eval(context)[0] == 1.0  # nothing yet
    _step(simulator, 0.096)
    socket.waiting = [(_target(1, p=(1.0, 2.0, 0.0)), PEER)]
    _step(simulator, 0.1)
    # p_WT = R_FWᵀ (p_FT - p_FW): R_FW turns +90° about z.
    np.testing.assert_allclose(
        receiver.GetOutputPort("target_position_W").Eval(context), [2.0, 0.0, 0.0], atol=1e-12
    )
    for t, stale in ((0.1, 0.0), (0.3, 0.0), (0.30001, 1.0)):
        context.SetTime(t)
        assert receiver.GetOutputPort("stale").Eval(context)[0] == stale, t
    assert receiver.GetOutputPort("status").Eval(context)[0] == float(Status.TARGET_STALE)


def _echoing(n, *, applied_sequence, p0=(1.8, 0.0, 1.5), v=(0.0, 0.01, 0.0)):
    """Target state n of a facility whose clock is 10 s ahead of ours, at
    50 Hz, the point moving at v, echoing ``applied_sequence`` as applied
    5 ms before it sent this one."""
    send_time = 10.0 + 0.02 * n
    p = np.add(p0, np.multiply(0.02 * n, v))
    return pack(
        TargetState(
            n,
            0.0,
            send_time,
            p,
            False,
            applied_valid=True,
            applied_sequence=applied_sequence,
            applied_time=send_time - 0.005,
        )
    )


@pytest.mark.parametrize("prediction", [False, True])
def test_the_round_trip_and_the_prediction(prediction):
    """Round trip = (T4 − T1) − (T3 − T2) whatever the two clocks' offset;
    the predictor extrapolates by the time since the read plus the round
    trip. Target state n is read at T4 = 0.04 + 0.02 n (our clock: the
    fake socket's read time is the update's time) and echoes chaser state
    20 n + 10, sent (FakeSocket.sent_at) at T1 = 0.01 + 0.02 n: 25 ms."""
    config = HilConfig(epos_address="127.0.0.1:25000", target_prediction=prediction)
    receiver, simulator, socket = _receiver(config)
    context = simulator.get_mutable_context()
    for n in range(10):
        t = 0.04 + 0.02 * n
        _step(simulator, t - PERIOD)
        socket.waiting = [(_echoing(n, applied_sequence=20 * n + 10), PEER)]
        _step(simulator, t)
    state = receiver.receiver_state(context)
    assert state.accepted == 10 and state.round_trip_samples == 10
    assert [v for v, _ in socket.verdicts] == [0] * 10
    np.testing.assert_allclose([r for _, r in socket.verdicts], 0.025, atol=1e-12)
    assert abs(state.round_trip - 0.025) < 1e-12
    np.testing.assert_allclose(state.velocity_F, [0.0, 0.01, 0.0], atol=1e-9)
    last = np.array([1.8, 0.0, 1.5]) + 0.18 * np.array([0.0, 0.01, 0.0])
    read_at = 0.04 + 0.02 * 9
    probe = context.Clone()
    for since, horizon in ((0.0, 0.025), (0.01, 0.035), (10.0, 0.25)):  # capped at 0.25 s
        probe.SetTime(read_at + since)
        expected = last + (horizon * np.array([0.0, 0.01, 0.0]) if prediction else 0.0)
        np.testing.assert_allclose(
            receiver.GetOutputPort("target_position_W").Eval(probe), expected, atol=1e-12
        )
    # An echo of a chaser state we never sent (or 2 s ago): no round trip.
    _step(simulator, read_at + 0.02 - PERIOD)
    socket.waiting = [(_echoing(10, applied_sequence=10**6), PEER)]
    _step(simulator, read_at + 0.02)
    state = receiver.receiver_state(context)
    assert state.accepted == 11 and math.isnan(socket.verdicts[-1][1])
    assert state.round_trip_samples == 10 and abs(state.round_trip - 0.025) < 1e-12


def test_a_wire_version_mismatch_is_one_line_at_the_first_datagram():
    stream = io.StringIO()
    receiver, simulator, socket = _receiver(alerts=AlertPrinter(stream=stream))
    old = bytearray(_target(1))
    old[4] = 1  # a version-1 facility
    socket.waiting = [(bytes(old), PEER)] * 3
    _step(simulator, 0.0)
    socket.waiting = [(bytes(old), PEER)] * 3
    _step(simulator, 0.1)
    state = receiver.receiver_state(simulator.get_context())
    assert state.rejected["version"] == 6 and state.accepted == 0
    (line,) = stream.getvalue().splitlines()  # printed by t = 0.1 s, once
    assert "WIRE VERSION MISMATCH" in line and "sends wire version 1" in line, line
    assert "speaks version 2" in line and f"{PEER[0]}:{PEER[1]}" in line


def test_safety_supervisor_holds_the_attitude_and_rests_the_arm():
    supervisor = SafetySupervisor(PERIOD)
    context = supervisor.CreateDefaultContext()
    supervisor.GetInputPort("attitude_command").FixValue(context, [0.1, 0.2, 0.3])
    supervisor.GetInputPort("satellite_control_enable").FixValue(context, [0.0])
    supervisor.GetInputPort("robot_enable").FixValue(context, [1.0])
    supervisor.GetInputPort("attitude_angles").FixValue(context, [0.01, 0.02, 0.03])

    def update(stale):
        supervisor.GetInputPort("stale").FixValue(context, [stale])
        x = supervisor.EvalUniquePeriodicDiscreteUpdate(context).get_vector().value().copy()
        context.SetDiscreteState(x)

    update(0.0)
    np.testing.assert_array_equal(
        supervisor.GetOutputPort("attitude_command").Eval(context), [0.1, 0.2, 0.3]
    )
    assert supervisor.GetOutputPort("robot_enable").Eval(context)[0] == 1.0
    update(1.0)
    supervisor.GetInputPort("attitude_angles").FixValue(context, [0.5, 0.5, 0.5])
    update(1.0)  # still holding the attitude of the moment it went stale
    np.testing.assert_array_equal(
        supervisor.GetOutputPort("attitude_command").Eval(context), [0.01, 0.02, 0.03]
    )
    assert supervisor.GetOutputPort("satellite_control_enable").Eval(context)[0] == 1.0
    assert supervisor.GetOutputPort("robot_enable").Eval(context)[0] == 0.0
    assert supervisor.GetOutputPort("status").Eval(context)[0] == float(Status.SAFETY_HOLD)
    update(0.0)
    assert supervisor.GetOutputPort("robot_enable").Eval(context)[0] == 1.0


class FakeClock:
    """Time moves only when the code sleeps, spins or computes."""

    def __init__(self, per_read=2e-6):
        self.now = 0.0
        self.per_read = per_read

    def __call__(self):
        self.now += self.per_read
        return self.now

    def sleep(self, seconds):
        self.now += seconds + 50e-6  # the OS wakes us a little late


def _paced(duration, stall_at=None, stall=0.2, policy="warn", abort_after=25):
    clock = FakeClock()
    sent = []
    advanced = []

    def advance(t):
        advanced.append(t)
        clock.now += 0.3e-3  # computing 4 ms of simulation takes 0.3 ms

    def publish():
        sent.append(clock())

    def stall_hook(cycle):
        if cycle == stall_at:
            clock.now += stall

    monitor = DeadlineMonitor(PERIOD, PERIOD, policy, abort_after)
    summary = run_paced(
        advance, publish, duration, monitor, clock=clock, sleep=clock.sleep, stall=stall_hook
    )
    return summary, np.array(sent), monitor


def test_pacing_sends_one_datagram_per_cycle_on_time():
    summary, sent, monitor = _paced(2.0)
    assert summary.cycles_sent == 501 and summary.cycles_missed == 0
    # The loop's own work: the 0.3 ms advance and a few clock reads, not the
    # waits between cycles.
    assert 0.3e-3 <= summary.compute_p50 <= summary.compute_p99 < 0.32e-3
    assert summary.lateness_max < 1e-4
    assert abs(summary.realtime_factor - 1.0) < 1e-3
    np.testing.assert_allclose(np.diff(sent), PERIOD, atol=1e-4)
    np.testing.assert_array_equal(monitor.record.as_arrays()["cycle"], np.arange(501))


def test_a_stall_is_skipped_and_counted_never_burst():
    summary, sent, monitor = _paced(2.0, stall_at=100, stall=0.2)
    # 200 ms = 50 cycles late: the slots that passed are skipped, not sent.
    # The stall is the host's, not the loop's work (the catch-up is).
    assert summary.compute_p99 < 0.7e-3
    assert 49 <= summary.cycles_missed <= 51
    assert summary.cycles_sent + summary.cycles_missed == 501
    windows = [np.sum((sent >= t) & (sent < t + 0.020)) for t in sent]
    assert max(windows) <= 6
    assert np.diff(sent).min() > 0.9 * PERIOD  # never two datagrams in one slot
    cycles = monitor.record.as_arrays()
    assert np.all(np.diff(cycles["cycle"]) >= 1)  # each slot at most once
    assert cycles["missed_before"].max() == summary.cycles_missed


def test_abort_policy_stops_after_consecutive_misses():
    summary, sent, _ = _paced(2.0, stall_at=100, stall=0.2, policy="abort", abort_after=10)
    assert summary.aborted and "consecutive deadline misses" in summary.abort_reason
    assert summary.cycles_sent <= 103  # stopped right after the stall (plus the last word)


@pytest.mark.parametrize("loop", ["paced", "ahead"])
def test_a_stall_past_the_abort_limit_stops_there_without_catching_up(loop):
    """A stall of 0.5 s at cycle 100 under "abort" after 10: the run stops
    at that cycle, its last word (ABORTING) that cycle's state, instead of
    simulating 0.5 s ahead to send one datagram that jumps the arm's state
    by more than 120 periods and aborting after it (what a stall of 1.6 s
    on a busy VM did); the slots the stall passed are counted as missed."""
    clock = FakeClock()
    advanced, words = [], []
    flags = LinkFlags()

    def advance(t):
        advanced.append(t)
        clock.now += 0.3e-3

    def stall(cycle):
        if cycle == 100:
            clock.now += 0.5

    monitor = DeadlineMonitor(PERIOD, PERIOD, "abort", 10)
    options = {"link_flags": flags, "clock": clock, "sleep": clock.sleep, "stall": stall}
    sender = FakeAheadSender(clock)

    def publish():
        words.append((advanced[-1], flags.flags))
        if loop == "ahead":
            sender.publish()

    if loop == "paced":
        summary = run_paced(advance, publish, 2.0, monitor, **options)
    else:
        summary = run_ahead(advance, publish, 2.0, monitor, sender, **options)
    assert summary.aborted and "stopped there, not caught up" in summary.abort_reason
    assert max(advanced) == pytest.approx(100 * PERIOD)  # never simulated past it
    assert words[-1] == (pytest.approx(100 * PERIOD), Status.ABORTING)
    assert summary.sim_time == pytest.approx(100 * PERIOD)
    np.testing.assert_array_equal(monitor.record.as_arrays()["cycle"], np.arange(100))
    # 100 sent, then missed: slot 100 and those whose deadlines the 0.5 s
    # passed. The paced loop computes slot 100 one period before its
    # deadline, the ahead loop two: one slot fewer.
    passed = 225 if loop == "paced" else 224
    assert summary.cycles_sent == 100 and summary.cycles_missed == passed - 100


def test_a_last_slot_the_burst_guard_skips_is_counted():
    # Cycle 494's publish takes 5 ms (a descheduled sender): 494 and 495 go
    # out together, so the last slot, 500, would be the seventh send within
    # 20 ms. The burst guard skips it, and no later cycle reports it.
    clock = FakeClock()
    cycles = []

    def publish():
        if cycles and cycles[-1] == 494:
            clock.now += 0.005

    monitor = DeadlineMonitor(PERIOD, PERIOD, "warn", 25)
    summary = run_paced(
        lambda t: None,
        publish,
        2.0,
        monitor,
        clock=clock,
        sleep=clock.sleep,
        stall=cycles.append,
    )
    assert monitor.record.cycle[-1] == 499
    assert summary.cycles_sent + summary.cycles_missed == 501


class FakeAheadSender:
    """A ProcessSender's side of run_ahead, in process: the datagram of a
    planned slot is sent unless its cycle is one of ``drop`` (the child
    found it too late)."""

    def __init__(self, clock, drop=()):
        self.clock = clock
        self.drop = set(drop)
        self.dropped = 0
        self.sent = []
        self._plan = None

    def start(self):
        return ""

    def stop(self):
        pass

    def plan(self, cycle, deadline):
        self._plan = (cycle, deadline)

    def plan_final(self):
        self._plan = (-1, 0.0)

    def publish(self):
        cycle, deadline = self._plan
        if cycle in self.drop:
            self.dropped += 1
        elif cycle >= 0:
            self.sent.append((cycle, max(deadline, self.clock())))

    def collect(self):
        pass

    def wait_reports(self, until):
        return True

    def take_sent(self):
        sent, self.sent = self.sent, []
        return sent


@pytest.mark.parametrize("loop", ["paced", "ahead"])
def test_after_a_stall_the_run_is_back_on_its_slots_and_ends_on_time(loop):
    """A stall of 0.2 s at cycle 100, under "warn": the slots it passed are
    skipped, so the cycles after it go out on their own slots and the run
    ends when its last slot comes, not 0.2 s later (a loop that sent every
    cycle, late, would). This is what the loopback tests cannot judge on a
    busy host, whose own stalls make any run end late."""
    clock = FakeClock()
    sender = FakeAheadSender(clock)
    sends = []

    def advance(t):
        clock.now += 0.3e-3

    def publish():
        sends.append(clock())
        if loop == "ahead":
            sender.publish()

    def stall(cycle):
        if cycle == 100:
            clock.now += 0.2

    monitor = DeadlineMonitor(PERIOD, PERIOD, "warn", 25)
    options = {"clock": clock, "sleep": clock.sleep, "stall": stall}
    if loop == "paced":
        summary = run_paced(advance, publish, 2.0, monitor, **options)
    else:
        summary = run_ahead(advance, publish, 2.0, monitor, sender, **options)
    assert summary.cycles_sent + summary.cycles_missed == 501
    assert 49 <= summary.cycles_missed <= 51
    assert summary.sim_time == pytest.approx(2.0)
    # (The fake sender reports a datagram as it is handed over, before its
    # slot: the ahead loop's run may end a period or two early here.)
    assert abs(summary.wall_time - summary.sim_time) < 2 * PERIOD
    record = monitor.record.as_arrays()
    after = record["cycle"] > 160
    assert np.all(record["lateness"][after] < 0.5e-3)


@pytest.mark.parametrize("drop", [(), (250, 251), (498, 499, 500), (500,)])
def test_run_ahead_counts_dropped_slots_to_the_last(drop):
    clock = FakeClock()
    sender = FakeAheadSender(clock, drop)
    monitor = DeadlineMonitor(PERIOD, PERIOD, "warn", 25)
    summary = run_ahead(
        lambda t: None, sender.publish, 2.0, monitor, sender, clock=clock, sleep=clock.sleep
    )
    assert summary.cycles_sent == 501 - len(drop)
    assert summary.cycles_missed == len(drop)  # the run's last slots included


@pytest.mark.parametrize(
    "bad",
    [
        {"rate": 0.0},
        {"epos_address": "nohost"},
        {"workspace_min_F": [0, 0, 9]},
        {"miss_policy": "pray"},
        {"interface": "127.0.0.1:25000"},
        {"listen_address": "nohost"},
        {"target_workspace_min_F": [0, 0, 9]},
        {"target_max_speed": 0.0},
        {"first_target_timeout": -1.0},
    ],
)
def test_bad_hil_config_names_the_field(bad):
    from saros_drake.config import ConfigError, SarosConfig, validate_config

    config = SarosConfig()
    for key, value in bad.items():
        setattr(config.hil, key, value)
    with pytest.raises(ConfigError, match=f"hil.{next(iter(bad))}"):
        validate_config(config)


def test_hil_diagram_exports_the_simulation_port_names():
    from saros_drake import INPUT_NAMES, OUTPUT_NAMES, SarosConfig, make_saros_diagram
    from saros_drake.hil.diagram import HilLink, make_hil_diagram
    from saros_drake.hil.sockets import UdpReceiver, UdpSender

    sender = UdpSender(("127.0.0.1", 9))
    link = HilLink(sender, UdpReceiver(sock=sender.socket), LinkFlags(), peer=sender.address)
    try:
        hil, _ = make_hil_diagram(SarosConfig(), link)
    finally:
        link.close()
    sim, _ = make_saros_diagram(SarosConfig())

    def names(diagram, kind):
        count = getattr(diagram, f"num_{kind}_ports")()
        return [getattr(diagram, f"get_{kind}_port")(i).get_name() for i in range(count)]

    assert names(hil, "input") == names(sim, "input") == list(INPUT_NAMES)
    assert names(hil, "output")[: len(OUTPUT_NAMES)] == names(sim, "output")
    for name in INPUT_NAMES + OUTPUT_NAMES:
        kind = "Input" if name in INPUT_NAMES else "Output"
        hil_port = getattr(hil, f"Get{kind}Port")(name)
        sim_port = getattr(sim, f"Get{kind}Port")(name)
        assert hil_port.get_data_type() == sim_port.get_data_type()
        if hil_port.get_data_type().name == "kVectorValued":
            assert hil_port.size() == sim_port.size(), name
