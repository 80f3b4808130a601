"""The target predictor against the emulator: ``saros bench hil --prediction``.

The acceptance of ``hil.target_prediction``: ``saros epos-mock`` with 20 ms
latency and a target that moves at 1 cm/s (``--move``) once the arm has
reached it; the same HIL run with and without the predictor; the tracking
error over the motion, after its first 2 s.

What is compared with what. The facility realizes the chaser state the
simulation computed at time t when it applies it, at T_applied(t) (the
emulator says when: the applied echo of wire version 2, recorded in the
link record). So the target the arm is steered to at t (the receiver's
``target_position_W``, logged by the HIL diagram: ``HilResult.target_log``)
should be where the real target is at T_applied(t):

    target error(t) = |p_WT(t) − p_true(T_applied(t))|

with p_true the emulator's motion (``--move``, known exactly). Without the
predictor this is the target's speed times the loop's delay (the latency,
the target state's age and the wait until our next cycle reads it).

The arm's error, |end_effector_position_W(t) − p_true(T_applied(t))|, adds
the arm's own lag behind any moving target (ruckig plans to the target at
rest every 1/8 s: about 3.4 mm at 1 cm/s), which no prediction of the
target removes. To separate the two, the same scenario also runs offline
with no loop at all, its target the true one at T_applied(t) (the *ideal*
arm): the arm's deviation from it, |p_WE(t) − p_WE,ideal(t)|, is the part
of the arm's error the loop causes.

The arm starts at the target (its joints at the inverse kinematics of the
handle), so the target is reached from the start and the motion can begin
after AFTER = 0.5 s.
"""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from saros_drake.hil.record import ACCEPTED
from saros_drake.hil.wire import TargetState, WireError, unpack

#: The emulator's target and its motion (m, m/s, s).
TARGET_F = (1.8, 0.0, 1.5)
VELOCITY_F = (0.0, 0.01, 0.0)
MOVE_AFTER = 0.5
#: The emulator's latency (s) and target-state rate (Hz).
LATENCY = 0.02
RATE = 50.0
#: The start of the motion left out of the error (s).
SETTLE = 2.0


def prediction_config(move_for: float, *, prediction: bool):
    """Test 6 at the identity attitude with the arm at the handle from the
    start, long enough for the motion, logged at 50 Hz."""
    from saros_drake.kinematics import inverse_kinematics, target_in_arm_frame
    from saros_drake.scenarios import resolve_scenario

    config = resolve_scenario("test6")
    config.scenario.name = "test6-prediction" if prediction else "test6-no-prediction"
    config.initial_state.attitude = [0.0, 0.0, 0.0]
    p_AT = target_in_arm_frame(np.eye(4), np.asarray(TARGET_F))
    config.initial_state.joint_positions = inverse_kinematics(p_AT).theta.tolist()
    for event in config.scenario.events:
        if event.attitude_command is not None:
            event.attitude_command = [0.0, 0.0, 0.0]
    config.scenario.events[1].time = 0.0
    config.scenario.duration = MOVE_AFTER + move_for + 0.5
    config.scenario.log_period = 1.0 / 50.0
    config.scenario.criteria = [
        c for c in config.scenario.criteria if c.name in ("attitude held", "momentum balance")
    ]
    config.hil.miss_policy = "warn"  # about the predictor, not the machine's stalls
    config.hil.target_prediction = prediction
    return config


@dataclass(frozen=True)
class TrackingErrors:
    """One run's errors over the motion after ``SETTLE`` s (m), and its
    measured round trip."""

    prediction: bool
    samples: int
    target_rms: float
    target_max: float
    arm_rms: float
    arm_max: float
    #: The ideal arm's error against the true target, and the arm's
    #: deviation from the ideal arm: the loop's part of the arm's error.
    ideal_arm_rms: float
    arm_loop_rms: float
    arm_loop_max: float
    round_trip_p50: float
    realtime_factor: float

    def lines(self) -> list[str]:
        label = "with the predictor" if self.prediction else "without the predictor"
        return [
            f"{label}: round trip p50 {self.round_trip_p50 * 1e3:.2f} ms, {self.samples} "
            f"samples, real-time factor {self.realtime_factor:.4f}",
            f"  target given to the arm vs the true target: RMS {self.target_rms * 1e3:.4f} mm, "
            f"max {self.target_max * 1e3:.4f} mm",
            f"  arm's deviation from the ideal arm (the loop's part): RMS "
            f"{self.arm_loop_rms * 1e3:.4f} mm, max {self.arm_loop_max * 1e3:.4f} mm",
            f"  arm (end effector) vs the true target: RMS {self.arm_rms * 1e3:.3f} mm, max "
            f"{self.arm_max * 1e3:.3f} mm (the ideal arm: RMS {self.ideal_arm_rms * 1e3:.3f} mm)",
        ]


def applied_times(hil) -> tuple[np.ndarray, np.ndarray]:
    """(simulated time of the chaser state, the emulator's time it was
    applied) for every chaser state an accepted target state echoed."""
    record = hil.record
    out_sim = record.arrays()["out_sim"]
    sim, applied = [], []
    for i in range(record.n_in):
        if record.in_verdict[i] != ACCEPTED:
            continue
        start = int(record.in_offset[i])
        try:
            message = unpack(record.in_data[start : start + int(record.in_size[i])].tobytes())
        except WireError:  # pragma: no cover - it was accepted
            continue
        if isinstance(message, TargetState) and message.applied_valid:
            if message.applied_sequence < len(out_sim):
                sim.append(out_sim[message.applied_sequence])
                applied.append(message.applied_time)
    order = np.argsort(sim, kind="stable")
    sim, applied = np.asarray(sim)[order], np.asarray(applied)[order]
    keep = np.concatenate([[True], np.diff(sim) > 0]) if len(sim) else np.zeros(0, bool)
    return sim[keep], applied[keep]


def _truth(t: np.ndarray, sim, applied, first_chaser_time: float, move_for: float):
    """(p_true(T_applied(t)), how far the target had moved by then in s)."""
    when = np.interp(t, sim, applied)  # T_applied(t), the emulator's clock (= ours)
    moved = np.clip(when - first_chaser_time - MOVE_AFTER, 0.0, move_for)
    return np.asarray(TARGET_F) + moved[:, None] * np.asarray(VELOCITY_F), moved


def ideal_end_effector(config, truth_at, times: np.ndarray) -> np.ndarray:
    """p_WE at ``times`` of ``config`` run offline (no loop), its target
    ``truth_at(t)`` (held linearly between 4 ms samples)."""
    import dataclasses

    from pydrake.systems.primitives import PassThrough, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from saros_drake.diagram import add_saros
    from saros_drake.scenarios import execute_scenario

    end = float(times[-1])
    knots = np.arange(0.0, end + 0.008, 0.004)
    source = PiecewisePolynomial.FirstOrderHold(knots, truth_at(knots).T)

    def add(builder, config, meshcat):
        saros = add_saros(builder, config, meshcat)
        target = builder.AddSystem(TrajectorySource(source))
        builder.Connect(target.get_output_port(), saros.inputs["target_position_W"])
        unused = builder.AddSystem(PassThrough(3))  # the sequencer's target goes nowhere
        inputs = dict(saros.inputs, target_position_W=unused.get_input_port())
        return dataclasses.replace(saros, inputs=inputs)

    result, _ = execute_scenario(
        config, drive=lambda simulator, *_: simulator.AdvanceTo(end), add=add
    )
    assert np.array_equal(result.log["time"], times)
    return result.log["end_effector_position_W"]


def tracking_errors(hil, first_chaser_time: float, move_for: float) -> TrackingErrors:
    """The errors of a run against the emulator's motion (module docstring)."""
    log = hil.result.log
    t = log["time"]
    targets = hil.target_log["target_position_W"]
    assert np.array_equal(hil.target_log["time"], t)
    sim, applied = applied_times(hil)
    truth, moved = _truth(t, sim, applied, first_chaser_time, move_for)
    window = (moved >= SETTLE) & (moved < move_for) & (t >= sim[0]) & (t <= sim[-1])
    ideal = ideal_end_effector(
        hil.result.config, lambda x: _truth(x, sim, applied, first_chaser_time, move_for)[0], t
    )
    p_WE = log["end_effector_position_W"]

    def norms(a, b):
        return np.linalg.norm(a[window] - b[window], axis=1)

    target, arm, loop = norms(targets, truth), norms(p_WE, truth), norms(p_WE, ideal)
    return TrackingErrors(
        prediction=hil.result.config.hil.target_prediction,
        samples=int(window.sum()),
        target_rms=_rms(target),
        target_max=float(target.max()),
        arm_rms=_rms(arm),
        arm_max=float(arm.max()),
        ideal_arm_rms=_rms(norms(ideal, truth)),
        arm_loop_rms=_rms(loop),
        arm_loop_max=float(loop.max()),
        round_trip_p50=hil.delay.p50,
        realtime_factor=hil.timing.realtime_factor,
    )


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def _saros_command() -> list[str]:
    saros = Path(sys.executable).with_name("saros")
    if saros.is_file():
        return [str(saros)]
    return [sys.executable, "-m", "saros_drake.cli"]


def run_against_the_emulator(prediction: bool, move_for: float) -> TrackingErrors:
    """One HIL run against ``saros epos-mock --latency 0.02 --move ...``."""
    from saros_drake.hil.run import run_hil

    motion = f"{MOVE_AFTER}:{','.join(map(str, VELOCITY_F))}:{move_for}"
    mock = subprocess.Popen(
        [
            *_saros_command(),
            "epos-mock",
            "--listen",
            "127.0.0.1:0",
            "--log",
            "/dev/null",
            "--rate",
            f"{RATE}",
            "--latency",
            f"{LATENCY}",
            "--target",
            ",".join(map(str, TARGET_F)),
            "--move",
            motion,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        match = re.search(r"listening on 127\.0\.0\.1:(\d+)", mock.stderr.readline())
        if match is None:
            raise RuntimeError("saros epos-mock did not start")
        hil = run_hil(
            prediction_config(move_for, prediction=prediction),
            epos=f"127.0.0.1:{match.group(1)}",
        )
    finally:
        if mock.poll() is None:
            mock.send_signal(signal.SIGINT)
        out, _ = mock.communicate(timeout=20)
    stats = dict(line.split(": ", 1) for line in out.splitlines() if ": " in line)
    first = stats.get("first_chaser_time", "none")
    if first == "none":
        raise RuntimeError("the emulator never got a chaser state")
    return tracking_errors(hil, float(first), move_for)


def bench_prediction(move_for: float = 20.0) -> tuple[TrackingErrors, TrackingErrors]:
    """``saros bench hil --prediction``: the two runs and the ratio."""
    print(
        f"saros epos-mock --latency {LATENCY} --rate {RATE:g}: the target moves at "
        f"{np.linalg.norm(VELOCITY_F) * 100:g} cm/s for {move_for:g} s, errors after its "
        f"first {SETTLE:g} s"
    )
    without = run_against_the_emulator(False, move_for)
    print("\n".join(without.lines()), flush=True)
    with_ = run_against_the_emulator(True, move_for)
    print("\n".join(with_.lines()))

    def ratio(name: str) -> float:
        a, b = getattr(without, name), getattr(with_, name)
        return a / b if b > 0 else math.inf

    print(
        f"with the predictor: the target error {ratio('target_rms'):.1f}x smaller (RMS), the "
        f"loop's part of the arm's error {ratio('arm_loop_rms'):.1f}x, the arm's error against "
        f"the true target {ratio('arm_rms'):.2f}x (the rest of it is the arm's own lag, as "
        "without any loop)"
    )
    return without, with_
