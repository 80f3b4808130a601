"""The report's kinematics (Eq. 2.1-2.6, 2.28-2.29, 2.39-2.41) against
independent truth: the term-by-term equations, brute-force searches and Drake."""

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from saros_drake.kinematics import (
    ArmGeometry,
    attitude_angles,
    attitude_angles_of_rotations,
    closest_reachable_point,
    forward_kinematics,
    inverse_kinematics,
    rotation_from_attitude_angles,
    rotations_from_quaternions,
    target_in_arm_frame,
)

rng = np.random.default_rng(20190315)


def eq_2_29(theta1, theta2, theta3):
    """C_ba of Eq. 2.29, term by term as printed in the report."""
    c1, s1 = math.cos(theta1), math.sin(theta1)
    c2, s2 = math.cos(theta2), math.sin(theta2)
    c3, s3 = math.cos(theta3), math.sin(theta3)
    return np.array(
        [
            [c3 * c2, s3 * c1 + c3 * s2 * s1, s3 * s1 - c3 * s2 * c1],
            [-s3 * c2, c3 * c1 - s3 * s2 * s1, c3 * s1 + s3 * s2 * c1],
            [s2, -c2 * s1, c2 * c1],
        ]
    )


def test_forward_kinematics_hand_values():
    g = ArmGeometry()
    np.testing.assert_allclose(forward_kinematics([0, 0, 0]), [2.0, 0.0, 0.5], atol=1e-15)
    # Shoulder up 90°: link1 vertical, then elbow 90° bends link2 back to -x.
    np.testing.assert_allclose(
        forward_kinematics([0, math.pi / 2, math.pi / 2]), [-1.0, 0.0, 1.5], atol=1e-15
    )
    # Torsion 90° turns the stretched arm to +y.
    np.testing.assert_allclose(forward_kinematics([math.pi / 2, 0, 0]), [0.0, 2.0, 0.5], atol=1e-15)
    custom = ArmGeometry(a1=0.3, a2=0.7, a3=0.4)
    np.testing.assert_allclose(forward_kinematics([0, 0, 0], custom), [1.1, 0.0, 0.3])
    assert g.inner_radius == 0.0 and g.outer_radius == 2.0


def test_inverse_kinematics_round_trips_on_the_elbow_branch():
    for _ in range(500):
        theta = np.array(
            [
                rng.uniform(-math.pi, math.pi),
                rng.uniform(-math.pi / 2, math.pi / 2),
                rng.uniform(0.01, math.pi - 0.01),
            ]
        )
        p_AE = forward_kinematics(theta)
        result = inverse_kinematics(p_AE)
        assert result.reachable
        assert 0.0 <= result.theta[2] <= math.pi
        np.testing.assert_allclose(result.p_AE, p_AE, atol=1e-12)
        # Away from the torsion axis the angles themselves come back (the
        # elbow branch with the reach on the θ1 side).
        reach = math.cos(theta[1]) + math.cos(theta[1] + theta[2])
        if reach > 1e-6:
            np.testing.assert_allclose(result.theta, theta, atol=1e-9)


def test_inverse_kinematics_equation_2_2_and_2_3_quadrant_free_form():
    """Eq. 2.2 with arctan (not atan2) agrees where its ratio's denominator is
    positive; Eq. 2.3 is the arccos of the law of cosines."""
    g = ArmGeometry()
    for _ in range(200):
        p = rng.uniform([0.2, -1.0, 0.2], [1.4, 1.0, 1.4])
        x, y, z = p
        r = math.hypot(x, y)
        theta3 = math.acos((x * x + y * y + (z - g.a1) ** 2 - 2.0) / 2.0)
        num = (z - g.a1) * (1 + math.cos(theta3)) - r * math.sin(theta3)
        den = r * (1 + math.cos(theta3)) + (z - g.a1) * math.sin(theta3)
        result = inverse_kinematics(p)
        assert result.theta[0] == pytest.approx(math.atan(y / x), abs=1e-12)
        assert result.theta[2] == pytest.approx(theta3, abs=1e-12)
        if den > 0:
            assert result.theta[1] == pytest.approx(math.atan(num / den), abs=1e-12)


def _brute_force_closest(p_AT, geometry, samples=400_000):
    """The reachable point closest to p_AT among a dense random set of joint
    angles: an independent check of the workspace projection."""
    theta = np.column_stack(
        [
            rng.uniform(-math.pi, math.pi, samples),
            rng.uniform(-math.pi, math.pi, samples),
            rng.uniform(0.0, math.pi, samples),
        ]
    )
    reach = geometry.a2 * np.cos(theta[:, 1]) + geometry.a3 * np.cos(theta[:, 1] + theta[:, 2])
    points = np.column_stack(
        [
            reach * np.cos(theta[:, 0]),
            reach * np.sin(theta[:, 0]),
            geometry.a1
            + geometry.a2 * np.sin(theta[:, 1])
            + geometry.a3 * np.sin(theta[:, 1] + theta[:, 2]),
        ]
    )
    distances = np.linalg.norm(points - p_AT, axis=1)
    return float(distances.min())


@pytest.mark.parametrize(
    "geometry", [ArmGeometry(), ArmGeometry(a1=0.5, a2=1.0, a3=0.6)], ids=["equal", "unequal"]
)
def test_out_of_workspace_targets_go_to_the_closest_reachable_point(geometry):
    targets = [np.array([5.0, 3.0, 4.0]), np.array([0.0, 0.0, 10.0]), np.array([-3.0, 0.5, -2.0])]
    if geometry.inner_radius > 0:
        targets.append(geometry.p_AShoulder + np.array([0.1, -0.1, 0.05]))
    for p_AT in targets:
        result = inverse_kinematics(p_AT, geometry)
        assert not result.reachable
        reached = float(np.linalg.norm(result.p_AE - p_AT))
        best = _brute_force_closest(p_AT, geometry)
        # The projection is exact; the random search can only be worse.
        assert reached <= best + 1e-12
        assert reached == pytest.approx(best, abs=5e-3)
        np.testing.assert_allclose(result.p_AE, closest_reachable_point(p_AT, geometry), atol=1e-12)


def test_singular_cases():
    g = ArmGeometry()
    on_axis = inverse_kinematics([0.0, 0.0, 2.5], theta1_on_axis=0.7)
    assert on_axis.reachable
    assert on_axis.theta[0] == 0.7
    np.testing.assert_allclose(on_axis.theta[1:], [math.pi / 2, 0.0], atol=1e-7)
    stretched = inverse_kinematics([2.0, 0.0, g.a1])
    assert stretched.reachable and stretched.theta[2] == 0.0
    folded = inverse_kinematics(g.p_AShoulder)
    assert folded.reachable
    assert folded.theta[2] == pytest.approx(math.pi)
    np.testing.assert_allclose(folded.p_AE, g.p_AShoulder, atol=1e-12)


@pytest.mark.parametrize("bad", [[math.nan, 0, 0], [0, math.inf, 0], [1, 2], "abc"])
def test_bad_targets_raise_naming_the_argument(bad):
    with pytest.raises(ValueError, match="p_AT"):
        inverse_kinematics(bad)


@pytest.mark.parametrize("bad", [[math.nan, 0, 0], [0, 0, -math.inf], [[0, 0, 0]], [1]])
def test_bad_angles_raise_naming_the_argument(bad):
    with pytest.raises(ValueError, match="theta"):
        forward_kinematics(bad)
    with pytest.raises(ValueError, match="angles"):
        rotation_from_attitude_angles(bad)


def test_bad_geometry_raises_naming_the_field():
    with pytest.raises(ValueError, match="a2"):
        ArmGeometry(a2=math.nan)
    with pytest.raises(ValueError, match="a1"):
        ArmGeometry(a1=-1.0)


def test_attitude_angles_against_equation_2_29_both_directions():
    pitches = list(rng.uniform(-1.5, 1.5, 300))
    pitches += [math.pi / 2 - 1e-6, -math.pi / 2 + 1e-6, math.pi / 2 - 1e-9, -math.pi / 2 + 1e-9]
    for pitch in pitches:
        angles = np.array([rng.uniform(-math.pi, math.pi), pitch, rng.uniform(-math.pi, math.pi)])
        C_ba = eq_2_29(*angles)
        # angles -> matrix
        np.testing.assert_allclose(rotation_from_attitude_angles(angles), C_ba.T, atol=1e-15)
        # matrix -> angles (R_WS = C_baᵀ), as a RotationMatrix and as an array.
        recovered = attitude_angles(RotationMatrix(C_ba.T))
        np.testing.assert_allclose(attitude_angles(C_ba.T), recovered, atol=0)
        np.testing.assert_allclose(eq_2_29(*recovered), C_ba, atol=1e-12)
        if abs(abs(pitch) - math.pi / 2) > 1e-3:
            np.testing.assert_allclose(recovered, angles, atol=1e-12)
        else:
            assert recovered[1] == pytest.approx(pitch, abs=1e-12)


def test_attitude_angles_in_gimbal_lock():
    for pitch in (math.pi / 2, -math.pi / 2):
        C_ba = eq_2_29(0.4, pitch, 0.25)
        recovered = attitude_angles(C_ba.T)
        assert recovered[2] == 0.0
        np.testing.assert_allclose(eq_2_29(*recovered), C_ba, atol=1e-12)


def test_attitude_angles_are_not_drake_roll_pitch_yaw():
    angles = np.array([0.3, -0.2, 0.5])
    R_drake = RollPitchYaw(angles).ToRotationMatrix().matrix()
    assert np.max(np.abs(R_drake - rotation_from_attitude_angles(angles))) > 0.05
    # Small angles: both are I + θ× to first order (Eq. 2.30 transposed).
    small = np.array([1e-4, -2e-4, 3e-4])
    np.testing.assert_allclose(
        rotation_from_attitude_angles(small),
        RollPitchYaw(small).ToRotationMatrix().matrix(),
        atol=1e-7,
    )


def test_attitude_angles_reject_non_rotations():
    with pytest.raises(ValueError, match="R_WS"):
        attitude_angles(np.diag([1.0, 1.0, 1.1]))
    with pytest.raises(ValueError, match="R_WS"):
        attitude_angles(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="R_WS"):
        attitude_angles(np.full((3, 3), math.nan))
    with pytest.raises(ValueError, match="R_WS"):
        attitude_angles(np.eye(2))


def test_target_in_arm_frame_equation_2_41():
    # Identity pose: A is 1 m above the satellite CoM.
    np.testing.assert_allclose(
        target_in_arm_frame(RigidTransform(), [2.0, 0.0, 1.5]), [2.0, 0.0, 0.5]
    )
    for _ in range(100):
        angles = rng.uniform(-1.0, 1.0, 3)
        R_WS = rotation_from_attitude_angles(angles)
        p_WS = rng.uniform(-5, 5, 3)
        p_WT = rng.uniform(-5, 5, 3)
        X_WS = RigidTransform(RotationMatrix(R_WS), p_WS)
        # Eq. 2.41 in the report's words: V_ag = C_ca V_OT - P_SR, with C_ca
        # = C_ba (Eq. 2.40 for a single rotation) and V_OT = p_WT - p_WS.
        expected = eq_2_29(*angles) @ (p_WT - p_WS) - np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(target_in_arm_frame(X_WS, p_WT), expected, atol=1e-12)
        np.testing.assert_allclose(
            target_in_arm_frame(X_WS.GetAsMatrix4(), p_WT), expected, atol=1e-12
        )
    with pytest.raises(ValueError, match="p_WT"):
        target_in_arm_frame(RigidTransform(), [math.nan, 0, 0])
    bad = np.eye(4)
    bad[0, 3] = math.inf
    with pytest.raises(ValueError, match="X_WS"):
        target_in_arm_frame(bad, [0, 0, 0])


def test_equation_2_29_is_the_product_of_equation_2_28():
    """The closed form used by rotation_from_attitude_angles equals
    C3(θ3) C2(θ2) C1(θ1) built from Hughes' principal rotations."""

    def principal(axis, angle):
        c, s = math.cos(angle), math.sin(angle)
        C = np.eye(3)
        i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic, as in Hughes
        C[i, i], C[i, j], C[j, i], C[j, j] = c, s, -s, c
        return C

    for _ in range(100):
        angles = rng.uniform(-math.pi, math.pi, 3)
        C_ba = principal(2, angles[2]) @ principal(1, angles[1]) @ principal(0, angles[0])
        np.testing.assert_allclose(rotation_from_attitude_angles(angles), C_ba.T, atol=1e-15)


def test_rotations_from_quaternions_normalize_as_drake_does():
    """An integrated quaternion is not of unit norm: the rotation of
    q/|q|, as Drake's RotationMatrix(Quaternion) and a plant's floating body
    pose take it, for every row at once (a log's)."""
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[0] = [1.0, 0.0, 0.0, 0.0]
    truth = np.array([RotationMatrix(Quaternion(row)).matrix() for row in q])
    off_norm = q * (1.0 + rng.uniform(-1e-4, 1e-4, size=(50, 1)))
    rotations = rotations_from_quaternions(off_norm)
    assert rotations.shape == (50, 3, 3)
    np.testing.assert_allclose(rotations, truth, atol=1e-14, rtol=0)
    # Not normalized (the unit-quaternion formula), the rows would be off by
    # up to twice the norm's error: the tolerance above tells them apart.
    _, _, y, z = off_norm.T
    assert np.abs(1.0 - 2.0 * (y * y + z * z) - truth[:, 0, 0]).max() > 1e-5
    np.testing.assert_array_equal(rotations[0], np.eye(3))


def test_attitude_angles_of_rotations_row_by_row():
    """The vectorised angles equal the scalar function's, gimbal lock included."""
    angles = rng.uniform(-np.pi, np.pi, size=(40, 3))
    angles[:, 1] /= 2.0
    angles[0, 1], angles[1, 1] = np.pi / 2, -np.pi / 2  # gimbal lock both ways
    rotations = np.array([rotation_from_attitude_angles(a) for a in angles])
    expected = np.array([attitude_angles(R) for R in rotations])
    np.testing.assert_allclose(
        attitude_angles_of_rotations(rotations), expected, atol=1e-15, rtol=0
    )
    assert expected[0, 2] == expected[1, 2] == 0.0
