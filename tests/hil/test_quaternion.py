"""The link's quaternion helpers against pydrake's Quaternion and RotationMatrix."""

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from saros_drake.hil.quaternion import rotation_angle, slerp


def _random_unit(rng) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _angle(q0, q1) -> float:
    R_01 = RotationMatrix(Quaternion(q0)).InvertAndCompose(RotationMatrix(Quaternion(q1)))
    return R_01.ToAngleAxis().angle()


@pytest.mark.parametrize("seed", range(5))
def test_slerp_is_pydrakes_along_the_shortest_arc(seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):
        q0, q1, f = _random_unit(rng), _random_unit(rng), rng.uniform()
        if np.dot(q0, q1) < 0.0:  # pydrake's slerp takes the short way too
            expected = Quaternion(q0).slerp(f, Quaternion(-q1)).wxyz()
        else:
            expected = Quaternion(q0).slerp(f, Quaternion(q1)).wxyz()
        q = slerp(q0, q1, f)
        assert abs(np.linalg.norm(q) - 1.0) <= 1e-15
        assert np.allclose(q, expected, rtol=0, atol=1e-12) or np.allclose(
            q, -expected, rtol=0, atol=1e-12
        )
        assert rotation_angle(q0, q1) == pytest.approx(_angle(q0, q1), abs=1e-12)
        # A fraction f of the way: the angle splits as f : 1 - f.
        assert rotation_angle(q0, q) == pytest.approx(f * _angle(q0, q1), abs=1e-12)


def test_small_angles_and_either_sign():
    q0 = RotationMatrix(RollPitchYaw(0.1, -0.2, 0.3)).ToQuaternion().wxyz()
    turn = RotationMatrix(RollPitchYaw(1e-9, 0.0, 0.0))
    q1 = (RotationMatrix(Quaternion(q0)) @ turn).ToQuaternion().wxyz()
    # acos of the dot product would lose this angle entirely (about 1e-8 rad of noise).
    assert rotation_angle(q0, q1) == pytest.approx(1e-9, rel=1e-6)
    assert rotation_angle(q0, -q1) == pytest.approx(1e-9, rel=1e-6)
    assert rotation_angle(q0, q0) == 0.0
    assert np.array_equal(slerp(q0, q0, 0.5), q0 / np.linalg.norm(q0))
    assert rotation_angle(np.array([1.0, 0, 0, 0]), np.array([0.0, 0, 0, 1])) == pytest.approx(
        math.pi
    )
