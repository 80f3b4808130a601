"""Craig's iterative Newton–Euler recursion for the TRR arm on a moving base.

This is the report's section 2.1.3 (Eq. 2.17–2.26, after Craig 2005) written
out by hand in numpy, kept as an independent check of what Drake's
MultibodyPlant computes. Nothing here uses Drake.

Frames follow ``chaser-spec.md``. Craig's recursion numbers the frames
0, 1, 2, 3 and so do we:

* frame 0 is the satellite frame ``S`` (origin at the satellite CoM). It is
  the moving base: its angular velocity, angular acceleration and the
  acceleration of its origin are given, not computed.
* frame 1 is link0's frame: origin at the arm base ``A`` (p_SA = (0, 0, 1) m
  in S), rotated from ``A`` (parallel to S) by θ1 about z. Joint1's axis is z.
* frame 2 is link1's frame: origin at (0, 0, a1) of frame 1, rotated by θ2
  about frame 1's −y. Joint2's axis is −y.
* frame 3 is link2's frame: origin at (a2, 0, 0) of frame 2, rotated by θ3
  about frame 2's −y. Joint3's axis is −y.

Craig writes the joint axis as the frame's Ẑ; here joints 2 and 3 turn about
−y, so the unit vector ``u_i`` (the joint axis in frame i) stands in for Ẑ
in every equation.

Notation: ``R_pc`` is the rotation taking frame c components into frame p
components (Craig's ᵖR_c); ``P_i`` is frame i's origin measured from frame
i−1's origin, in frame i−1; ``Pc_i`` is link i's CoM measured from frame i's
origin, in frame i. Every vector a function below handles is expressed in
the frame of the link it belongs to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from saros_drake.inertia import as_inertia_matrix, box_inertia
from saros_drake.kinematics import (
    ArgumentTypeError,
    ArmGeometry,
    as_finite_vector,
    instance_of,
    p_SA,
    positive_number,
    short_repr,
)

# The joint axes u_i, each in its own child frame i (Craig's Ẑ_i): joint1
# turns about A's z, joints 2 and 3 about −y so that positive angles lift the
# links from +x towards +z.
_JOINT_AXES = (
    np.array([0.0, 0.0, 1.0]),
    np.array([0.0, -1.0, 0.0]),
    np.array([0.0, -1.0, 0.0]),
)


def _link0_inertia() -> np.ndarray:
    # link0 is 1 × 1 m across (x, y) and 0.5 m along the torsion axis z.
    return box_inertia(40.0, 1.0, 1.0, 0.5)


def _rod_inertia() -> np.ndarray:
    # link1 and link2: 1 m along their own x axis, 0.1 × 0.1 m across.
    return box_inertia(20.0, 1.0, 0.1, 0.1)


def _default_masses() -> tuple[float, float, float]:
    return (40.0, 20.0, 20.0)


def _default_coms() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Each CoM is its box's geometric centre: link0 half-way up its 0.5 m,
    # the rods half-way along their 1 m.
    return (
        np.array([0.0, 0.0, 0.25]),
        np.array([0.5, 0.0, 0.0]),
        np.array([0.5, 0.0, 0.0]),
    )


def _default_inertias() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (_link0_inertia(), _rod_inertia(), _rod_inertia())


def _three(value, name: str) -> tuple:
    # A string is iterable but no three entries (it would give its letters).
    if isinstance(value, str | bytes):
        raise ArgumentTypeError(f"{name} must hold three entries, got {short_repr(value)}")
    try:
        items = tuple(value)
    except TypeError:
        raise ArgumentTypeError(
            f"{name} must hold three entries, got {short_repr(value)}"
        ) from None
    if len(items) != 3:
        raise ValueError(f"{name} must hold three entries, got {len(items)}")
    return items


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class ArmInertia:
    """Mass properties of link0, link1, link2 (Table 2.1, chaser-spec.md).

    Attributes:
        masses: the three link masses (kg).
        coms: each link's CoM measured from its link frame's origin, in the
            link frame (m): Craig's ⁱP_Cᵢ.
        inertias: each link's 3×3 inertia about its CoM, in the link frame
            (kg·m²): Craig's ᶜⁱIᵢ.

    The defaults are the chaser's: link0 40 kg with CoM (0, 0, 0.25) and
    diag(4.16667, 4.16667, 6.66667); link1 and link2 20 kg with CoM
    (0.5, 0, 0) and diag(0.0333333, 1.683333, 1.683333), all from Eq. 2.16
    through :func:`saros_drake.inertia.box_inertia`.

    Raises:
        ValueError: naming the entry (``ArmInertia.masses[1]``, ...) when a
            mass is not positive and finite, a CoM not three finite numbers
            or an inertia not a body's (see
            :func:`saros_drake.inertia.as_inertia_matrix`).
        ArgumentTypeError: naming the entry when it is not numbers.
    """

    masses: tuple[float, float, float] = field(default_factory=_default_masses)
    coms: tuple[np.ndarray, np.ndarray, np.ndarray] = field(default_factory=_default_coms)
    inertias: tuple[np.ndarray, np.ndarray, np.ndarray] = field(default_factory=_default_inertias)

    def __post_init__(self):
        # Check and normalise once, here at the boundary, so the recursion can
        # trust the numbers; the arrays are copies made read-only so that the
        # frozen dataclass really is (the default is shared by every call).
        masses = tuple(
            positive_number(m, f"ArmInertia.masses[{i}]")
            for i, m in enumerate(_three(self.masses, "ArmInertia.masses"))
        )
        coms = tuple(
            _read_only(as_finite_vector(c, f"ArmInertia.coms[{i}]").copy())
            for i, c in enumerate(_three(self.coms, "ArmInertia.coms"))
        )
        inertias = tuple(
            _read_only(as_inertia_matrix(inertia, f"ArmInertia.inertias[{i}]"))
            for i, inertia in enumerate(_three(self.inertias, "ArmInertia.inertias"))
        )
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "coms", coms)
        object.__setattr__(self, "inertias", inertias)

    @property
    def total_mass(self) -> float:
        """The mass of the whole arm, link0 + link1 + link2 (kg)."""
        return float(sum(self.masses))


@dataclass(frozen=True)
class NewtonEulerResult:
    """What the arm needs and what it does to the satellite.

    Attributes:
        joint_torques: (τ1, τ2, τ3) in N·m, τᵢ = nᵢ · uᵢ (Craig's ⁱnᵢᵀ ⁱẐᵢ).
        force_on_satellite_S: the force the arm exerts on the satellite at
            joint1 (N), expressed in S: −ˢR₁ ¹f₁.
        torque_on_satellite_A_S: the torque of that load about A's origin
            (joint1), expressed in S (N·m): −ˢR₁ ¹n₁. It includes the reaction
            −τ1 ẑ of the torsion motor.
        torque_on_satellite_S: the same load's torque about the satellite CoM
            (S's origin), expressed in S (N·m):
            torque_on_satellite_A_S + p_SA × force_on_satellite_S.
    """

    joint_torques: np.ndarray
    force_on_satellite_S: np.ndarray
    torque_on_satellite_A_S: np.ndarray
    torque_on_satellite_S: np.ndarray


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    K = np.array(
        [
            [0.0, -axis[2], axis[1]],
            [axis[2], 0.0, -axis[0]],
            [-axis[1], axis[0], 0.0],
        ]
    )
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _link_tables(theta: np.ndarray, geometry: ArmGeometry):
    """Per-joint rotation ⁱ⁻¹Rᵢ and offset ⁱ⁻¹Pᵢ (i = 1, 2, 3)."""
    # Frame i's origin measured from frame i-1's origin, in frame i-1: the
    # arm base A on the satellite, the shoulder above link0's origin, the
    # elbow at link1's far end.
    offsets = (
        np.array(p_SA, dtype=float),
        np.array([0.0, 0.0, geometry.a1]),
        np.array([geometry.a2, 0.0, 0.0]),
    )
    # Each joint's axis is the same vector in its parent and child frames
    # (the child only turns about it), so ⁱ⁻¹Rᵢ is a rotation by θᵢ about uᵢ.
    rotations = tuple(
        _rotation_about(axis, angle) for axis, angle in zip(_JOINT_AXES, theta, strict=True)
    )
    return rotations, offsets


#: The chaser's link lengths, the default of :func:`arm_inverse_dynamics`
#: (a module-level instance: ArmGeometry is frozen, so sharing it is safe).
_DEFAULT_GEOMETRY = ArmGeometry()


# Overflow is found by the result check at the end, not reported by numpy
# as a warning along the way.
@np.errstate(over="ignore", invalid="ignore")
def arm_inverse_dynamics(
    theta,
    theta_dot,
    theta_ddot,
    w_WS_S=(0.0, 0.0, 0.0),
    alpha_WS_S=(0.0, 0.0, 0.0),
    a_WSo_S=(0.0, 0.0, 0.0),
    geometry: ArmGeometry = _DEFAULT_GEOMETRY,
    inertia: ArmInertia = ArmInertia(),
) -> NewtonEulerResult:
    """Joint torques and the arm's load on the satellite, Eq. 2.17–2.26.

    The satellite is Craig's link 0 with its motion given; no gravity (the
    chaser is in orbital free fall; a uniform field g can be modelled by
    passing a_WSo_S = −g, Craig's trick) and no load on the end effector.

    Args:
        theta: joint angles (θ1, θ2, θ3) (rad).
        theta_dot: joint rates (rad/s).
        theta_ddot: joint accelerations (rad/s²).
        w_WS_S: the satellite's angular velocity in W, expressed in S (rad/s).
        alpha_WS_S: the satellite's angular acceleration (time derivative
            in W), expressed in S (rad/s²).
        a_WSo_S: the translational acceleration in W of the satellite CoM
            (S's origin), expressed in S (m/s²).
        geometry: the link lengths.
        inertia: the links' mass properties.

    Returns:
        a :class:`NewtonEulerResult`.

    Raises:
        ValueError: naming the argument when one is not three finite numbers,
            or the largest input when the loads overflow a float.
        ArgumentTypeError: naming the argument when one is of the wrong type.
    """
    theta = as_finite_vector(theta, "theta")
    # The inputs the loads grow with, kept by name for the overflow check.
    motion = {
        "theta_dot": as_finite_vector(theta_dot, "theta_dot"),
        "theta_ddot": as_finite_vector(theta_ddot, "theta_ddot"),
        "w_WS_S": as_finite_vector(w_WS_S, "w_WS_S"),
        "alpha_WS_S": as_finite_vector(alpha_WS_S, "alpha_WS_S"),
        "a_WSo_S": as_finite_vector(a_WSo_S, "a_WSo_S"),
    }
    theta_dot, theta_ddot = motion["theta_dot"], motion["theta_ddot"]
    w, w_dot, v_dot = motion["w_WS_S"], motion["alpha_WS_S"], motion["a_WSo_S"]
    geometry = instance_of(geometry, ArmGeometry, "geometry")
    inertia = instance_of(inertia, ArmInertia, "inertia")

    rotations, offsets = _link_tables(theta, geometry)

    # Outward pass, i = 1, 2, 3. (w, w_dot, v_dot) start as the satellite's
    # (frame 0) and are carried link by link, each time re-expressed in the
    # child frame.
    F = []  # Eq. 2.23: the net force on link i at its CoM, in frame i.
    N = []  # Eq. 2.24: the net torque on link i about its CoM, in frame i.
    for i in range(3):
        R_pc = rotations[i]
        R_cp = R_pc.T
        u = _JOINT_AXES[i]
        P = offsets[i]
        Pc = inertia.coms[i]
        m = inertia.masses[i]
        Ic = inertia.inertias[i]

        # Eq. 2.21 (Craig 6.47): the origin of frame i is a point of link i-1,
        # so its acceleration is the parent origin's plus the rigid-body
        # tangential and centripetal terms of the lever arm P. This is where
        # the satellite's rotation acts on the arm through p_SA. (The report
        # prints v̇_{i-1} outside the rotation; Craig has it inside, the only
        # reading that adds vectors expressed in one frame, since v̇_{i-1} is
        # in frame i-1: the tests fail with the printed form.) Computed
        # before w and w_dot are overwritten, as it needs the parent's.
        v_dot = R_cp @ (np.cross(w_dot, P) + np.cross(w, np.cross(w, P)) + v_dot)
        # Eq. 2.19: angular velocities add; the joint adds θ̇ about its axis.
        w_parent_in_child = R_cp @ w
        w = w_parent_in_child + theta_dot[i] * u
        # Eq. 2.20: differentiating Eq. 2.19 in W; the axis u turns with the
        # parent, which is the ω_{i-1} × θ̇ u Coriolis term.
        w_dot = R_cp @ w_dot + np.cross(w_parent_in_child, theta_dot[i] * u) + theta_ddot[i] * u
        # Eq. 2.22: the CoM is a point of link i, offset Pc from its origin.
        v_dot_c = np.cross(w_dot, Pc) + np.cross(w, np.cross(w, Pc)) + v_dot
        # Eq. 2.23 (Eq. 2.17 for link i): Newton.
        F.append(m * v_dot_c)
        # Eq. 2.24 (Eq. 2.18 for link i): Euler, about the CoM.
        N.append(Ic @ w_dot + np.cross(w, Ic @ w))

    # Inward pass, i = 3, 2, 1. f and n are what link i-1 exerts on link i at
    # frame i's origin, in frame i; beyond link2 nothing pushes (f4 = n4 = 0).
    f = np.zeros(3)
    n = np.zeros(3)
    tau = np.zeros(3)
    for i in reversed(range(3)):
        # The child's joint load f_{i+1}, n_{i+1} brought into frame i; the
        # child rotation is ⁱR_{i+1}, its origin at ⁱP_{i+1}.
        if i + 1 < 3:
            R_child = rotations[i + 1]
            P_child = offsets[i + 1]
        else:
            R_child = np.eye(3)
            P_child = np.zeros(3)
        f_child = R_child @ f
        n_child = R_child @ n
        # Eq. 2.25: link i needs F_i net, and must also push the child with
        # f_{i+1}; both come from the joint below.
        f = f_child + F[i]
        # Eq. 2.26: moment balance about frame i's origin: the CoM term, the
        # child's torque and the moment of the child's force at its lever.
        n = N[i] + n_child + np.cross(inertia.coms[i], F[i]) + np.cross(P_child, f_child)
        # The motor supplies only the component along the joint axis; the
        # rest is carried by the bearing.
        tau[i] = n @ _JOINT_AXES[i]

    # f, n are now f1, n1: what the satellite exerts on link0 at A, in frame
    # 1. By Newton's third law the arm exerts the opposite on the satellite;
    # ˢR₁ re-expresses it in S (A is parallel to S).
    R_S1 = rotations[0]
    force_S = -(R_S1 @ f)
    torque_A_S = -(R_S1 @ n)
    # Shifting a force's moment from A to S's origin adds p_SA × force.
    torque_S = torque_A_S + np.cross(offsets[0], force_S)
    if not all(np.all(np.isfinite(load)) for load in (tau, force_S, torque_A_S, torque_S)):
        # θ enters only through sines and cosines; the culprit is the
        # largest of what the loads are proportional to.
        suspects = {
            name: (np.max(np.abs(value)), f"{name} = {short_repr(value.tolist())}")
            for name, value in motion.items()
        }
        length = max(geometry.a1, geometry.a2, geometry.a3)
        suspects["geometry"] = (length, f"geometry (a link of {length:g} m)")
        entry = max(*inertia.masses, *map(np.max, inertia.inertias))
        suspects["inertia"] = (entry, f"inertia (a mass or moment of {entry:g})")
        _, culprit = max(suspects.values(), key=lambda suspect: suspect[0])
        raise ValueError(
            f"arm_inverse_dynamics: the loads overflow a float; the largest input is {culprit}"
        )
    return NewtonEulerResult(
        joint_torques=tau,
        force_on_satellite_S=force_S,
        torque_on_satellite_A_S=torque_A_S,
        torque_on_satellite_S=torque_S,
    )
