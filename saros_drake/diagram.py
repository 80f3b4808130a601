"""The SAROS diagram: the chaser plant and its controllers, as reusable API.

``add_saros(builder, config)`` adds everything to a caller's builder and
returns the ports below; ``make_saros_diagram(config)`` returns a Diagram that
exports them under the same names. A scenario run wires the sequencer to the
inputs; a larger GNC diagram wires its own systems instead.

Exported ports (the stable API; sizes, units, frames), as declared in
saros_drake.signals (``python -m saros_drake.signals ports`` prints these
tables; tests/test_signals.py checks them and the ports against it):

========================================  ====  =========================================
input                                     size  meaning
========================================  ====  =========================================
``attitude_command``                      3     commanded attitude, 1-2-3 angles of R_WC
                                                (rad)
``attitude_feedforward_torque``           3     added to the PID torque before
                                                saturation; zero when unconnected (N·m,
                                                in S)
``target_position_W``                     3     p_WT, the target point (m, in W)
``satellite_control_enable``              1     > 0.5: attitude control (propulsion) on;
                                                logged as 0 or 1
``robot_enable``                          1     > 0.5: robot (trajectory generator) on;
                                                logged as 0 or 1
========================================  ====  =========================================

========================================  ====  =========================================
output                                    size  meaning
========================================  ====  =========================================
``chaser_pose``                           -     RigidTransform X_WS (abstract)
``attitude_angles``                       3     1-2-3 angles (roll, pitch, yaw) of R_WS
                                                (rad)
``satellite_angular_velocity``            3     w_WS_S, the satellite's angular velocity
                                                (rad/s, in S)
``actuator_torque``                       3     attitude actuator torque (N·m, in S)
``actuator_torque_W``                     3     the same torque as applied, held in W
                                                between controller samples (N·m, in W)
``satellite_angular_acceleration_W``      3     α_WS_W, the satellite's angular
                                                acceleration (rad/s², in W)
``robot_torque_on_satellite``             3     the arm's torque on the satellite about
                                                its CoM, through joint1 (N·m, in S)
``robot_force_on_satellite``              3     the arm's force on the satellite,
                                                through joint1 (N, in S)
``joint_positions``                       3     measured θ (rad)
``joint_velocities``                      3     measured θ̇ (rad/s)
``joint_accelerations``                   3     measured θ̈ (rad/s²)
``desired_joint_positions``               3     the servo's reference θ_d: ruckig's plan
                                                at the current time (rad)
``desired_joint_velocities``              3     its θ̇_d (rad/s)
``desired_joint_accelerations``           3     its θ̈_d (rad/s²)
``joint_torques``                         3     servo torque applied at the joints,
                                                along each joint's axis on its child
                                                link (N·m)
``joint_feedforward_torques``             3     the model's part of it, before the limit
                                                (N·m)
``compensation_torque_W``                 3     cooperative control: the predicted arm
                                                reaction the actuator cancels this
                                                period (N·m, in W)
``trajectory_time_scale``                 1     ruckig's limits scaled by s (v), s² (a),
                                                s³ (j) for the current move (1: as
                                                configured)
``end_effector_position_W``               3     p_WE, the end effector (m, in W)
``distance_error``                        1     |p_WE - p_WT| (m)
``target_reachable``                      1     1 when the last target was reachable
``ensemble_com_W``                        3     the ensemble's CoM (m, in W)
``ensemble_inertia_S``                    9     the ensemble's inertia about its CoM,
                                                row-major (kg·m², in S)
``satellite_position_W``                  3     p_WS, the satellite's CoM (m, in W)
``plant_state``                           19    the plant's state [q; v] in Drake's
                                                order: quaternion, m, rad; rad/s, m/s
                                                (SI)
========================================  ====  =========================================
"""

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    InputPort,
    OutputPort,
)
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.primitives import Adder, Demultiplexer, MatrixGain, PassThrough, Saturation
from pydrake.visualization import ApplyVisualizationConfig

from saros_drake.arm_dynamics import ArmDynamics
from saros_drake.config import InitialState, SarosConfig, validate_config
from saros_drake.kinematics import instance_of, rotation_from_attitude_angles
from saros_drake.model import ChaserHandles, TargetHandles, add_chaser, add_target
from saros_drake.systems.attitude_pid import AttitudePid
from saros_drake.systems.joint_reference import make_joint_reference
from saros_drake.systems.joint_reference import output_sizes as joint_reference_output_sizes
from saros_drake.systems.joint_trajectory import JointTrajectoryGenerator
from saros_drake.systems.monitors import ChaserMonitor

# The exported ports in port order (the order of the registry, signals.py,
# is the log's column order); tests/test_signals.py checks the two name
# the same ports with the same sizes.
INPUT_NAMES = (
    "attitude_command",
    "attitude_feedforward_torque",
    "target_position_W",
    "satellite_control_enable",
    "robot_enable",
)
OUTPUT_NAMES = (
    "chaser_pose",
    "satellite_position_W",
    "attitude_angles",
    "satellite_angular_velocity",
    "actuator_torque",
    "actuator_torque_W",
    "satellite_angular_acceleration_W",
    "robot_torque_on_satellite",
    "robot_force_on_satellite",
    "joint_positions",
    "joint_velocities",
    "joint_accelerations",
    "desired_joint_positions",
    "desired_joint_velocities",
    "desired_joint_accelerations",
    "joint_torques",
    "joint_feedforward_torques",
    "compensation_torque_W",
    "trajectory_time_scale",
    "end_effector_position_W",
    "distance_error",
    "target_reachable",
    "ensemble_com_W",
    "ensemble_inertia_S",
    "plant_state",
)


@dataclass(frozen=True)
class Saros:
    """What :func:`add_saros` put into the builder."""

    config: SarosConfig
    plant: MultibodyPlant
    scene_graph: SceneGraph
    chaser: ChaserHandles
    target: TargetHandles
    attitude_pid: AttitudePid
    joint_trajectory: JointTrajectoryGenerator
    monitor: ChaserMonitor
    inputs: dict[str, InputPort]
    outputs: dict[str, OutputPort]
    #: The target's handle point p_WH (m, in W): a scenario's first target.
    handle_position_W: np.ndarray

    def set_initial_state(self, root_context: Context) -> None:
        """Writes ``config.initial_state`` (pose, velocities, joint angles)
        into the plant's part of ``root_context``, the root context of
        the outermost diagram that holds these systems."""
        set_initial_state(
            self.plant,
            self.chaser,
            self.config.initial_state,
            self.plant.GetMyMutableContextFromRoot(root_context),
        )

    def mass_properties(self, root_context: Context) -> list[SpatialInertia]:
        """The chaser's bodies' spatial inertias M_BBo_B (satellite, link0,
        link1, link2) that the plant's part of ``root_context`` holds."""
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        return [body.CalcSpatialInertiaInBodyFrame(plant_context) for body in self.chaser.bodies]

    def set_mass_properties(self, root_context: Context, M_BBo_B: list[SpatialInertia]) -> None:
        """Gives the chaser's bodies (satellite, link0, link1, link2) the
        spatial inertias ``M_BBo_B`` (each about its origin, in its frame) in
        ``root_context``: the plant's parameters and the monitor's copy of
        them. The controllers' models keep the nominal values (what a real
        controller knows), so this is a plant that differs from its model."""
        if len(M_BBo_B) != len(self.chaser.bodies):
            raise ValueError(
                f"M_BBo_B: {len(M_BBo_B)} spatial inertias given, the chaser has "
                f"{len(self.chaser.bodies)} bodies (satellite, link0, link1, link2)"
            )
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        for body, M in zip(self.chaser.bodies, M_BBo_B, strict=True):
            body.SetSpatialInertiaInBodyFrame(plant_context, M)
        self.monitor.set_mass_properties(
            self.monitor.GetMyMutableContextFromRoot(root_context), M_BBo_B
        )


def _selector(rows: list[int], size: int) -> np.ndarray:
    selection = np.zeros((len(rows), size))
    selection[np.arange(len(rows)), rows] = 1.0
    return selection


def add_chaser_and_target(builder: DiagramBuilder, config: SarosConfig):
    """A plant built from ``config.plant`` (AddMultibodyPlant; not finalized)
    and its SceneGraph, named "plant" and "scene_graph", with the chaser and
    the target welded at ``config.target``: (plant, scene_graph, chaser,
    target). Every diagram that shares a run's state layout (the HIL
    diagram's and the replay's too) builds it so."""
    plant, scene_graph = AddMultibodyPlant(config.plant, builder)
    chaser = add_chaser(plant)
    X_WT = RigidTransform(
        RotationMatrix(rotation_from_attitude_angles(config.target.attitude)),
        config.target.position_W,
    )
    return plant, scene_graph, chaser, add_target(plant, X_WT)


def add_saros(
    builder: DiagramBuilder, config: SarosConfig, meshcat: Meshcat | None = None
) -> Saros:
    """Adds the chaser plant, its controllers and monitors to ``builder``.

    ``config`` is validated and copied; the builder never writes into it.
    The plant is built from ``config.plant`` (AddMultibodyPlant). With a
    ``meshcat``, ``config.visualization`` is applied (ApplyVisualizationConfig)
    to draw into it; without one, no visualizer is added. The returned
    ``inputs`` must be connected by the caller (except
    ``attitude_feedforward_torque``, which may stay open); ``outputs`` are
    free to use.
    """
    instance_of(builder, DiagramBuilder, "builder")
    if meshcat is not None:
        instance_of(meshcat, Meshcat, "meshcat")
    config = validate_config(copy.deepcopy(instance_of(config, SarosConfig, "config")))
    plant, scene_graph, chaser, target = add_chaser_and_target(builder, config)
    initial = config.initial_state
    plant.SetDefaultFloatingBaseBodyPose(chaser.satellite, _initial_pose(initial))
    for joint, angle in zip(chaser.joints, initial.joint_positions, strict=True):
        joint.set_default_angle(angle)
    plant.Finalize()

    attitude_pid = builder.AddNamedSystem(
        "attitude_pid", AttitudePid(config.attitude_control, chaser.satellite.index())
    )
    joint_trajectory = builder.AddNamedSystem("joint_trajectory", make_joint_trajectory(config))
    monitor = builder.AddNamedSystem("monitor", ChaserMonitor(plant, chaser))
    target_fanout = builder.AddNamedSystem("target_position_W", PassThrough(3))
    control_fanout = builder.AddNamedSystem("satellite_control_enable", PassThrough(1))
    builder.Connect(control_fanout.get_output_port(), attitude_pid.GetInputPort("enable"))

    # Plant outputs the monitor derives its signals from (all C++).
    builder.Connect(plant.get_body_poses_output_port(), monitor.GetInputPort("body_poses"))
    builder.Connect(plant.get_state_output_port(), monitor.GetInputPort("plant_state"))
    builder.Connect(
        plant.get_reaction_forces_output_port(), monitor.GetInputPort("reaction_forces")
    )
    builder.Connect(target_fanout.get_output_port(), monitor.GetInputPort("target_position_W"))

    _add_attitude_loop(builder, plant, chaser, monitor, attitude_pid)
    arm = _add_arm_loop(
        builder,
        config,
        plant,
        chaser,
        monitor,
        attitude_pid,
        joint_trajectory,
        target_fanout,
        control_fanout,
    )
    state_outputs = _add_state_outputs(builder, plant, chaser)
    if meshcat is not None:
        visualization = config.visualization
        ApplyVisualizationConfig(
            visualization,
            builder,
            # A null bus of the config's name: Drake then adds no LCM
            # publishers (no Meldis traffic, nothing sent off this machine).
            lcm_buses=ApplyLcmBusConfig({visualization.lcm_bus: None}, builder),
            plant=plant,
            scene_graph=scene_graph,
            meshcat=meshcat,
        )

    inputs = {
        "attitude_command": attitude_pid.GetInputPort("attitude_command"),
        "attitude_feedforward_torque": attitude_pid.GetInputPort("feedforward_torque_S"),
        "target_position_W": target_fanout.get_input_port(),
        "satellite_control_enable": control_fanout.get_input_port(),
        "robot_enable": joint_trajectory.GetInputPort("enable"),
    }
    outputs = {
        "chaser_pose": monitor.GetOutputPort("chaser_pose"),
        "satellite_position_W": state_outputs["satellite_position_W"],
        "attitude_angles": monitor.GetOutputPort("attitude_angles"),
        "satellite_angular_velocity": monitor.GetOutputPort("satellite_angular_velocity"),
        "actuator_torque": attitude_pid.GetOutputPort("torque_S"),
        "actuator_torque_W": attitude_pid.GetOutputPort("torque_W"),
        "satellite_angular_acceleration_W": state_outputs["satellite_angular_acceleration_W"],
        "robot_torque_on_satellite": monitor.GetOutputPort("robot_torque_on_satellite"),
        "robot_force_on_satellite": monitor.GetOutputPort("robot_force_on_satellite"),
        "joint_positions": state_outputs["joint_positions"],
        "joint_velocities": state_outputs["joint_velocities"],
        "joint_accelerations": state_outputs["joint_accelerations"],
        **arm,
        "compensation_torque_W": joint_trajectory.GetOutputPort("compensation_torque_W"),
        "trajectory_time_scale": joint_trajectory.GetOutputPort("time_scale"),
        "end_effector_position_W": monitor.GetOutputPort("end_effector_position_W"),
        "distance_error": monitor.GetOutputPort("distance_error"),
        "target_reachable": joint_trajectory.GetOutputPort("target_reachable"),
        "ensemble_com_W": monitor.GetOutputPort("ensemble_com_W"),
        "ensemble_inertia_S": monitor.GetOutputPort("ensemble_inertia_S"),
        "plant_state": plant.get_state_output_port(),
    }
    assert tuple(inputs) == INPUT_NAMES and tuple(outputs) == OUTPUT_NAMES
    return Saros(
        config=config,
        plant=plant,
        scene_graph=scene_graph,
        chaser=chaser,
        target=target,
        attitude_pid=attitude_pid,
        joint_trajectory=joint_trajectory,
        monitor=monitor,
        inputs=inputs,
        outputs=outputs,
        handle_position_W=target.handle.CalcPoseInWorld(plant.CreateDefaultContext()).translation(),
    )


def make_joint_trajectory(config: SarosConfig) -> JointTrajectoryGenerator:
    """The ruckig generator of a validated ``config`` as :func:`add_saros`
    builds it (the yardstick loop too), with the arm's model when a
    feed-forward (the servo's or the cooperative attitude compensation)
    needs it."""
    attitude = config.attitude_control
    feedforward = config.joint_servo.feedforward or attitude.cooperative
    return JointTrajectoryGenerator(
        config.joint_trajectory,
        config.initial_state.joint_positions,
        dynamics=ArmDynamics(attitude.feedforward_model_error) if feedforward else None,
        servo_feedforward=config.joint_servo.feedforward,
        cooperative=attitude.cooperative,
        feedforward_sampling=attitude.feedforward_sampling,
        torque_budget=attitude.feedforward_torque_budget * np.asarray(attitude.torque_limit),
    )


def _add_attitude_loop(builder, plant, chaser, monitor, attitude_pid) -> None:
    """Attitude control loop: measured pose and rate in, a pure torque on
    the satellite out."""
    builder.Connect(monitor.GetOutputPort("chaser_pose"), attitude_pid.GetInputPort("X_WS"))
    builder.Connect(
        monitor.GetOutputPort("satellite_angular_velocity"),
        attitude_pid.GetInputPort("w_WS_S"),
    )
    # The torque in W as the generalized forces of the satellite's free
    # joint: its first three velocities are w_WS_W and its body origin is
    # the satellite's CoM, so this is the pure torque of the PID's
    # ``spatial_force`` without a Python call per integrator stage (a C++
    # gain on a state output port). The spatial force input stays free.
    w_start = chaser.satellite.floating_velocities_start_in_v()
    torque_to_generalized = np.zeros((plant.num_velocities(), 3))
    torque_to_generalized[w_start : w_start + 3, :] = np.eye(3)
    attitude_actuation = builder.AddNamedSystem(
        "attitude_actuation", MatrixGain(torque_to_generalized)
    )
    builder.Connect(attitude_pid.GetOutputPort("torque_W"), attitude_actuation.get_input_port())
    builder.Connect(
        attitude_actuation.get_output_port(),
        plant.get_applied_generalized_force_input_port(),
    )


def _add_arm_loop(
    builder,
    config: SarosConfig,
    plant,
    chaser,
    monitor,
    attitude_pid,
    joint_trajectory,
    target_fanout,
    control_fanout,
) -> dict[str, OutputPort]:
    """Arm: ruckig trajectory from the current pose (dynamic correction), its
    plan between samples from the C++ reference, then a continuous C++ PID
    servo plus the model's feed-forward, clipped at the torque limit. Returns
    the exported desired-joint and torque outputs."""
    builder.Connect(monitor.GetOutputPort("chaser_pose"), joint_trajectory.GetInputPort("X_WS"))
    builder.Connect(
        monitor.GetOutputPort("satellite_angular_velocity"),
        joint_trajectory.GetInputPort("w_WS_S"),
    )
    builder.Connect(
        attitude_pid.GetOutputPort("feedback_torque_W"),
        joint_trajectory.GetInputPort("feedback_torque_W"),
    )
    builder.Connect(
        target_fanout.get_output_port(),
        joint_trajectory.GetInputPort("target_position_W"),
    )
    if config.attitude_control.cooperative:
        builder.Connect(
            control_fanout.get_output_port(),
            joint_trajectory.GetInputPort("attitude_control_enable"),
        )
        builder.Connect(
            joint_trajectory.GetOutputPort("compensation_torque_S"),
            attitude_pid.GetInputPort("compensation_torque_S"),
        )
    num_joints = len(chaser.joints)
    reference = builder.AddNamedSystem("joint_reference", make_joint_reference(num_joints))
    builder.Connect(joint_trajectory.GetOutputPort("reference_input"), reference.get_input_port())
    reference_parts = builder.AddNamedSystem(
        "joint_reference_parts", Demultiplexer(joint_reference_output_sizes(num_joints))
    )
    builder.Connect(reference.get_output_port(), reference_parts.get_input_port())
    (
        desired_state,
        desired_q,
        desired_v,
        desired_a,
        feedforward_torque,
        reference_state,
    ) = (reference_parts.get_output_port(i) for i in range(6))
    builder.Connect(reference_state, joint_trajectory.GetInputPort("reference_state"))

    servo_config = config.joint_servo
    servo = builder.AddNamedSystem(
        "joint_servo",
        PidController(
            _selector(_joint_state_rows(plant, chaser), _num_states(plant)),
            servo_config.kp,
            servo_config.ki,
            servo_config.kd,
        ),
    )
    builder.Connect(plant.get_state_output_port(), servo.get_input_port_estimated_state())
    builder.Connect(desired_state, servo.get_input_port_desired_state())
    servo_sum = builder.AddNamedSystem("joint_servo_sum", Adder(2, num_joints))
    builder.Connect(servo.get_output_port_control(), servo_sum.get_input_port(0))
    builder.Connect(feedforward_torque, servo_sum.get_input_port(1))
    limit = np.asarray(servo_config.torque_limit, dtype=float)
    torque_limiter = builder.AddNamedSystem("joint_torque_limit", Saturation(-limit, limit))
    builder.Connect(servo_sum.get_output_port(), torque_limiter.get_input_port())
    builder.Connect(
        torque_limiter.get_output_port(),
        plant.get_actuation_input_port(chaser.model_instance),
    )
    return {
        "desired_joint_positions": desired_q,
        "desired_joint_velocities": desired_v,
        "desired_joint_accelerations": desired_a,
        "joint_torques": torque_limiter.get_output_port(),
        "joint_feedforward_torques": feedforward_torque,
    }


def _num_states(plant) -> int:
    return plant.num_positions() + plant.num_velocities()


def _joint_state_rows(plant, chaser) -> list[int]:
    """The rows of the joints' angles, then of their rates, in the plant's state."""
    q_rows = [joint.position_start() for joint in chaser.joints]
    v_rows = [plant.num_positions() + joint.velocity_start() for joint in chaser.joints]
    return q_rows + v_rows


def _add_state_outputs(builder, plant, chaser) -> dict[str, OutputPort]:
    """The exported parts of the plant's state and accelerations, each a C++
    selection gain (no Python per integrator stage)."""
    num_positions, num_velocities = plant.num_positions(), plant.num_velocities()
    num_states = _num_states(plant)
    rows = _joint_state_rows(plant, chaser)
    q_rows, v_rows = rows[: len(chaser.joints)], rows[len(chaser.joints) :]
    w_start = chaser.satellite.floating_velocities_start_in_v()
    position_start = chaser.satellite.floating_positions_start() + 4  # after [qw qx qy qz]
    accelerations = plant.get_generalized_acceleration_output_port()
    state = plant.get_state_output_port()
    # (exported output, system name, plant output, rows), in the order the
    # systems were always added.
    taps = (
        (
            "joint_accelerations",
            "joint_accelerations",
            accelerations,
            [row - num_positions for row in v_rows],
        ),
        (
            "satellite_angular_acceleration_W",
            "satellite_angular_acceleration_W",
            accelerations,
            list(range(w_start, w_start + 3)),
        ),
        ("joint_positions", "joint_positions", state, q_rows),
        (
            "satellite_position_W",
            "satellite_position_W",
            state,
            list(range(position_start, position_start + 3)),
        ),
        ("joint_velocities", "joint_rates", state, v_rows),
    )
    outputs = {}
    for output, name, source, selected in taps:
        size = num_velocities if source is accelerations else num_states
        gain = builder.AddNamedSystem(name, MatrixGain(_selector(selected, size)))
        builder.Connect(source, gain.get_input_port())
        outputs[output] = gain.get_output_port()
    return outputs


def _initial_pose(initial: InitialState) -> RigidTransform:
    return RigidTransform(
        RotationMatrix(rotation_from_attitude_angles(initial.attitude)), initial.position_W
    )


def set_initial_state(
    plant: MultibodyPlant, chaser: ChaserHandles, initial: InitialState, plant_context: Context
) -> None:
    """Writes ``initial`` into ``plant_context``: pose, velocities, angles.

    The default context already holds the pose and joint angles (they are
    the plant's defaults); velocities have no default in Drake, hence this.
    """
    X_WS = _initial_pose(initial)
    plant.SetFreeBodyPose(plant_context, chaser.satellite, X_WS)
    w_WS_W = X_WS.rotation().matrix() @ np.asarray(initial.angular_velocity_S, dtype=float)
    plant.SetFreeBodySpatialVelocity(
        plant_context,
        chaser.satellite,
        SpatialVelocity(w=w_WS_W, v=np.asarray(initial.velocity_W, float)),
    )
    for joint, angle in zip(chaser.joints, initial.joint_positions, strict=True):
        joint.set_angle(plant_context, angle)
        joint.set_angular_rate(plant_context, 0.0)


#: Inputs of :func:`add_saros` that may stay unconnected.
OPTIONAL_INPUTS = ("attitude_feedforward_torque",)


def simulator_config(config: SarosConfig, realtime_rate: float = 0.0) -> SimulatorConfig:
    """The Simulator settings of a SAROS run: a copy of ``config.simulator``,
    paced at ``realtime_rate`` when that is > 0 (``saros run
    --realtime-rate``); 0 keeps the scenario's ``target_realtime_rate``."""
    simulator = copy.deepcopy(config.simulator)
    if realtime_rate > 0.0:
        simulator.target_realtime_rate = realtime_rate
    return simulator


def make_simulator(diagram: Diagram, saros: Saros, *, realtime_rate: float = 0.0) -> Simulator:
    """A Simulator of ``diagram`` (which holds the systems of ``saros``) with
    ``saros.config.simulator`` applied (ApplySimulatorConfig, paced as
    :func:`simulator_config` says) and ``saros.config.initial_state``
    written into its context (velocities included, which have no default in
    Drake), not yet initialized.

    Raises:
        ValueError: naming the :data:`INPUT_NAMES` entry of an input that is
            neither connected nor exported (before any simulated time
            passes, instead of Drake's message about an internal port at the
            first step).
    """
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulator_config(saros.config, realtime_rate), simulator)
    context = simulator.get_mutable_context()
    for name, port in saros.inputs.items():
        # An input the diagram exports under its own name is the caller's to
        # fix in the simulator's context (Drake's message then names it).
        if name in OPTIONAL_INPUTS or diagram.HasInputPort(name):
            continue
        if not port.HasValue(port.get_system().GetMyContextFromRoot(context)):
            raise ValueError(
                f"SAROS input {name!r} is not connected: connect saros.inputs[{name!r}] "
                "to a source (or export it and fix its value) before simulating"
            )
    saros.set_initial_state(context)
    return simulator


def make_saros_diagram(
    config: SarosConfig, meshcat: Meshcat | None = None
) -> tuple[Diagram, Saros]:
    """A Diagram exporting :data:`INPUT_NAMES` and :data:`OUTPUT_NAMES`.

    Returns the diagram and the :class:`Saros` handles inside it (use
    ``saros.set_initial_state(context)`` on a new context to start from the
    configured velocities).
    """
    builder = DiagramBuilder()
    saros = add_saros(builder, config, meshcat)
    return build_exported(builder, saros.inputs, saros.outputs, "saros"), saros


def build_exported(
    builder: DiagramBuilder,
    inputs: dict[str, InputPort],
    outputs: dict[str, OutputPort],
    name: str,
) -> Diagram:
    """Exports ``inputs`` and ``outputs`` under their names and builds."""
    for port_name, port in inputs.items():
        builder.ExportInput(port, port_name)
    for port_name, port in outputs.items():
        builder.ExportOutput(port, port_name)
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram
