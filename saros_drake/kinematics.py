"""The report's kinematics as pure numpy functions (SAROS report section 2.1).

Frames and signs follow ``chaser-spec.md``:

* ``W`` inertial, ``S`` satellite body frame at the satellite CoM,
* ``A`` arm base frame at the centre of the satellite's +z face,
  ``p_SA = (0, 0, 1) m``, axes parallel to ``S``,
* ``E`` end effector at the far end of link2.

The arm is a Torsional-Rotational-Rotational (TRR) arm: joint1 turns about
A's z axis, joint2 (shoulder) sits a1 above A, joint3 (elbow) at the far end
of link1; positive θ2 and θ3 lift the links from +x towards +z.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from dataclasses import dataclass

import numpy as np

#: Position of the arm base A in the satellite frame S (m): the vector P_SR
#: of Eq. 2.41, the centre of the cube's +z face.
p_SA = np.array([0.0, 0.0, 1.0])

# Below this distance from the torsion axis (m) θ1 is undefined (Eq. 2.1 is
# atan2(0, 0)); the caller's hint is kept instead.
_AXIS_TOLERANCE = 1e-12
# Relative slack on the workspace radii so that a point computed *on* the
# boundary (for example by forward kinematics at θ3 = 0) counts as reachable.
_REACH_TOLERANCE = 1e-9
# Below this value of cos(pitch) the 1-2-3 angles are in gimbal lock and only
# θ1 ± θ3 is defined; we then report θ3 = 0.
_GIMBAL_TOLERANCE = 1e-12
#: Largest |RᵀR - I| entry accepted as a rotation matrix.
ORTHONORMAL_TOLERANCE = 1e-6
#: Link lengths (m) ArmGeometry accepts. Far outside any arm, the bounds keep
#: the inverse kinematics' products of two lengths (and of a length and a
#: target coordinate, see _FAR_TARGET) normal floats.
LENGTH_RANGE = (1e-100, 1e100)
# A target farther than this (m, along any axis from the shoulder) is first
# moved along its ray from the shoulder to this distance: its squared
# distance would overflow, and the closest reachable point is the same.
_FAR_TARGET = 1e150

# How values appear in messages: enough to recognise them, never a screenful
# (a value may be a megabyte string or a list nested thousands deep, which
# reprlib also never recurses into).
_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 60
#: Longest message of the validation layer (characters).
MESSAGE_LIMIT = 300


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type: a string, a bool, None or an object
    where numbers are expected. It is a ValueError too because that is what
    these functions raised for it before (as numpy's AxisError is both a
    ValueError and an IndexError), so callers that catch it keep working."""


def one_line(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` with every run of whitespace (newlines too) made one space,
    and cut to ``limit`` characters: a message stays one short line whatever
    the input it quotes."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def short_repr(value) -> str:
    """The repr of ``value`` for a message: one line, at most 80 characters."""
    return one_line(_REPR.repr(value), 80)


def finite_number(value, name: str) -> float:
    """``value`` (a Python or numpy real number) as a float, or raises.

    Raises:
        ArgumentTypeError: naming ``name`` unless a real number; a bool is
            not one (True is no length), nor is a string of digits.
        ValueError: naming ``name`` unless finite.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(f"{name} must be a number, got {short_repr(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {short_repr(value)}")
    return number


def positive_number(value, name: str) -> float:
    """``value`` as a float, or raises as :func:`finite_number` does, or
    ValueError naming ``name`` unless > 0."""
    number = finite_number(value, name)
    if number <= 0.0:
        raise ValueError(f"{name} must be positive, got {short_repr(value)}")
    return number


def instance_of(value, cls: type, name: str):
    """``value``, or ArgumentTypeError naming ``name`` unless it is a ``cls``."""
    if not isinstance(value, cls):
        article = "an" if cls.__name__[0] in "AEIOU" else "a"
        raise ArgumentTypeError(f"{name} must be {article} {cls.__name__}, got {short_repr(value)}")
    return value


@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths of the TRR arm (m), Table 2.1.

    Attributes:
        a1: height of the shoulder (joint2) above the arm base A, along A's z.
        a2: length of link1, shoulder to elbow.
        a3: length of link2, elbow to end effector.

    Raises:
        ValueError, ArgumentTypeError: naming the length (``ArmGeometry.a2``)
            unless it is a number within LENGTH_RANGE.
    """

    a1: float = 0.5
    a2: float = 1.0
    a3: float = 1.0

    def __post_init__(self):
        # Normalised to float here, at the boundary (numpy scalars welcome).
        low, high = LENGTH_RANGE
        for name in ("a1", "a2", "a3"):
            value = positive_number(getattr(self, name), f"ArmGeometry.{name}")
            if not low <= value <= high:
                raise ValueError(
                    f"ArmGeometry.{name} = {value!r} m is outside [{low:g}, {high:g}] m, "
                    "where the arm's arithmetic stays finite"
                )
            object.__setattr__(self, name, value)

    @property
    def p_AShoulder(self) -> np.ndarray:
        """The shoulder (joint2 axis) position in A (m)."""
        return np.array([0.0, 0.0, self.a1])

    @property
    def inner_radius(self) -> float:
        """Inner radius of the workspace shell around the shoulder (m)."""
        return abs(self.a2 - self.a3)

    @property
    def outer_radius(self) -> float:
        """Outer radius of the workspace shell around the shoulder (m)."""
        return self.a2 + self.a3


def as_finite_array(value, name: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Returns ``value`` as a float ndarray of ``shape``, or raises.

    Integer and float32 entries are converted; ``what`` says what is
    expected ("3 numbers", "a 3×3 matrix") in the messages.

    Raises:
        ArgumentTypeError: naming ``name`` when an entry is not a real
            number: strings (even of digits), bools, None, complex numbers,
            other objects.
        ValueError: naming ``name`` when the shape is wrong or an entry is
            NaN or infinite.
    """
    try:
        array = np.asarray(value)
    except ValueError:  # a ragged nesting of lists
        raise ValueError(f"{name} must be {what}, got {short_repr(value)}") from None
    # numpy turns [0.0, True, 0.0] into floats: the bools are looked for in
    # the lists themselves.
    if array.dtype.kind not in "iuf" or (
        isinstance(value, list | tuple)
        and any(isinstance(item, bool | np.bool_) for item in np.asarray(value, dtype=object).flat)
    ):
        raise ArgumentTypeError(f"{name} must be {what}, got {short_repr(value)}")
    if array.shape != shape:
        raise ValueError(f"{name} must be {what}, got shape {array.shape}: {short_repr(value)}")
    array = array.astype(float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {short_repr(array.tolist())}")
    return array


def as_finite_vector(value, name: str, size: int = 3) -> np.ndarray:
    """Returns ``value`` as a float ndarray of shape (size,), or raises as
    :func:`as_finite_array` does."""
    if (
        type(value) is np.ndarray
        and value.shape == (size,)
        and value.dtype == np.float64
        and type(size) is int
        and math.isfinite(value.sum())
    ):
        return value  # the common case, checked cheaply
    if isinstance(size, bool) or not isinstance(size, numbers.Integral):
        raise ArgumentTypeError(f"size must be a whole number, got {short_repr(size)}")
    if size < 1:
        raise ValueError(f"size must be at least 1, got {size!r}")
    return as_finite_array(value, name, (int(size),), f"{size} numbers")


def as_rotation_matrix(R, name: str = "R") -> np.ndarray:
    """Returns a Drake ``RotationMatrix`` or a 3×3 array as a checked ndarray.

    Raises:
        ValueError: naming ``name`` when the matrix is not 3×3, not finite, or
            not a proper rotation (orthonormal with determinant +1).
    """
    if hasattr(R, "matrix"):
        R = R.matrix()
    matrix = as_finite_array(R, name, (3, 3), "a 3×3 rotation matrix")
    error = np.max(np.abs(matrix.T @ matrix - np.eye(3)))
    if error > ORTHONORMAL_TOLERANCE or np.linalg.det(matrix) < 0.0:
        raise ValueError(
            f"{name} is not a proper rotation matrix (|RᵀR - I| = {error:.3g}, "
            f"det = {np.linalg.det(matrix):.6g}): {short_repr(matrix.tolist())}"
        )
    return matrix


def forward_kinematics(theta, geometry: ArmGeometry = ArmGeometry()) -> np.ndarray:
    """The end-effector position p_AE (m) for joint angles θ (rad), Eq. 2.4-2.6.

    Args:
        theta: (θ1, θ2, θ3) in rad.
        geometry: the link lengths.

    Returns:
        p_AE, the end effector E measured from A's origin, expressed in A.
    """
    theta1, theta2, theta3 = as_finite_vector(theta, "theta")
    geometry = instance_of(geometry, ArmGeometry, "geometry")
    a1, a2, a3 = geometry.a1, geometry.a2, geometry.a3
    reach = a2 * math.cos(theta2) + a3 * math.cos(theta2 + theta3)
    return np.array(
        [
            reach * math.cos(theta1),
            reach * math.sin(theta1),
            a1 + a2 * math.sin(theta2) + a3 * math.sin(theta2 + theta3),
        ]
    )


@dataclass(frozen=True)
class InverseKinematicsResult:
    """What :func:`inverse_kinematics` found.

    Attributes:
        theta: joint angles (rad) on the elbow branch θ3 ∈ [0, π].
        reachable: whether the requested point lies in the workspace shell.
        p_AE: the point the arm actually reaches at ``theta`` (m, in A): the
            target itself when reachable, else the closest reachable point.
    """

    theta: np.ndarray
    reachable: bool
    p_AE: np.ndarray


def _project_to_workspace(x: float, y: float, z: float, geometry: ArmGeometry):
    """(x, y, z) moved radially onto the workspace shell if it is outside;
    its distance from the shoulder (exactly a shell radius when it was
    moved); and whether it was inside, within the reach tolerance. Scalars
    only: this runs in the trajectory generator every period."""
    dx, dy, dz = x, y, z - geometry.a1
    distance = math.sqrt(dx * dx + dy * dy + dz * dz)
    inner, outer = geometry.inner_radius, geometry.outer_radius
    slack = _REACH_TOLERANCE * outer
    reachable = inner - slack <= distance <= outer + slack
    clamped = min(max(distance, inner), outer)
    if clamped == distance:
        return (x, y, z), distance, reachable
    if distance == 0.0:
        return (clamped, 0.0, geometry.a1), clamped, reachable
    scale = clamped / distance
    return (dx * scale, dy * scale, geometry.a1 + dz * scale), clamped, reachable


def _checked_target(p_AT, geometry) -> tuple[float, float, float]:
    """p_AT and the geometry checked; a target beyond _FAR_TARGET moved
    along its ray from the shoulder to that distance."""
    x, y, z = (float(c) for c in as_finite_vector(p_AT, "p_AT"))
    geometry = instance_of(geometry, ArmGeometry, "geometry")
    dz = z - geometry.a1
    far = max(abs(x), abs(y), abs(dz))
    if far <= _FAR_TARGET:
        return x, y, z
    scale = _FAR_TARGET / far
    return x * scale, y * scale, geometry.a1 + dz * scale


def closest_reachable_point(p_AT, geometry: ArmGeometry = ArmGeometry()) -> np.ndarray:
    """The point of the workspace shell closest to p_AT (m, in A).

    Without joint limits the workspace is the spherical shell between
    ``inner_radius`` and ``outer_radius`` around the shoulder, so the closest
    point lies on the ray from the shoulder through the target. A target *at*
    the shoulder with a non-zero inner radius has no unique closest point;
    the one along A's +x is returned.
    """
    x, y, z = _checked_target(p_AT, geometry)
    return np.array(_project_to_workspace(x, y, z, geometry)[0])


def inverse_kinematics_unchecked(
    x: float, y: float, z: float, geometry: ArmGeometry, theta1_on_axis: float
) -> tuple[tuple[float, float, float], bool]:
    """:func:`inverse_kinematics` on finite scalars, without validation or
    arrays: ((θ1, θ2, θ3), reachable). For hot paths that checked their
    inputs already."""
    (x, y, z), distance, reachable = _project_to_workspace(x, y, z, geometry)
    a2, a3 = geometry.a2, geometry.a3
    rho = math.hypot(x, y)
    theta1 = math.atan2(y, x) if rho > _AXIS_TOLERANCE else theta1_on_axis
    height = z - geometry.a1
    # From the distance itself, so that a projected target gives θ3 = 0 (or
    # π) exactly: arccos turns a rounding of 1e-16 into 1.5e-8 rad.
    cos_theta3 = (distance * distance - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
    theta3 = math.acos(min(1.0, max(-1.0, cos_theta3)))
    k1 = a2 + a3 * math.cos(theta3)
    k2 = a3 * math.sin(theta3)
    theta2 = math.atan2(height * k1 - rho * k2, rho * k1 + height * k2)
    return (theta1, theta2, theta3), reachable


def inverse_kinematics(
    p_AT, geometry: ArmGeometry = ArmGeometry(), *, theta1_on_axis: float = 0.0
) -> InverseKinematicsResult:
    """Joint angles that put E at the target p_AT, Eq. 2.1-2.3.

    The target is first replaced by :func:`closest_reachable_point` (so an
    unreachable target gives the arm stretched, or folded, towards it and
    ``reachable=False``). Then θ1 = atan2(y, x) (Eq. 2.1), θ3 = arccos(·) ∈
    [0, π] (Eq. 2.3) and θ2 from Eq. 2.2 written with atan2 so that every
    quadrant comes out right.

    Singular cases, and what this function does there:

    * target on the torsion axis (x = y = 0): θ1 is undefined; it returns
      ``theta1_on_axis`` (pass the current θ1 to avoid a needless turn).
    * fully stretched (distance from the shoulder = a2 + a3): θ3 = 0 exactly;
      the arm is at a kinematic singularity (no radial motion possible) but
      the solution is unique.
    * folded (distance = |a2 - a3|): θ3 = π. With a2 = a3 that means E on the
      shoulder, where θ2 is undefined and 0 is returned.

    Args:
        p_AT: the target T measured from A's origin, expressed in A (m).
        geometry: the link lengths.
        theta1_on_axis: θ1 (rad) to return when the target is on the axis.

    Raises:
        ValueError: naming the argument when p_AT or theta1_on_axis is not
            finite or p_AT is not three numbers.
        ArgumentTypeError: naming the argument when one is of the wrong type.
    """
    x, y, z = _checked_target(p_AT, geometry)
    theta1_on_axis = finite_number(theta1_on_axis, "theta1_on_axis")
    angles, reachable = inverse_kinematics_unchecked(x, y, z, geometry, theta1_on_axis)
    theta = np.array(angles)
    return InverseKinematicsResult(
        theta=theta, reachable=bool(reachable), p_AE=forward_kinematics(theta, geometry)
    )


def rotation_from_attitude_angles(angles) -> np.ndarray:
    """R_WS from the 1-2-3 attitude angles (roll, pitch, yaw) in rad.

    Hughes' sequence, Eq. 2.28: C_ba = C3(θ3) C2(θ2) C1(θ1) with a = W and
    b = S maps W components into S components, so R_WS = C_baᵀ, written out
    term by term from Eq. 2.29. This is not Drake's RollPitchYaw
    (R = Rz·Ry·Rx).
    """
    theta1, theta2, theta3 = as_finite_vector(angles, "angles")
    c1, s1 = math.cos(theta1), math.sin(theta1)
    c2, s2 = math.cos(theta2), math.sin(theta2)
    c3, s3 = math.cos(theta3), math.sin(theta3)
    # Rows of R_WS = columns of C_ba (Eq. 2.29).
    return np.array(
        [
            [c3 * c2, -s3 * c2, s2],
            [s3 * c1 + c3 * s2 * s1, c3 * c1 - s3 * s2 * s1, -c2 * s1],
            [s3 * s1 - c3 * s2 * c1, c3 * s1 + s3 * s2 * c1, c2 * c1],
        ]
    )


def rotations_from_quaternions(wxyz: np.ndarray) -> np.ndarray:
    """The rotation matrices (N × 3 × 3) of quaternions (N × 4 rows of
    [w, x, y, z], as a plant's state holds a floating body's), of unit
    norm or not: scaled by 2/|q|², as Drake's RotationMatrix(Quaternion)
    normalizes an integrated quaternion (the plant's poses agree to 1e-15).
    Vectorised over a log's rows, where a pydrake call per row costs more
    than the arithmetic."""
    w, x, y, z = np.asarray(wxyz, dtype=float).T
    scale = 2.0 / (w * w + x * x + y * y + z * z)
    sx, sy, sz = scale * x, scale * y, scale * z
    return np.stack(
        [
            np.stack([1.0 - sy * y - sz * z, sx * y - sz * w, sx * z + sy * w], axis=-1),
            np.stack([sx * y + sz * w, 1.0 - sx * x - sz * z, sy * z - sx * w], axis=-1),
            np.stack([sx * z - sy * w, sy * z + sx * w, 1.0 - sx * x - sy * y], axis=-1),
        ],
        axis=1,
    )


def attitude_angles(R_WS) -> np.ndarray:
    """The 1-2-3 attitude angles (roll, pitch, yaw) in rad of R_WS, Eq. 2.29.

    With C = R_WSᵀ: θ2 = asin(C[2,0]) (computed as atan2(C[2,0], hypot(C[2,1],
    C[2,2])), which is the same angle but well conditioned near ±90°),
    θ1 = atan2(-C[2,1], C[2,2]), θ3 = atan2(-C[1,0], C[0,0]). Pitch is in
    [-π/2, π/2], roll and yaw in (-π, π].

    At pitch = ±90° (gimbal lock) only θ1 + θ3 (pitch +90°) or θ1 - θ3
    (pitch -90°) is defined; this function then returns θ3 = 0 and puts the
    whole rotation into θ1, so that ``rotation_from_attitude_angles`` of the
    result still equals R_WS.

    Args:
        R_WS: a Drake ``RotationMatrix`` or a 3×3 array.
    """
    return attitude_angles_unchecked(as_rotation_matrix(R_WS, "R_WS"))


def attitude_angles_unchecked(R_WS: np.ndarray) -> np.ndarray:
    """:func:`attitude_angles` of a 3×3 ndarray known to be a rotation (for
    example one that MultibodyPlant computed): no validation, for hot paths."""
    C = R_WS.T
    cos_theta2 = math.hypot(C[2, 1], C[2, 2])
    theta2 = math.atan2(C[2, 0], cos_theta2)
    if cos_theta2 > _GIMBAL_TOLERANCE:
        theta1 = math.atan2(-C[2, 1], C[2, 2])
        theta3 = math.atan2(-C[1, 0], C[0, 0])
    else:
        # Eq. 2.29 with c2 = 0: C[1,1] = cos(θ1 ± θ3), C[1,2] = sin(θ1 ± θ3).
        theta1 = math.atan2(C[1, 2], C[1, 1])
        theta3 = 0.0
    return np.array([theta1, theta2, theta3])


def attitude_angles_of_rotations(R_WS: np.ndarray) -> np.ndarray:
    """:func:`attitude_angles_unchecked` of N rotations at once (N × 3 × 3
    to N × 3), the same formulas and gimbal-lock branch row by row, for a
    log's rows."""
    R_WS = np.asarray(R_WS, dtype=float)
    # C = R_WSᵀ: C[2,1] = R[1,2], C[2,2] = R[2,2], C[2,0] = R[0,2], ...
    cos_theta2 = np.hypot(R_WS[:, 1, 2], R_WS[:, 2, 2])
    regular = cos_theta2 > _GIMBAL_TOLERANCE
    return np.stack(
        [
            np.where(
                regular,
                np.arctan2(-R_WS[:, 1, 2], R_WS[:, 2, 2]),
                np.arctan2(R_WS[:, 2, 1], R_WS[:, 1, 1]),
            ),
            np.arctan2(R_WS[:, 0, 2], cos_theta2),
            np.where(regular, np.arctan2(-R_WS[:, 0, 1], R_WS[:, 0, 0]), 0.0),
        ],
        axis=1,
    )


def target_in_arm_frame(X_WS, p_WT) -> np.ndarray:
    """The target vector p_AT (m, in A), Eq. 2.39-2.41.

    p_AT = R_WAᵀ (p_WT - p_WA) with R_WA = R_WS and p_WA = p_WS + R_WS p_SA.
    Evaluated every control period from the measured satellite pose, this is
    the report's "dynamic correction of positioning errors".

    Args:
        X_WS: the satellite pose, a Drake ``RigidTransform`` or a 4×4 array.
        p_WT: the target point T in W (m).
    """
    if hasattr(X_WS, "GetAsMatrix4"):
        X_WS = X_WS.GetAsMatrix4()
    X = as_finite_array(X_WS, "X_WS", (4, 4), "a 4×4 pose")
    if not np.array_equal(X[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"X_WS's last row must be [0, 0, 0, 1], got {short_repr(X[3].tolist())}")
    R_WS = as_rotation_matrix(X[:3, :3], "X_WS rotation")
    p_WS = X[:3, 3]
    p_WT = as_finite_vector(p_WT, "p_WT")
    with np.errstate(over="ignore", invalid="ignore"):
        p_AT = target_in_arm_frame_unchecked(R_WS, p_WS, p_WT)
    if not np.all(np.isfinite(p_AT)):
        raise ValueError(
            f"p_WT - X_WS translation overflows: p_WT = {short_repr(p_WT.tolist())}, "
            f"X_WS translation = {short_repr(p_WS.tolist())}"
        )
    return p_AT


def target_in_arm_frame_unchecked(R_WS: np.ndarray, p_WS: np.ndarray, p_WT: np.ndarray):
    """:func:`target_in_arm_frame` from R_WS, p_WS and p_WT as ndarrays
    known to be valid: no checks, for hot paths."""
    return R_WS.T.dot(p_WT - p_WS) - p_SA
