"""Checks of saros_drake.newton_euler (Craig's recursion, report Eq. 2.17-2.26).

Three independent references:

* Drake: the floating chaser of ``make_chaser_plant`` through
  ``CalcInverseDynamics`` and through the reaction-force output port.
* pinocchio: the same chaser built here from the spec's numbers with
  pinocchio's own API (our SDF is not read), through ``pin.rnea``.
* closed-form cases worked out by hand.

Tolerance: a vector result x agrees with its reference r when
``max|x - r| <= 1e-9 * max(1, max|r|)``: 1e-9 absolute for loads below 1 N
(or N·m), 1e-9 relative to the vector's largest entry above. The loads here
reach a few hundred N, so a purely absolute 1e-9 would ask for more digits
than double precision carries through a 500 kg satellite's own inertia term
(which is subtracted to isolate the arm's load). The SDF's inertias are
typed with 10 decimals (333.3333333333), 3e-11 kg·m² off the spec's exact
values that ArmInertia() uses; that is well inside this tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.multibody.tree import MultibodyForces

from saros_drake.inertia import box_inertia, parallel_axis
from saros_drake.kinematics import ArmGeometry, p_SA
from saros_drake.model import make_chaser_plant
from saros_drake.newton_euler import ArmInertia, NewtonEulerResult, arm_inverse_dynamics

TOLERANCE = 1e-9

# The spec's numbers (chaser-spec.md, Table 2.1), written out here rather than
# taken from the package, so that the references below do not share them.
SATELLITE_MASS = 500.0
SATELLITE_INERTIA = np.eye(3) * 500.0 * (2.0**2 + 2.0**2) / 12.0
LINK_MASSES = (40.0, 20.0, 20.0)
LINK_COMS = ((0.0, 0.0, 0.25), (0.5, 0.0, 0.0), (0.5, 0.0, 0.0))
ROD_INERTIA = np.diag([20 * (0.01 + 0.01) / 12, 20 * (1 + 0.01) / 12, 20 * (1 + 0.01) / 12])
LINK_INERTIAS = (
    np.diag([40 * (1 + 0.25) / 12, 40 * (1 + 0.25) / 12, 40 * (1 + 1) / 12]),
    ROD_INERTIA,
    ROD_INERTIA,
)
ARM_MASS = sum(LINK_MASSES)


def assert_close(actual, expected, what: str, tolerance: float = TOLERANCE) -> float:
    """Asserts the module's tolerance (see above); returns the error."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    error = float(np.max(np.abs(actual - expected)))
    scale = max(1.0, float(np.max(np.abs(expected))))
    assert error <= tolerance * scale, (
        f"{what}: |error| = {error:.3g} > {tolerance:g} * {scale:.3g}\n"
        f"  actual   {actual.tolist()}\n  expected {expected.tolist()}"
    )
    return error


def random_motion(rng: np.random.Generator) -> dict:
    """A random arm state and satellite motion (all in S where it matters)."""
    return dict(
        theta=rng.uniform(-math.pi, math.pi, 3),
        theta_dot=rng.normal(0.0, 1.0, 3),
        theta_ddot=rng.normal(0.0, 2.0, 3),
        w_WS_S=rng.normal(0.0, 0.5, 3),
        alpha_WS_S=rng.normal(0.0, 1.0, 3),
        a_WSo_S=rng.normal(0.0, 1.0, 3),
    )


def random_rotation(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A uniformly random unit quaternion (w, x, y, z) and its rotation matrix."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return q, R


def satellite_own_load_S(
    w_S, alpha_S, a_S, mass=SATELLITE_MASS, I_S=SATELLITE_INERTIA
) -> tuple[np.ndarray, np.ndarray]:
    """The satellite's own Newton-Euler terms in S: (m a, I α + ω × I ω)."""
    force = mass * np.asarray(a_S)
    torque = I_S @ alpha_S + np.cross(w_S, I_S @ w_S)
    return force, torque


# ----------------------------------------------------------------------------
# Drake.

EXPECTED_VELOCITY_NAMES = [
    "chaser_satellite_wx",
    "chaser_satellite_wy",
    "chaser_satellite_wz",
    "chaser_satellite_vx",
    "chaser_satellite_vy",
    "chaser_satellite_vz",
    "chaser_joint1_w",
    "chaser_joint2_w",
    "chaser_joint3_w",
]


@pytest.fixture(scope="module")
def chaser():
    plant, handles = make_chaser_plant(0.0)
    return plant, handles


def set_drake_state(plant, handles, context, rng, motion):
    """Puts a random satellite pose and motion ``motion`` into ``context``.

    Returns R_WS and vdot, the generalized accelerations in Drake's order.
    """
    q_WS, R_WS = random_rotation(rng)
    p_WS = rng.normal(0.0, 10.0, 3)
    X_WS = RigidTransform(Quaternion(q_WS), p_WS)
    plant.SetFreeBodyPose(context, handles.satellite, X_WS)
    for joint, angle in zip(handles.joints, motion["theta"], strict=True):
        joint.set_angle(context, angle)
    # Drake's floating joint takes the satellite's motion in W: [ω_WS_W,
    # v_WSo_W] then the joint rates (the order test_drake_velocity_order
    # checks), and vdot holds their W-derivatives. The whole vector is set at
    # once: SetFreeBodySpatialVelocity changed its signature between Drake
    # releases.
    v_WSo_W = rng.normal(0.0, 1.0, 3)
    plant.SetVelocities(
        context, np.concatenate([R_WS @ motion["w_WS_S"], v_WSo_W, motion["theta_dot"]])
    )
    vdot = np.concatenate(
        [R_WS @ motion["alpha_WS_S"], R_WS @ motion["a_WSo_S"], motion["theta_ddot"]]
    )
    return R_WS, vdot


def test_drake_velocity_order_is_w_then_v(chaser):
    # The floating-base entries below are read as [ω_WS_W, v_WSo_W] and the
    # joint rates last; make sure that is what this Drake does.
    plant, handles = chaser
    assert list(plant.GetVelocityNames()) == EXPECTED_VELOCITY_NAMES
    for joint, index in zip(handles.joints, (6, 7, 8), strict=True):
        assert joint.velocity_start() == index


def test_drake_masses_are_the_spec(chaser):
    # The satellite's own term below uses the spec's numbers; the SDF must
    # hold the same ones (to its 10 typed decimals).
    plant, handles = chaser
    spatial_inertia = handles.satellite.default_spatial_inertia()
    assert spatial_inertia.get_mass() == pytest.approx(SATELLITE_MASS, abs=1e-12)
    assert_close(spatial_inertia.get_com(), np.zeros(3), "satellite CoM")
    assert_close(
        spatial_inertia.CalcRotationalInertia().CopyToFullMatrix3(),
        SATELLITE_INERTIA,
        "satellite inertia",
    )
    for link, mass, com, inertia in zip(
        handles.links, LINK_MASSES, LINK_COMS, LINK_INERTIAS, strict=True
    ):
        M = link.default_spatial_inertia()
        assert M.get_mass() == pytest.approx(mass, abs=1e-12)
        assert_close(M.get_com(), com, f"{link.name()} CoM")
        # Drake stores the inertia about the body origin; move ours there.
        assert_close(
            M.CalcRotationalInertia().CopyToFullMatrix3(),
            parallel_axis(inertia, mass, com),
            f"{link.name()} inertia about its origin",
        )


def sdf_mass_properties(handles):
    """(ArmInertia, satellite mass, satellite inertia) as the plant holds them."""
    masses, coms, inertias = [], [], []
    for link in handles.links:
        M = link.default_spatial_inertia()
        # Drake keeps the inertia about the body origin; ArmInertia wants it
        # about the CoM.
        M_com = M.Shift(M.get_com())
        masses.append(M.get_mass())
        coms.append(M.get_com())
        inertias.append(M_com.CalcRotationalInertia().CopyToFullMatrix3())
    M_S = handles.satellite.default_spatial_inertia()
    I_S = M_S.CalcRotationalInertia().CopyToFullMatrix3()
    return ArmInertia(masses, coms, inertias), M_S.get_mass(), I_S


@pytest.mark.parametrize("numbers", ["spec", "sdf"])
def test_against_drake_inverse_dynamics(chaser, numbers):
    # "spec": ArmInertia() and the spec's satellite, exact thirds; "sdf": the
    # plant's own numbers (typed with 10 decimals), which removes the 3e-11
    # kg·m² difference and leaves only the arithmetic, checked to 1e-12.
    plant, handles = chaser
    if numbers == "spec":
        inertia, sat_mass, sat_I = ArmInertia(), SATELLITE_MASS, SATELLITE_INERTIA
        tolerance = TOLERANCE
    else:
        inertia, sat_mass, sat_I = sdf_mass_properties(handles)
        tolerance = 1e-12
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(20240517)
    forces = MultibodyForces(plant)
    worst = dict(torque=0.0, force=0.0, moment=0.0)
    for _ in range(150):
        motion = random_motion(rng)
        R_WS, vdot = set_drake_state(plant, handles, context, rng, motion)
        forces.SetZero()
        tau = plant.CalcInverseDynamics(context, vdot, forces)
        ne = arm_inverse_dynamics(**motion, inertia=inertia)

        worst["torque"] = max(
            worst["torque"],
            assert_close(ne.joint_torques, tau[6:], "joint torques", tolerance),
        )

        # tau[:6] is the spatial force [torque about So, force], in W, that the
        # satellite needs from outside; the satellite's own inertia takes its
        # Newton-Euler term, so what the arm supplies is own term - tau[:6].
        own_force_S, own_torque_S = satellite_own_load_S(
            motion["w_WS_S"], motion["alpha_WS_S"], motion["a_WSo_S"], sat_mass, sat_I
        )
        arm_torque_S = own_torque_S - R_WS.T @ tau[0:3]
        arm_force_S = own_force_S - R_WS.T @ tau[3:6]
        worst["force"] = max(
            worst["force"],
            assert_close(ne.force_on_satellite_S, arm_force_S, "force", tolerance),
        )
        worst["moment"] = max(
            worst["moment"],
            assert_close(ne.torque_on_satellite_S, arm_torque_S, "torque So", tolerance),
        )
        # The moment about A is the same load shifted back from So to A.
        assert_close(
            ne.torque_on_satellite_A_S,
            arm_torque_S - np.cross(p_SA, arm_force_S),
            "torque about A",
            tolerance,
        )
    print(f"max |NE - Drake ID| ({numbers}) over 150 states: {worst}")


def test_against_drake_reaction_forces():
    # A continuous plant whose accelerations are produced by forces: the ID
    # torques as joint actuation and the floating-base entries as applied
    # generalized forces. Then the forward dynamics must give back vdot, and
    # the reaction force at joint1 is the satellite's push on link0.
    plant, handles = make_chaser_plant(0.0)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    joint1 = handles.joints[0]
    satellite_frame = handles.satellite.body_frame()
    actuation_port = plant.get_actuation_input_port()
    applied_port = plant.get_applied_generalized_force_input_port()
    reaction_port = plant.get_reaction_forces_output_port()
    # The SDF gives each actuator <effort>100</effort> and Drake's continuous
    # plant clamps the actuation input to it; keep to states whose ID torques
    # are below the limit, or the forward dynamics would not give vdot back.
    effort_limit = min(actuator.effort_limit() for actuator in handles.actuators)
    assert effort_limit == pytest.approx(100.0)
    worst = 0.0
    checked = 0
    while checked < 20:
        motion = random_motion(rng)
        R_WS, vdot = set_drake_state(plant, handles, context, rng, motion)
        tau = plant.CalcInverseDynamics(context, vdot, MultibodyForces(plant))
        if np.max(np.abs(tau[6:])) > 0.95 * effort_limit:
            continue
        checked += 1
        u = np.zeros(plant.num_actuators())
        for actuator, joint in zip(handles.actuators, handles.joints, strict=True):
            u[actuator.input_start()] = tau[joint.velocity_start()]
        base_only = tau.copy()
        base_only[6:] = 0.0
        actuation_port.FixValue(context, u)
        applied_port.FixValue(context, base_only)

        derivatives = plant.EvalTimeDerivatives(context).CopyToVector()
        assert_close(derivatives[plant.num_positions() :], vdot, "forward dynamics vdot")

        # F_CJc_Jc: on the child (link0) at Jc, in Jc. The arm pushes the
        # satellite with its negation; shift it to So and re-express in S.
        F_CJc_Jc = reaction_port.Eval(context)[int(joint1.index())]
        X_SJc = joint1.frame_on_child().CalcPose(context, satellite_frame)
        R_SJc = X_SJc.rotation().matrix()
        force_S = -(R_SJc @ F_CJc_Jc.translational())
        torque_Jc_S = -(R_SJc @ F_CJc_Jc.rotational())
        torque_So_S = torque_Jc_S + np.cross(X_SJc.translation(), force_S)

        ne = arm_inverse_dynamics(**motion)
        worst = max(
            worst,
            assert_close(ne.force_on_satellite_S, force_S, "reaction force"),
            assert_close(ne.torque_on_satellite_A_S, torque_Jc_S, "reaction torque at A"),
            assert_close(ne.torque_on_satellite_S, torque_So_S, "reaction torque at So"),
        )
    print(f"max |NE - Drake reaction| over 20 states: {worst:.3g}")


# ----------------------------------------------------------------------------
# pinocchio, built from the spec's numbers (not from our SDF).


@pytest.fixture(scope="module")
def pinocchio_chaser():
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    # Pinocchio's models come with Earth gravity; the chaser is in free fall.
    model.gravity = pin.Motion.Zero()
    identity = np.eye(3)
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "satellite")
    model.appendBodyToJoint(
        base,
        pin.Inertia(SATELLITE_MASS, np.zeros(3), SATELLITE_INERTIA),
        pin.SE3.Identity(),
    )
    joint_models = (
        (pin.JointModelRZ(), (0.0, 0.0, 1.0)),
        (pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0])), (0.0, 0.0, 0.5)),
        (pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0])), (1.0, 0.0, 0.0)),
    )
    parent = base
    for i, (joint_model, offset) in enumerate(joint_models):
        parent = model.addJoint(
            parent, joint_model, pin.SE3(identity, np.array(offset)), f"joint{i + 1}"
        )
        model.appendBodyToJoint(
            parent,
            pin.Inertia(LINK_MASSES[i], np.array(LINK_COMS[i]), LINK_INERTIAS[i]),
            pin.SE3.Identity(),
        )
    assert (model.nq, model.nv) == (10, 9)
    return pin, model, model.createData()


def test_pinocchio_model_matches_drake_layout(pinocchio_chaser):
    # Sanity of the independent model: the straight arm's ensemble CoM is the
    # spec's (0.068966, 0, 0.189655) m.
    pin, model, data = pinocchio_chaser
    q = pin.neutral(model)
    com = pin.centerOfMass(model, data, q)
    np.testing.assert_allclose(com, [0.068966, 0.0, 0.189655], atol=1e-6)
    assert pin.computeTotalMass(model) == pytest.approx(580.0)


def test_against_pinocchio_rnea(pinocchio_chaser):
    pin, model, data = pinocchio_chaser
    rng = np.random.default_rng(31415)
    worst = dict(torque=0.0, force=0.0, moment=0.0)
    for _ in range(150):
        motion = random_motion(rng)
        q_wxyz, _ = random_rotation(rng)
        p_WS = rng.normal(0.0, 10.0, 3)
        w_S = motion["w_WS_S"]
        v_S = rng.normal(0.0, 1.0, 3)  # the velocity of So in W, expressed in S
        # Pinocchio's free flyer: q = [p, quaternion x y z w], v = [v, ω] both
        # in the body frame, and a = dv/dt of those body-frame components.
        # d/dt(Rᵀ v_W) = Rᵀ a_W - ω_S × v_S, so the linear entry is the
        # classical acceleration minus ω × v; the angular one is α_S itself.
        q = np.concatenate([p_WS, q_wxyz[1:], q_wxyz[:1], motion["theta"]])
        v = np.concatenate([v_S, w_S, motion["theta_dot"]])
        a = np.concatenate(
            [
                motion["a_WSo_S"] - np.cross(w_S, v_S),
                motion["alpha_WS_S"],
                motion["theta_ddot"],
            ]
        )
        tau = pin.rnea(model, data, q, v, a)
        ne = arm_inverse_dynamics(**motion)

        worst["torque"] = max(
            worst["torque"], assert_close(ne.joint_torques, tau[6:], "joint torques")
        )
        # tau[:6] = [force, torque about So] in S that the satellite needs from
        # outside; the arm supplies the rest of the satellite's own term.
        own_force_S, own_torque_S = satellite_own_load_S(
            w_S, motion["alpha_WS_S"], motion["a_WSo_S"]
        )
        worst["force"] = max(
            worst["force"],
            assert_close(ne.force_on_satellite_S, own_force_S - tau[0:3], "force"),
        )
        worst["moment"] = max(
            worst["moment"],
            assert_close(ne.torque_on_satellite_S, own_torque_S - tau[3:6], "torque"),
        )
    print(f"max |NE - pinocchio rnea| over 150 states: {worst}")


# ----------------------------------------------------------------------------
# Closed-form cases.


def test_default_inertia_is_the_spec():
    inertia = ArmInertia()
    assert inertia.masses == LINK_MASSES
    assert inertia.total_mass == pytest.approx(80.0)
    for com, expected in zip(inertia.coms, LINK_COMS, strict=True):
        np.testing.assert_array_equal(com, expected)
    for matrix, expected in zip(inertia.inertias, LINK_INERTIAS, strict=True):
        np.testing.assert_allclose(matrix, expected, rtol=1e-15, atol=0.0)
    np.testing.assert_allclose(np.diag(inertia.inertias[0]), [4.16667, 4.16667, 6.66667], atol=5e-6)
    np.testing.assert_allclose(
        np.diag(inertia.inertias[1]), [0.0333333, 1.683333, 1.683333], atol=5e-7
    )


def test_static_base_and_arm_needs_nothing():
    result = arm_inverse_dynamics([0.3, -0.7, 1.1], [0, 0, 0], [0, 0, 0])
    assert isinstance(result, NewtonEulerResult)
    for value in (
        result.joint_torques,
        result.force_on_satellite_S,
        result.torque_on_satellite_A_S,
        result.torque_on_satellite_S,
    ):
        assert value.shape == (3,)
        np.testing.assert_array_equal(value, np.zeros(3))


@pytest.mark.parametrize("theta1", [0.0, 0.9, -2.5])
def test_torsion_acceleration_of_straight_arm(theta1):
    # Only θ̈1, arm straight along link0's x at height a1: τ1 is the arm's
    # moment of inertia about A's z axis times θ̈1 (Steiner for each link; the
    # link frames are parallel to link0's, so its z is every link's z).
    theta_ddot1 = 1.7
    I_axis = (
        parallel_axis(LINK_INERTIAS[0], 40.0, [0.0, 0.0, 0.25])[2, 2]
        + parallel_axis(ROD_INERTIA, 20.0, [0.5, 0.0, 0.5])[2, 2]
        + parallel_axis(ROD_INERTIA, 20.0, [1.5, 0.0, 0.5])[2, 2]
    )
    assert I_axis == pytest.approx(6.666667 + (1.683333 + 5.0) + (1.683333 + 45.0), abs=1e-5)
    result = arm_inverse_dynamics([theta1, 0.0, 0.0], [0, 0, 0], [theta_ddot1, 0, 0])
    assert_close(result.joint_torques, [I_axis * theta_ddot1, 0.0, 0.0], "τ")
    # The link CoMs at radii 0.5 and 1.5 accelerate tangentially (along
    # link0's y): the arm is pushed with m r θ̈ = (20·0.5 + 20·1.5) θ̈ = 40 θ̈,
    # and pushes the satellite back with the opposite.
    c, s = math.cos(theta1), math.sin(theta1)
    y1 = np.array([-s, c, 0.0])  # link0's y in S
    x1 = np.array([c, s, 0.0])
    assert_close(result.force_on_satellite_S, -40.0 * theta_ddot1 * y1, "force")
    # That tangential force acts 0.5 m above A, a moment of -0.5 · 40 θ̈ about
    # link0's x needed by the arm; on the satellite it is +20 θ̈ x1, plus the
    # motor's reaction -τ1 z.
    torque_A = 20.0 * theta_ddot1 * x1 - I_axis * theta_ddot1 * np.array([0, 0, 1.0])
    assert_close(result.torque_on_satellite_A_S, torque_A, "torque about A")
    # About So, 1 m lower, the lever is 1.5 m: 60 θ̈ about link0's x.
    torque_S = 60.0 * theta_ddot1 * x1 - I_axis * theta_ddot1 * np.array([0, 0, 1.0])
    assert_close(result.torque_on_satellite_S, torque_S, "torque about So")


def test_shoulder_acceleration_of_straight_arm():
    # Only θ̈2 with θ = 0: the shoulder accelerates both rods about its axis;
    # the elbow must carry link2 along (its CoM 1.5 m from the shoulder, 0.5 m
    # from the elbow).
    alpha = -0.8
    Iyy = ROD_INERTIA[1, 1]
    tau2 = (Iyy + 20.0 * 0.5**2 + Iyy + 20.0 * 1.5**2) * alpha
    tau3 = (Iyy + 20.0 * 1.5 * 0.5) * alpha
    result = arm_inverse_dynamics([0, 0, 0], [0, 0, 0], [0, alpha, 0])
    assert_close(result.joint_torques, [0.0, tau2, tau3], "τ")
    # The CoMs move upwards (+z) at 0.5 α and 1.5 α: the satellite is pushed
    # down by 40 α. The motor's reaction -τ2 about -y is +τ2 about y.
    assert_close(result.force_on_satellite_S, [0, 0, -40.0 * alpha], "force")


def test_torsion_spin_pulls_outward():
    # Constant θ̇1 with the arm straight: the rods' CoMs need centripetal
    # forces m r ω² towards the axis; the satellite is pulled outwards along
    # link0's x by (20·0.5 + 20·1.5) ω², and no joint torque is needed.
    omega = 2.3
    result = arm_inverse_dynamics([0, 0, 0], [omega, 0, 0], [0, 0, 0])
    assert_close(result.joint_torques, np.zeros(3), "τ")
    assert_close(result.force_on_satellite_S, [40.0 * omega**2, 0, 0], "force")


def test_uniform_base_acceleration_is_like_gravity():
    # A satellite accelerating uniformly at a feels, in its frame, gravity -a
    # (Craig's trick): the arm weighs -M a on the satellite, its moment about
    # So is that weight at the arm's CoM, and the shoulder holds the rods up.
    g = 9.81
    a = np.array([0.0, 0.0, g])
    result = arm_inverse_dynamics([0, 0, 0], [0, 0, 0], [0, 0, 0], a_WSo_S=a)
    assert_close(result.force_on_satellite_S, -ARM_MASS * a, "weight")
    # CoMs in S at θ = 0: (0, 0, 1.25), (0.5, 0, 1.5), (1.5, 0, 1.5).
    first_moment = 40.0 * np.array([0, 0, 1.25]) + 20.0 * np.array([0.5, 0, 1.5])
    first_moment += 20.0 * np.array([1.5, 0, 1.5])
    assert_close(result.torque_on_satellite_S, np.cross(first_moment, -a), "moment")
    # The shoulder holds 20 kg at 0.5 m and 20 kg at 1.5 m against gravity;
    # the elbow 20 kg at 0.5 m; positive τ lifts.
    assert_close(result.joint_torques, [0.0, 40.0 * g, 10.0 * g], "holding torques")

    # Any arm pose, any direction: the force is still -M a (momentum), and
    # the moment is the arm CoM's first moment crossed with -a.
    rng = np.random.default_rng(3)
    for _ in range(10):
        theta = rng.uniform(-math.pi, math.pi, 3)
        a = rng.normal(0.0, 3.0, 3)
        result = arm_inverse_dynamics(theta, [0, 0, 0], [0, 0, 0], a_WSo_S=a)
        assert_close(result.force_on_satellite_S, -ARM_MASS * a, "weight")
        assert_close(
            result.torque_on_satellite_S,
            np.cross(arm_first_moment_S(theta), -a),
            "moment",
        )


def arm_first_moment_S(theta) -> np.ndarray:
    """Σ mᵢ p_SCᵢ by hand from Eq. 2.4-2.6 (the CoMs sit mid-link)."""
    t1, t2, t3 = theta
    radial = np.array([math.cos(t1), math.sin(t1), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    shoulder = p_SA + 0.5 * up
    c1 = p_SA + 0.25 * up
    c2 = shoulder + 0.5 * (math.cos(t2) * radial + math.sin(t2) * up)
    elbow = shoulder + 1.0 * (math.cos(t2) * radial + math.sin(t2) * up)
    c3 = elbow + 0.5 * (math.cos(t2 + t3) * radial + math.sin(t2 + t3) * up)
    return 40.0 * c1 + 20.0 * c2 + 20.0 * c3


def test_geometry_and_inertia_are_used():
    # Longer links and a heavier link2 change the torsion inertia as Steiner
    # says: with a2 = 2 and link2 30 kg, link2's CoM sits at radius 2.5.
    geometry = ArmGeometry(a1=0.5, a2=2.0, a3=1.0)
    inertia = ArmInertia(
        masses=(40.0, 20.0, 30.0),
        coms=LINK_COMS,
        inertias=(LINK_INERTIAS[0], ROD_INERTIA, box_inertia(30.0, 1.0, 0.1, 0.1)),
    )
    expected = (
        LINK_INERTIAS[0][2, 2]
        + ROD_INERTIA[2, 2]
        + 20.0 * 0.5**2
        + box_inertia(30.0, 1.0, 0.1, 0.1)[2, 2]
        + 30.0 * 2.5**2
    )
    result = arm_inverse_dynamics(
        [0, 0, 0], [0, 0, 0], [1.0, 0, 0], geometry=geometry, inertia=inertia
    )
    assert_close(result.joint_torques, [expected, 0, 0], "τ")


# ----------------------------------------------------------------------------
# Bad inputs.

ARGUMENTS = ("theta", "theta_dot", "theta_ddot", "w_WS_S", "alpha_WS_S", "a_WSo_S")
BAD_VALUES = {
    "nan": [0.0, math.nan, 0.0],
    "inf": [0.0, 0.0, math.inf],
    "-inf": [-math.inf, 0.0, 0.0],
    "two": [0.0, 0.0],
    "four": [0.0, 0.0, 0.0, 0.0],
    "column": [[0.0], [0.0], [0.0]],
    "scalar": 1.0,
    "text": "abc",
    "none": None,
}


@pytest.mark.parametrize("argument", ARGUMENTS)
@pytest.mark.parametrize("kind", list(BAD_VALUES))
def test_bad_inputs_name_the_argument(argument, kind):
    kwargs = dict(theta=[0.1, 0.2, 0.3], theta_dot=[0, 0, 0], theta_ddot=[0, 0, 0])
    kwargs[argument] = BAD_VALUES[kind]
    with pytest.raises(ValueError, match=rf"\b{argument}\b"):
        arm_inverse_dynamics(**kwargs)


def test_bad_geometry_or_inertia_objects():
    with pytest.raises(ValueError, match="geometry"):
        arm_inverse_dynamics([0, 0, 0], [0, 0, 0], [0, 0, 0], geometry=(0.5, 1, 1))
    with pytest.raises(ValueError, match="inertia"):
        arm_inverse_dynamics([0, 0, 0], [0, 0, 0], [0, 0, 0], inertia={"m": 1})


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(masses=(40.0, -1.0, 20.0)), r"masses\[1\]"),
        (dict(masses=(40.0, 20.0, math.nan)), r"masses\[2\]"),
        (dict(masses=(40.0, 20.0)), "masses"),
        (dict(coms=(LINK_COMS[0], (0.5, math.inf, 0.0), LINK_COMS[2])), r"coms\[1\]"),
        (dict(coms=(LINK_COMS[0], LINK_COMS[1], (0.5, 0.0))), r"coms\[2\]"),
        (dict(inertias=(np.eye(2), ROD_INERTIA, ROD_INERTIA)), r"inertias\[0\]"),
        (
            dict(
                inertias=(
                    LINK_INERTIAS[0],
                    [[1, 2, 0], [0, 1, 0], [0, 0, 1]],
                    ROD_INERTIA,
                )
            ),
            r"inertias\[1\]",
        ),
        (
            dict(inertias=(LINK_INERTIAS[0], ROD_INERTIA, np.full((3, 3), math.nan))),
            r"inertias\[2\]",
        ),
    ],
)
def test_bad_arm_inertia_names_the_entry(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ArmInertia(**kwargs)


def test_arm_inertia_is_frozen():
    inertia = ArmInertia()
    with pytest.raises(ValueError):
        inertia.coms[1][0] = 3.0  # read-only array
    with pytest.raises(AttributeError):
        inertia.masses = (1.0, 1.0, 1.0)
