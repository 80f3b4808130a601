"""Unit quaternions (w, x, y, z) turned at a limited rate: the link's one set.

The EPOS publisher limits the commanded attitude's angular speed and the
facility emulator turns its robot at a limited rate; both step along the
shortest arc with these functions. They are numpy, not pydrake's
``Quaternion.slerp``, because the emulator must start without pydrake (in
a fraction of a second); tests/hil/test_quaternion.py checks them against
pydrake's. Everything else (a quaternion's rotation matrix, a rotation's
quaternion) is pydrake's ``RotationMatrix``.
"""

import math

import numpy as np


def _half_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """Half the rotation angle (rad) from q0 to q1, taken the short way.

    atan2 of the vector and scalar parts of conj(q0)·q1: accurate for small
    angles too, where acos of the dot product is not.
    """
    w0, v0, w1, v1 = q0[0], q0[1:], q1[0], q1[1:]
    vector = w0 * v1 - w1 * v0 - np.cross(v0, v1)
    return math.atan2(float(np.linalg.norm(vector)), abs(float(np.dot(q0, q1))))


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """The angle (rad, in [0, π]) of the rotation between unit quaternions q0
    and q1 (either sign of each)."""
    return 2.0 * _half_angle(q0, q1)


def slerp(q0: np.ndarray, q1: np.ndarray, f: float) -> np.ndarray:
    """The unit quaternion a fraction f along the shortest arc from q0 to q1
    (q1 taken in q0's hemisphere)."""
    if np.dot(q0, q1) < 0.0:
        q1 = -q1
    half = _half_angle(q0, q1)
    if half == 0.0:
        out = q0 + f * (q1 - q0)
    else:
        s = math.sin(half)
        out = (math.sin((1.0 - f) * half) / s) * q0 + (math.sin(f * half) / s) * q1
    return out / np.linalg.norm(out)
