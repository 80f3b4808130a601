"""The SAROS diagram as API: exported ports, embedding, and its monitors
against independent computations (the plant's own functions, Newton-Euler)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import RungeKutta3Integrator, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from saros_drake import INPUT_NAMES, OUTPUT_NAMES, SarosConfig, make_saros_diagram, make_simulator
from saros_drake.config import Event
from saros_drake.diagram import add_saros
from saros_drake.kinematics import attitude_angles
from saros_drake.newton_euler import arm_inverse_dynamics

ATTITUDE = [0.17453292519943295, -0.08726646259971647, 0.2617993877991494]


def test_exported_ports_are_the_documented_ones():
    diagram, _ = make_saros_diagram(SarosConfig())
    inputs = [diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())]
    outputs = [diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())]
    assert inputs == list(INPUT_NAMES)
    assert outputs == list(OUTPUT_NAMES)
    for name in ("attitude_command", "attitude_feedforward_torque", "target_position_W"):
        assert diagram.GetInputPort(name).size() == 3
    for name in ("satellite_control_enable", "robot_enable"):
        assert diagram.GetInputPort(name).size() == 1
    assert diagram.GetOutputPort("ensemble_inertia_S").size() == 9
    assert diagram.GetOutputPort("distance_error").size() == 1


def test_builder_does_not_mutate_the_config():
    config = SarosConfig()
    config.initial_state.joint_positions = [0.1, 0.2, 0.3]
    before = repr(config)
    make_saros_diagram(config)
    assert repr(config) == before


def _eval(saros, name, root_context):
    """An output of ``saros`` evaluated on the root context."""
    port = saros.outputs[name]
    return port.Eval(port.get_system().GetMyContextFromRoot(root_context))


def _outer(robot_enable, feedforward=None):
    """An outer builder with the SAROS diagram in it, its exported inputs
    driven by the outer diagram's own constant sources: (builder, inner,
    saros)."""
    builder = DiagramBuilder()
    inner, saros = make_saros_diagram(SarosConfig())
    builder.AddSystem(inner)
    sources = {
        "attitude_command": ATTITUDE,
        "target_position_W": [1.6, 0.3, 1.9],
        "satellite_control_enable": [1.0],
        "robot_enable": [robot_enable],
    }
    if feedforward is not None:
        sources["attitude_feedforward_torque"] = feedforward
    for name, value in sources.items():
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), inner.GetInputPort(name))
    return builder, inner, saros


def _embedded_run(duration):
    """The outer diagram with the robot on, run for ``duration`` s."""
    builder, inner, saros = _outer(robot_enable=1.0)
    logs = {
        name: LogVectorOutput(inner.GetOutputPort(name), builder, 0.25)
        for name in ("attitude_angles", "distance_error", "actuator_torque")
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    saros.set_initial_state(simulator.get_mutable_context())
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return {name: log.FindLog(context).data().T for name, log in logs.items()}


def test_embedded_in_an_outer_diagram_with_its_own_sources():
    logs = _embedded_run(90.0)
    # The outer diagram's command is reached and its target point too.
    np.testing.assert_allclose(logs["attitude_angles"][-1], ATTITUDE, atol=3e-4)
    assert logs["distance_error"][-1, 0] < 1e-3
    assert logs["distance_error"][0, 0] > 0.3


def test_feedforward_torque_adds_before_saturation():
    torques = []
    for feedforward in (None, [1.0, -2.0, 0.5]):
        builder, inner, _ = _outer(robot_enable=0.0, feedforward=feedforward)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        # Just after the first sample at t = 0, before anything has moved.
        simulator.AdvanceTo(1e-3)
        torques.append(
            inner.GetOutputPort("actuator_torque").Eval(
                inner.GetMyContextFromRoot(simulator.get_context())
            )
        )
    np.testing.assert_allclose(torques[1] - torques[0], [1.0, -2.0, 0.5], atol=1e-12)
    # Without feed-forward: kp times the rotation-vector error at rest.
    assert np.all(np.abs(torques[0]) > 1.0)


@pytest.fixture(scope="module")
def mid_reach():
    """A diagram context in the middle of a reach, the satellite tumbling."""
    config = SarosConfig()
    config.initial_state.attitude = [0.3, -0.2, 0.5]
    config.initial_state.angular_velocity_S = [0.01, -0.02, 0.015]
    config.initial_state.position_W = [0.2, -0.1, 0.3]
    config.initial_state.velocity_W = [0.001, 0.002, -0.001]
    config.scenario.events = [Event(time=0.0, satellite_control=True, robot=True)]
    builder = DiagramBuilder()
    saros = add_saros(builder, config)
    for name, value in {
        "attitude_command": [0.3, -0.2, 0.5],
        "target_position_W": [1.2, 1.1, 2.4],
        "satellite_control_enable": [1.0],
        "robot_enable": [1.0],
    }.items():
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), saros.inputs[name])
    diagram = builder.Build()
    simulator = Simulator(diagram)
    saros.set_initial_state(simulator.get_mutable_context())
    contexts = []
    for t in (3.0, 7.3, 12.9, 20.1):
        simulator.AdvanceTo(t)
        contexts.append(simulator.get_context().Clone())
    return saros, contexts


def test_monitor_com_and_inertia_equal_the_plant_computation(mid_reach):
    saros, contexts = mid_reach
    plant = saros.plant
    bodies = [body.index() for body in saros.chaser.bodies]
    for context in contexts:
        plant_context = plant.GetMyContextFromRoot(context)
        com = plant.CalcCenterOfMassPositionInWorld(plant_context, [saros.chaser.model_instance])
        np.testing.assert_allclose(_eval(saros, "ensemble_com_W", context), com, atol=1e-12)
        frame_S = saros.chaser.satellite.body_frame()
        M_SSo_S = plant.CalcSpatialInertia(plant_context, frame_S, bodies)
        I_Scm_S = M_SSo_S.Shift(M_SSo_S.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(
            _eval(saros, "ensemble_inertia_S", context).reshape(3, 3),
            I_Scm_S,
            rtol=1e-12,
            atol=1e-9,
        )
        X_WS = plant.EvalBodyPoseInWorld(plant_context, saros.chaser.satellite)
        np.testing.assert_allclose(
            _eval(saros, "attitude_angles", context), attitude_angles(X_WS.rotation()), atol=1e-14
        )
        p_WE = saros.chaser.end_effector.CalcPoseInWorld(plant_context).translation()
        np.testing.assert_allclose(
            _eval(saros, "end_effector_position_W", context), p_WE, atol=1e-14
        )


def test_robot_torque_on_satellite_equals_newton_euler(mid_reach):
    saros, contexts = mid_reach
    plant = saros.plant
    chaser = saros.chaser
    largest = 0.0
    for context in contexts:
        plant_context = plant.GetMyContextFromRoot(context)
        vdot = plant.get_generalized_acceleration_output_port().Eval(plant_context)
        v = plant.GetVelocities(plant_context)
        q = plant.GetPositions(plant_context)
        X_WS = plant.EvalBodyPoseInWorld(plant_context, chaser.satellite)
        R_WS = X_WS.rotation().matrix()
        start = chaser.satellite.floating_velocities_start_in_v()
        w_WS_W = v[start : start + 3]
        alpha_WS_W, a_WS_W = vdot[start : start + 3], vdot[start + 3 : start + 6]
        joints = [joint.velocity_start() for joint in chaser.joints]
        theta = q[[joint.position_start() for joint in chaser.joints]]
        expected = arm_inverse_dynamics(
            theta,
            v[joints],
            vdot[joints],
            w_WS_S=R_WS.T @ w_WS_W,
            alpha_WS_S=R_WS.T @ alpha_WS_W,
            a_WSo_S=R_WS.T @ a_WS_W,
        )
        torque = _eval(saros, "robot_torque_on_satellite", context)
        force = _eval(saros, "robot_force_on_satellite", context)
        np.testing.assert_allclose(torque, expected.torque_on_satellite_S, atol=1e-8)
        np.testing.assert_allclose(force, expected.force_on_satellite_S, atol=1e-8)
        np.testing.assert_allclose(
            _eval(saros, "joint_torques", context), expected.joint_torques, atol=1e-8
        )
        largest = max(largest, np.max(np.abs(torque)))
    assert largest > 0.1  # the check is not of zeros


def test_chaser_pose_output_is_the_satellite_pose(mid_reach):
    saros, contexts = mid_reach
    context = contexts[0]
    X_WS = _eval(saros, "chaser_pose", context)
    expected = saros.plant.EvalBodyPoseInWorld(
        saros.plant.GetMyContextFromRoot(context), saros.chaser.satellite
    )
    np.testing.assert_allclose(X_WS.GetAsMatrix4(), expected.GetAsMatrix4(), atol=0)
    assert isinstance(X_WS, RigidTransform)


def test_attitude_torque_reaches_the_plant_as_the_pids_spatial_force(mid_reach):
    """add_saros applies the PID's torque_W through the plant's applied
    generalized force input; the plant must accelerate exactly as under the
    PID's own ``spatial_force`` output (a pure torque at the satellite CoM)."""
    saros, contexts = mid_reach
    plant = saros.plant
    pid = saros.attitude_pid
    for context in contexts:
        plant_context = plant.GetMyContextFromRoot(context)
        torque_W = pid.GetOutputPort("torque_W").Eval(pid.GetMyContextFromRoot(context))
        assert np.abs(torque_W).max() > 1e-3  # the PID is at work here
        in_diagram = plant.EvalTimeDerivatives(plant_context).CopyToVector()
        # The same plant state and joint torques, the torque now as the
        # PID's spatial force, in a context of the plant alone.
        alone = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(alone, plant.GetPositionsAndVelocities(plant_context))
        actuation_port = plant.get_actuation_input_port(saros.chaser.model_instance)
        actuation_port.FixValue(alone, actuation_port.Eval(plant_context))
        plant.get_applied_spatial_force_input_port().FixValue(
            alone, pid.GetOutputPort("spatial_force").Eval(pid.GetMyContextFromRoot(context))
        )
        expected = plant.EvalTimeDerivatives(alone).CopyToVector()
        np.testing.assert_allclose(in_diagram, expected, rtol=1e-12, atol=1e-14)


def test_make_simulator_applies_initial_velocities_and_integrator():
    config = SarosConfig()
    config.initial_state.angular_velocity_S = [0.01, -0.02, 0.005]
    config.initial_state.velocity_W = [0.1, 0.0, -0.05]
    diagram, saros = make_saros_diagram(config)
    simulator = make_simulator(diagram, saros)
    plant_context = saros.plant.GetMyContextFromRoot(simulator.get_context())
    V_WS = saros.plant.EvalBodySpatialVelocityInWorld(plant_context, saros.chaser.satellite)
    R_WS = saros.plant.EvalBodyPoseInWorld(plant_context, saros.chaser.satellite).rotation()
    np.testing.assert_allclose(R_WS.inverse() @ V_WS.rotational(), [0.01, -0.02, 0.005], atol=1e-15)
    np.testing.assert_allclose(V_WS.translational(), [0.1, 0.0, -0.05], atol=1e-15)
    integrator = simulator.get_integrator()
    assert isinstance(integrator, RungeKutta3Integrator)
    assert integrator.get_target_accuracy() == config.simulator.accuracy
    assert integrator.get_maximum_step_size() == config.simulator.max_step_size

    # In a builder of the caller's: an input left open is named by its
    # exported name before any simulated time passes.
    builder = DiagramBuilder()
    saros = add_saros(builder, SarosConfig())
    for name, value in (
        ("attitude_command", [0.0, 0.0, 0.0]),
        ("target_position_W", [3.0, 0.0, 1.5]),
        ("satellite_control_enable", [1.0]),
    ):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), saros.inputs[name])
    with pytest.raises(ValueError, match="SAROS input 'robot_enable' is not connected"):
        make_simulator(builder.Build(), saros)


@pytest.mark.parametrize(
    ("arguments", "named"),
    [
        ((None, SarosConfig()), "builder"),
        ((DiagramBuilder(), None), "config"),
        ((DiagramBuilder(), {"plant": {}}), "config"),
        ((DiagramBuilder(), SarosConfig(), "meshcat"), "meshcat"),
    ],
)
def test_add_saros_names_a_wrong_argument(arguments, named):
    with pytest.raises(TypeError, match=f"^{named} must be"):
        add_saros(*arguments)
