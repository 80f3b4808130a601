"""The joint trajectory generator against closed-form targets and its limits.

Every run is stepped period by period (one periodic discrete update each) on
fixed inputs, or simulated in a small diagram; limits are checked over whole
logs, jerk from consecutive accelerations divided by the period.
"""

import copy
import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantValueSource,
    ConstantVectorSource,
    LogVectorOutput,
)
from ruckig import InputParameter, Ruckig, RuckigError, Trajectory

import saros_drake.systems.ruckig_moves as ruckig_moves
from saros_drake.config import JointTrajectoryConfig
from saros_drake.kinematics import (
    closest_reachable_point,
    forward_kinematics,
    inverse_kinematics,
    p_SA,
    target_in_arm_frame,
)
from saros_drake.systems import joint_trajectory
from saros_drake.systems.joint_trajectory import JointTrajectoryGenerator

CONFIG = JointTrajectoryConfig()
PERIOD = CONFIG.period
V_MAX = np.array(CONFIG.max_velocity)
A_MAX = np.array(CONFIG.max_acceleration)
J_MAX = np.array(CONFIG.max_jerk)
Q_MIN = np.array(CONFIG.min_position)
Q_MAX = np.array(CONFIG.max_position)
SLACK = 1e-9
# A tilted, shifted satellite, so that p_AT differs from p_WT in every entry.
X_WS_TILTED = RigidTransform(RollPitchYaw(0.05, -0.03, 0.2), [0.2, -0.1, 0.05])


def p_WT_for(p_AT, X_WS=X_WS_TILTED):
    """The point in W whose target vector at pose X_WS is p_AT."""
    return X_WS.multiply(p_SA + np.asarray(p_AT, dtype=float))


class Run:
    """A generator on fixed inputs, stepped one period at a time."""

    def __init__(
        self,
        p_WT,
        X_WS=X_WS_TILTED,
        *,
        q0=(0.0, 0.0, 0.0),
        config=CONFIG,
        enable=1.0,
        system=None,
        context=None,
    ):
        if system is None:
            self.system = JointTrajectoryGenerator(config, q0)
            self.context = self.system.CreateDefaultContext()
            self.set(p_WT=p_WT, X_WS=X_WS, enable=enable)
        else:
            self.system, self.context = system, context
        self.rows = [self._row()]

    def set(self, *, p_WT=None, X_WS=None, enable=None):
        if p_WT is not None:
            self.system.GetInputPort("target_position_W").FixValue(self.context, p_WT)
        if X_WS is not None:
            self.system.GetInputPort("X_WS").FixValue(self.context, X_WS)
        if enable is not None:
            self.system.GetInputPort("enable").FixValue(self.context, [enable])

    def output(self, name):
        return self.system.GetOutputPort(name).Eval(self.context).copy()

    def _row(self):
        return np.concatenate(
            [
                self.output(name)
                for name in (
                    "desired_positions",
                    "desired_velocities",
                    "desired_accelerations",
                    "p_AT",
                    "target_reachable",
                    "rejected_inputs",
                )
            ]
        )

    def step(self, count):
        for _ in range(count):
            update = self.system.EvalUniquePeriodicDiscreteUpdate(self.context)
            self.context.SetDiscreteState(update)
            self.context.SetTime(self.context.get_time() + PERIOD)
            self.rows.append(self._row())
        return self

    def settle(self, limit=2000):
        """Steps until the arm has been at rest for a period."""
        for _ in range(limit):
            self.step(1)
            if (
                not np.any(self.v)
                and not np.any(self.a)
                and np.array_equal(self.log[-1, :3], self.log[-2, :3])
            ):
                return self
        raise AssertionError("the arm did not come to rest")

    @property
    def log(self):
        return np.array(self.rows)

    q = property(lambda self: self.log[-1, 0:3])
    v = property(lambda self: self.log[-1, 3:6])
    a = property(lambda self: self.log[-1, 6:9])


def limit_ratios(log):
    """Checks every limit over a whole log; returns the max ratios to them."""
    q, v, a = log[:, 0:3], log[:, 3:6], log[:, 6:9]
    jerk = np.diff(a, axis=0) / PERIOD
    assert np.all(q >= Q_MIN - SLACK) and np.all(q <= Q_MAX + SLACK)
    assert np.all(np.abs(v) <= V_MAX + SLACK)
    assert np.all(np.abs(a) <= A_MAX + SLACK)
    assert np.all(np.abs(jerk) <= J_MAX + SLACK)
    # Continuity: no step in position, velocity or acceleration.
    assert np.all(np.abs(np.diff(q, axis=0)) <= V_MAX * PERIOD + SLACK)
    assert np.all(np.abs(np.diff(v, axis=0)) <= A_MAX * PERIOD + SLACK)
    return {
        "v": np.max(np.abs(v) / V_MAX),
        "a": np.max(np.abs(a) / A_MAX),
        "j": np.max(np.abs(jerk) / J_MAX),
    }


def expected_goal(p_AT, theta1=0.0):
    theta = inverse_kinematics(p_AT, theta1_on_axis=theta1).theta
    return np.clip(theta, Q_MIN, Q_MAX)


# ------------------------------------------------------------------ tests


def test_ports_and_initial_state():
    run = Run(p_WT_for([1.0, 0.5, 0.8]), q0=(0.1, 0.2, 0.3), enable=0.0)
    system = run.system
    assert [system.get_input_port(i).get_name() for i in range(system.num_input_ports())] == [
        "target_position_W",
        "X_WS",
        "w_WS_S",
        "feedback_torque_W",
        "enable",
        "attitude_control_enable",
        "reference_state",
    ]
    sizes = {
        system.get_output_port(i).get_name(): system.get_output_port(i).size()
        for i in range(system.num_output_ports())
    }
    assert sizes == {
        "desired_positions": 3,
        "desired_velocities": 3,
        "desired_accelerations": 3,
        "reference_input": 30,
        "compensation_torque_S": 3,
        "compensation_torque_W": 3,
        "time_scale": 1,
        "p_AT": 3,
        "target_reachable": 1,
        "rejected_inputs": 1,
        "replans": 1,
    }
    # The reference holds q0 until the first sample: w_0 = q0, the rest 0.
    np.testing.assert_array_equal(run.output("reference_input")[:3], [0.1, 0.2, 0.3])
    assert not run.output("reference_input")[3:].any()
    np.testing.assert_allclose(run.output("p_AT"), forward_kinematics([0.1, 0.2, 0.3]), atol=1e-15)
    # Outputs come from the discrete state only: no input is needed to read them.
    bare = system.CreateDefaultContext()
    np.testing.assert_array_equal(
        system.GetOutputPort("desired_positions").Eval(bare), [0.1, 0.2, 0.3]
    )


def test_constructor_validates_without_mutating_config():
    config = JointTrajectoryConfig()
    before = copy.deepcopy(config)
    with pytest.raises(ValueError, match=r"initial_positions\[1\]"):
        JointTrajectoryGenerator(config, [0.0, -1.0, 0.5])
    with pytest.raises(ValueError, match=r"initial_positions\[2\]"):
        JointTrajectoryGenerator(config, [0.0, 0.0, -0.1])
    with pytest.raises(ValueError, match="initial_positions"):
        JointTrajectoryGenerator(config, [0.0, 0.0])
    with pytest.raises(ValueError, match=r"max_jerk\[0\]"):
        JointTrajectoryGenerator(dataclasses.replace(config, max_jerk=[0.0, 1, 1]), [0, 0, 0])
    with pytest.raises(ValueError, match=r"min_position\[2\]"):
        JointTrajectoryGenerator(dataclasses.replace(config, min_position=[-1, -1, 4.0]), [0, 0, 0])
    JointTrajectoryGenerator(config, [0.0, 0.0, 0.0])
    assert config == before


def test_reaches_ik_solution_of_reachable_target():
    p_AT = np.array([1.1, 0.6, 1.4])
    p_WT = p_WT_for(p_AT)
    run = Run(p_WT).settle()
    expected = inverse_kinematics(target_in_arm_frame(X_WS_TILTED, p_WT)).theta
    assert np.all(expected > Q_MIN) and np.all(expected < Q_MAX)
    np.testing.assert_allclose(run.q, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.v, np.zeros(3))
    np.testing.assert_array_equal(run.a, np.zeros(3))
    np.testing.assert_allclose(forward_kinematics(run.q), p_AT, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.output("p_AT"), p_AT, rtol=0, atol=1e-12)
    assert run.output("target_reachable")[0] == 1.0
    np.testing.assert_array_equal(run.output("desired_positions"), run.q)
    ratios = limit_ratios(run.log)
    assert ratios["v"] == pytest.approx(1.0) and ratios["a"] == pytest.approx(1.0)
    # Time-optimal: the longest joint move d (the elbow's, reaching full
    # velocity and acceleration) takes d/v + v/a + a/j; it arrives in the
    # first period at or after that (the last row is one period of rest).
    d = np.max(np.abs(expected))
    joint = np.argmax(np.abs(expected))
    t_min = d / V_MAX[joint] + V_MAX[joint] / A_MAX[joint] + A_MAX[joint] / J_MAX[joint]
    arrival = (len(run.rows) - 2) * PERIOD
    assert 0.0 <= arrival - t_min < PERIOD


def test_limits_hold_over_logs_for_random_targets():
    rng = np.random.default_rng(7)
    run = Run(p_WT_for([2.0, 0.0, 0.5]))
    worst = {"v": 0.0, "a": 0.0, "j": 0.0}
    for _ in range(6):
        # A random point of the workspace shell, then a new one mid-motion.
        direction = rng.normal(size=3)
        p_AT = np.array([0, 0, 0.5]) + rng.uniform(0.3, 1.9) * direction / np.linalg.norm(direction)
        run.set(p_WT=p_WT_for(p_AT))
        run.step(int(rng.integers(20, 200)))
        for key, value in limit_ratios(run.log).items():
            worst[key] = max(worst[key], value)
    run.settle()
    goal = expected_goal(target_in_arm_frame(X_WS_TILTED, p_WT_for(p_AT)), run.log[-2, 0])
    np.testing.assert_allclose(run.q, goal, rtol=0, atol=1e-9)
    ratios = limit_ratios(run.log)
    assert ratios["v"] > 0.99 and ratios["a"] > 0.99 and ratios["j"] > 0.99


def test_position_limits_hold_for_a_target_beyond_them():
    # Below the shoulder and close: the elbow-up solution needs θ2 < -π/6.
    p_AT = np.array([1.2, 0.0, -0.6])
    ik = inverse_kinematics(p_AT)
    assert ik.reachable and ik.theta[1] < Q_MIN[1] - 0.1
    run = Run(p_WT_for(p_AT), q0=(0.0, 0.5, 1.0)).settle()
    np.testing.assert_allclose(run.q, np.clip(ik.theta, Q_MIN, Q_MAX), rtol=0, atol=1e-9)
    assert run.q[1] == Q_MIN[1]
    assert run.output("target_reachable")[0] == 0.0
    limit_ratios(run.log)
    assert np.min(run.log[:, 1]) >= Q_MIN[1]


def test_position_limits_hold_when_retargeting_behind_at_full_speed():
    # θ1 runs at full speed towards +π - 0.05; the new target is just past the
    # -x axis, so IK gives θ1 = -π + 0.05: the arm must brake (the stop lies
    # short of the old goal, inside the limit) and turn all the way back.
    def p_AT_at(theta1):
        return forward_kinematics([theta1, 0.2, 0.5])

    run = Run(p_WT_for(p_AT_at(math.pi - 0.05)), q0=(1.5, 0.2, 0.5))
    for _ in range(400):
        run.step(1)
        if math.pi - 0.05 - run.q[0] < 0.15:
            break
    assert run.v[0] > 0.99 * V_MAX[0]
    run.set(p_WT=p_WT_for(p_AT_at(-math.pi + 0.05)))
    run.settle()
    np.testing.assert_allclose(run.q, [-math.pi + 0.05, 0.2, 0.5], rtol=0, atol=1e-9)
    limit_ratios(run.log)
    assert np.max(run.log[:, 0]) <= Q_MAX[0]
    assert np.max(run.log[:, 0]) > math.pi - 0.1  # it did come close


def test_out_of_workspace_target_stretches_the_arm_towards_it():
    p_AT = np.array([3.0, 1.0, 2.0])
    run = Run(p_WT_for(p_AT), q0=(0.0, 0.3, 1.0)).settle()
    expected = inverse_kinematics(p_AT).theta
    assert expected[2] == 0.0  # stretched: the elbow sits on its lower limit
    np.testing.assert_allclose(run.q, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        forward_kinematics(run.q), closest_reachable_point(p_AT), rtol=0, atol=1e-9
    )
    assert np.linalg.norm(forward_kinematics(run.q) - [0, 0, 0.5]) == pytest.approx(2.0, abs=1e-9)
    assert run.output("target_reachable")[0] == 0.0
    limit_ratios(run.log)


def test_retarget_mid_motion_has_no_jump():
    first, second = np.array([0.5, 1.2, 1.4]), np.array([1.5, -0.8, 0.2])
    run = Run(p_WT_for(first), q0=(0.0, 0.2, 0.4)).step(60)
    switch = len(run.rows) - 1
    assert np.max(np.abs(run.v) / V_MAX) > 0.9  # really mid-motion
    run.set(p_WT=p_WT_for(second))
    run.settle()
    log = run.log
    limit_ratios(log)
    around = log[switch - 1 : switch + 3]
    assert np.all(np.abs(np.diff(around[:, 0:3], axis=0)) <= V_MAX * PERIOD + SLACK)
    assert np.all(np.abs(np.diff(around[:, 3:6], axis=0)) <= A_MAX * PERIOD + SLACK)
    assert np.all(np.abs(np.diff(around[:, 6:9], axis=0)) <= J_MAX * PERIOD + SLACK)
    np.testing.assert_allclose(run.q, expected_goal(second, run.q[0]), rtol=0, atol=1e-9)


def test_disable_mid_motion_brakes_to_rest_without_a_step():
    p_AT = np.array([0.2, 1.3, 1.0])
    run = Run(p_WT_for(p_AT), q0=(-0.4, 0.0, 1.5)).step(50)
    assert np.max(np.abs(run.v) / V_MAX) > 0.9
    p_AT_before = run.output("p_AT")
    q_switch = run.q.copy()
    run.set(enable=0.0)
    start = len(run.rows)
    run.settle()
    stop = len(run.rows)
    # Fastest possible brake from full speed: v/a + a/j = 2.5 s (+ 1 period).
    assert (stop - start) * PERIOD <= V_MAX[0] / A_MAX[0] + A_MAX[0] / J_MAX[0] + PERIOD
    limit_ratios(run.log)
    # It stopped short of the target, not at it, and it stays there.
    assert np.max(np.abs(run.q - expected_goal(p_AT))) > 0.1
    assert np.max(np.abs(run.q - q_switch)) < 0.3
    rest = run.q.copy()
    run.step(20)
    np.testing.assert_array_equal(run.log[stop - 1 :, 0:3], np.tile(rest, (21, 1)))
    np.testing.assert_array_equal(run.output("p_AT"), p_AT_before)
    # Switched on again, it resumes smoothly and gets there.
    run.set(enable=1.0)
    run.settle()
    limit_ratios(run.log)
    np.testing.assert_allclose(run.q, expected_goal(p_AT), rtol=0, atol=1e-9)


@pytest.mark.parametrize("dynamic_correction", [True, False])
def test_dynamic_correction_on_vs_off(dynamic_correction):
    config = dataclasses.replace(CONFIG, dynamic_correction=dynamic_correction)
    X1 = RigidTransform()
    X2 = RigidTransform(RotationMatrix.MakeZRotation(0.3), [0.1, 0.2, -0.1])
    p_WT = np.array([1.2, 0.4, 2.3])
    p_AT1, p_AT2 = target_in_arm_frame(X1, p_WT), target_in_arm_frame(X2, p_WT)
    assert np.linalg.norm(p_AT1 - p_AT2) > 0.3
    run = Run(p_WT, X1, config=config).step(30)
    np.testing.assert_array_equal(run.output("p_AT"), p_AT1)
    run.set(X_WS=X2)
    run.settle()
    used = p_AT2 if dynamic_correction else p_AT1
    np.testing.assert_allclose(run.output("p_AT"), used, rtol=0, atol=1e-15)
    np.testing.assert_allclose(run.q, expected_goal(used), rtol=0, atol=1e-9)
    limit_ratios(run.log)
    # Off: every sample since switch-on shows the frozen value.
    if not dynamic_correction:
        np.testing.assert_array_equal(run.log[1:, 9:12], np.tile(p_AT1, (len(run.rows) - 1, 1)))
    # A new rising edge of enable re-reads the pose in both modes.
    run.set(enable=0.0)
    run.step(1)
    run.set(enable=1.0)
    run.step(1)
    np.testing.assert_allclose(run.output("p_AT"), p_AT2, rtol=0, atol=1e-15)


def test_cloned_context_gives_bit_identical_logs():
    run = Run(p_WT_for([0.9, -0.7, 1.1])).step(40)
    # A clone carries the inputs fixed on the original, and its state.
    twin = Run(None, system=run.system, context=run.context.Clone())
    run.rows = [run._row()]
    # Interleaved: both contexts of one system advance in turn.
    for _ in range(300):
        run.step(1)
        twin.step(1)
    assert np.array_equal(run.log, twin.log)
    assert np.any(run.log[:, 3:6])  # it moved


def _make_diagram(config, q0, p_WT, X_WS):
    builder = DiagramBuilder()
    generator = builder.AddNamedSystem("joint_trajectory", JointTrajectoryGenerator(config, q0))
    target = builder.AddNamedSystem("target", ConstantVectorSource(p_WT))
    pose = builder.AddNamedSystem("pose", ConstantValueSource(AbstractValue.Make(X_WS)))
    enable = builder.AddNamedSystem("enable", ConstantVectorSource([1.0]))
    builder.Connect(target.get_output_port(), generator.GetInputPort("target_position_W"))
    builder.Connect(pose.get_output_port(), generator.GetInputPort("X_WS"))
    builder.Connect(enable.get_output_port(), generator.GetInputPort("enable"))
    logger = LogVectorOutput(generator.GetOutputPort("reference_input"), builder, PERIOD)
    return builder.Build(), logger


def test_two_diagrams_at_once_match_a_lone_run():
    config = JointTrajectoryConfig()
    before = copy.deepcopy(config)
    p_WT = p_WT_for([1.0, 0.8, 1.2])
    diagrams = [_make_diagram(config, [0.0, 0.1, 0.2], p_WT, X_WS_TILTED) for _ in range(3)]
    simulators = [Simulator(diagram) for diagram, _ in diagrams]
    for simulator in simulators:
        simulator.Initialize()
    # Two diagrams advanced in turn, a third run alone afterwards.
    for k in range(1, 81):
        simulators[0].AdvanceTo(k * 0.25)
        simulators[1].AdvanceTo(k * 0.25)
    simulators[2].AdvanceTo(20.0)
    logs = [
        logger.FindLog(simulator.get_context()).data()
        for (_, logger), simulator in zip(diagrams, simulators, strict=True)
    ]
    assert logs[0].shape[1] == round(20.0 / PERIOD) + 1
    assert np.array_equal(logs[0], logs[1]) and np.array_equal(logs[0], logs[2])
    expected = inverse_kinematics(target_in_arm_frame(X_WS_TILTED, p_WT)).theta
    np.testing.assert_allclose(logs[0][:3, -1], expected, rtol=0, atol=1e-9)
    assert config == before


class _SpyRuckig:
    """Wraps ruckig.Ruckig; fails the test if a non-finite input reaches it."""

    calls = 0

    def __init__(self, dofs):
        self._ruckig = _REAL_RUCKIG(dofs)

    def calculate(self, inp, trajectory):
        for name in (
            "current_position",
            "current_velocity",
            "current_acceleration",
            "target_position",
            "target_velocity",
            "target_acceleration",
        ):
            values = np.array(getattr(inp, name))
            assert np.all(np.isfinite(values)), f"{name} = {values} reached ruckig"
        type(self).calls += 1
        return self._ruckig.calculate(inp, trajectory)


_REAL_RUCKIG = ruckig_moves.Ruckig


def test_nan_target_never_reaches_ruckig(monkeypatch):
    monkeypatch.setattr(ruckig_moves, "Ruckig", _SpyRuckig)
    _SpyRuckig.calls = 0
    p_AT = np.array([0.7, 0.9, 1.3])
    good = p_WT_for(p_AT)
    # Not finite at the very first rising edge: held at rest, counted.
    run = Run([math.nan, 0.0, 1.0]).step(3)
    assert run.output("rejected_inputs")[0] == 3.0
    np.testing.assert_array_equal(run.log[:, 0:9], np.zeros((4, 9)))
    run.set(p_WT=good)
    run.step(60)
    assert np.max(np.abs(run.v) / V_MAX) > 0.9
    run.set(p_WT=[0.0, math.inf, 0.0])
    run.settle()
    bad_until_rest = run.output("rejected_inputs")[0] - 3.0
    assert bad_until_rest == len(run.rows) - 1 - 63
    run.set(p_WT=good, X_WS=RigidTransform([math.nan, 0.0, 0.0]))
    run.step(5)
    # Not a rotation (release builds of Drake do not check this themselves).
    run.set(X_WS=RigidTransform(RotationMatrix(np.diag([1.0, 1.0, 2.0])), [0, 0, 0]))
    run.step(4)
    run.set(X_WS=X_WS_TILTED, enable=math.nan)
    run.step(5)
    assert run.system.rejected_inputs(run.context) == 3 + bad_until_rest + 14
    np.testing.assert_array_equal(run.v, np.zeros(3))
    # Last good p_AT is kept; outputs stay finite throughout.
    assert np.all(np.isfinite(run.log))
    np.testing.assert_allclose(run.output("p_AT"), p_AT, rtol=0, atol=1e-12)
    limit_ratios(run.log)
    run.set(enable=1.0)
    run.settle()
    np.testing.assert_allclose(run.q, expected_goal(p_AT), rtol=0, atol=1e-9)
    assert _SpyRuckig.calls > 100  # the spy really was in the loop


def test_a_ruckig_synchronisation_failure_does_not_stop_the_arm():
    # A state met while retargeting at random (ruckig 0.19.4): time
    # synchronisation fails in step 2 and the binding raises.
    q = np.array([1.964525619234285, 1.0716834703790044, 0.710156992291743])
    v = np.array([0.052929687500000044, 0.08476128507317066, 0.035296696823243094])
    a = np.array([-0.006249999999999992, -0.04099749105005148, 0.05])
    goal = np.array([1.8504183250048882, 1.969681780986579, 1.8186717631114808])
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = q, v, a
    inp.target_position = goal
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = V_MAX, A_MAX, J_MAX
    with pytest.raises(RuckigError, match="step 2"):
        Ruckig(3).calculate(inp, Trajectory(3))
    system = JointTrajectoryGenerator(CONFIG, [0.0, 0.0, 0.0])
    rows = [np.concatenate([q, v, a])]
    plan, duration = joint_trajectory._NO_PLAN, 0.0
    for _ in range(400):
        # The generator's own step (private: no IK target lands exactly here).
        end, duration, plan = system._follow_plan(
            tuple(np.split(rows[-1], 3)), goal, system._limits, plan, duration
        )
        plan = joint_trajectory._NO_PLAN if plan is None else plan
        rows.append(np.concatenate(end))
    log = np.array(rows)
    limit_ratios(log)
    np.testing.assert_allclose(log[-1], np.concatenate([goal, np.zeros(6)]), rtol=0, atol=1e-9)


def test_short_move_from_rest_lands_where_ruckig_lands():
    """From rest, a goal closer than the settle distance (what dynamic
    correction does to a held target) is reached in one period without a
    ruckig call; the result must be ruckig's own: the goal, at rest."""
    rng = np.random.default_rng(7)
    generator = JointTrajectoryGenerator(CONFIG, (0.3, 0.4, 0.5))
    settle = generator._settle_distance
    # 2 j (T/8)³ with the default limits: 9.5e-8 rad.
    np.testing.assert_allclose(settle, 2.0 * J_MAX * (PERIOD / 8.0) ** 3, rtol=1e-15)
    zeros = np.zeros(3)
    for _ in range(200):
        q = rng.uniform([-3.0, -0.4, 0.1], [3.0, 3.0, 3.0])
        goal = q + rng.uniform(-1.0, 1.0, 3) * settle
        moves, limits = generator._moves, generator._limits
        move, _ = moves.plan(q, zeros, zeros, goal, limits, 0.0)
        q_next, v_next, a_next = moves.step_along(move, goal, 0, limits)
        np.testing.assert_array_equal(q_next, goal)
        assert not v_next.any() and not a_next.any()
    # Through the update itself: at rest, a target whose joint solution is
    # 5e-8 rad away from every joint moves the arm exactly there.
    q0 = np.array([0.3, 0.4, 0.5])
    goal = q0 + 5e-8
    run = Run(p_WT_for(forward_kinematics(goal)), q0=q0)
    run.step(1)
    solution = inverse_kinematics(run.output("p_AT")).theta
    np.testing.assert_array_equal(run.q, solution)
    np.testing.assert_allclose(run.q, goal, atol=1e-12)
    assert not run.v.any() and not run.a.any()


# ------------------------------------------------------- the goal's drift


def turning(yaw_rate, t):
    """X_WS_TILTED turned about W's z by yaw_rate · t."""
    return RigidTransform(RollPitchYaw(0.05, -0.03, 0.2 + yaw_rate * t), [0.2, -0.1, 0.05])


def drift_run(yaw_rate, seconds, config=CONFIG):
    """At rest on a target fixed in W, then the satellite turns at
    ``yaw_rate`` for ``seconds``: the run, and the goal of every period."""
    p_WT = p_WT_for([1.1, 0.6, 1.4])
    run = Run(p_WT, config=config).settle()
    goals = []
    for k in range(1, int(round(seconds / PERIOD)) + 1):
        X_WS = turning(yaw_rate, k * PERIOD)
        run.set(X_WS=X_WS)
        run.step(1)
        goals.append(expected_goal(target_in_arm_frame(X_WS, p_WT), run.q[0]))
    return run, np.array(goals), p_WT


def test_a_drifting_goal_is_followed_smoothly():
    """The satellite turning at 1 mrad/s moves the goal every period (as its
    reaction to the arm does with dynamic correction). The reference follows
    through the low-pass: no correction pulse in every period (a plan towards
    each new goal put ~0.2 a_max into each), no lag but the hold of the
    goal over a period, and exact rest on the goal once the satellite
    stops."""
    run, goals, p_WT = drift_run(1e-3, 30.0)
    log = run.log[-len(goals) :]
    limit_ratios(run.log)
    rate = np.diff(goals, axis=0)[-1] / PERIOD
    assert np.max(np.abs(rate)) > 5e-4  # the goal really drifts
    steady = log[-80:]  # the last 10 s, 20 s (60 / ω) after the drift began
    # The goal's own acceleration (the turn is not a straight line in joint
    # space) and nothing more; its change over a period, smooth.
    goal_acceleration = np.diff(goals[-3:], 2, axis=0)[0] / PERIOD**2
    np.testing.assert_allclose(steady[-1, 6:9], goal_acceleration, rtol=0, atol=1e-6)
    assert np.max(np.abs(np.diff(steady[:, 6:9], axis=0)) / PERIOD / J_MAX) < 1e-3
    np.testing.assert_allclose(steady[-1, 3:6], rate, rtol=1e-2, atol=1e-7)
    # No lag (in time, on the joint that moves most) beyond the goal's hold
    # over the period that the reference's state runs ahead of.
    joint = np.argmax(np.abs(rate))
    assert abs((goals[-1, joint] - run.q[joint]) / rate[joint]) < PERIOD
    # The satellite stops: the arm comes to rest exactly on the goal.
    run.settle()
    final = expected_goal(target_in_arm_frame(turning(1e-3, 30.0), p_WT), run.q[0])
    np.testing.assert_allclose(run.q, final, rtol=0, atol=1e-9)
    limit_ratios(run.log)


def test_without_dynamic_correction_a_turning_satellite_does_not_move_the_arm():
    config = dataclasses.replace(CONFIG, dynamic_correction=False)
    run, _, _ = drift_run(1e-3, 5.0, config)
    np.testing.assert_array_equal(run.log[-40:, 0:3], np.tile(run.q, (40, 1)))
    assert not run.v.any() and not run.a.any()


def test_a_fast_drift_is_replanned_without_a_jump():
    """A satellite turning at 50 mrad/s drags the goal beyond the low-pass's
    reach (0.5 mrad, the limits): ruckig's move takes over the whole
    reference, continuously, and the limits hold throughout."""
    run, goals, p_WT = drift_run(0.05, 8.0)
    ratios = limit_ratios(run.log)  # includes: no step in q, v
    assert ratios["v"] > 0.2  # the move really chases the goal
    run.settle()
    final = expected_goal(target_in_arm_frame(turning(0.05, 8.0), p_WT), run.q[0])
    np.testing.assert_allclose(run.q, final, rtol=0, atol=1e-9)


def test_a_move_keeps_its_plan_while_its_goal_drifts_a_little():
    """During a move, a drift of the goal below 0.5 mrad does not replan it:
    the reference is ruckig's one plan from rest to the first period's goal,
    sampled every period (a plan towards each new goal put a correction
    pulse into every period). A larger drift replans towards the goal of
    the moment, without a jump, and the arm ends at rest on the last goal."""
    rate = 1e-4
    p_WT = p_WT_for([1.1, 0.6, 1.4])
    q0 = (0.3, 0.2, 0.5)
    run = Run(p_WT, turning(rate, PERIOD), q0=q0)
    run.step(1)
    goal0 = expected_goal(target_in_arm_frame(turning(rate, PERIOD), p_WT), q0[0])
    inp = InputParameter(3)
    inp.current_position, inp.target_position = q0, goal0
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = V_MAX, A_MAX, J_MAX
    plan = Trajectory(3)
    Ruckig(3).calculate(inp, plan)
    held = 0
    for k in range(2, int(plan.duration / PERIOD)):
        X_WS = turning(rate, k * PERIOD)
        run.set(X_WS=X_WS)
        run.step(1)
        goal = expected_goal(target_in_arm_frame(X_WS, p_WT), q0[0])
        planned = np.concatenate(plan.at_time(k * PERIOD))
        if np.max(np.abs(goal - goal0)) > 5e-4:
            # Replanned: the state continues, the plan heads elsewhere.
            assert np.max(np.abs(run.log[-1, :9] - planned)) > 1e-9
            break
        np.testing.assert_allclose(run.log[-1, :9], planned, rtol=0, atol=1e-12)
        held += 1
    else:
        raise AssertionError("the goal never drifted beyond 0.5 mrad")
    assert held * PERIOD > 4.0  # the plan really was followed (5.5 s of 11.3)
    run.settle()
    final = expected_goal(target_in_arm_frame(X_WS, p_WT), q0[0])
    np.testing.assert_allclose(run.q, final, rtol=0, atol=1e-9)
    limit_ratios(run.log)
