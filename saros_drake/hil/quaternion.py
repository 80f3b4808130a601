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
    # On Python floats: numpy's cross and norm of 3-vectors cost ~100 µs
    # together, and this runs in every cycle of the link (250 Hz).
    w0, x0, y0, z0 = np.asarray(q0, dtype=float).tolist()
    w1, x1, y1, z1 = np.asarray(q1, dtype=float).tolist()
    # The vector part of conj(q0)·q1: w0 v1 - w1 v0 - v0 × v1.
    x = w0 * x1 - w1 * x0 - (y0 * z1 - z0 * y1)
    y = w0 * y1 - w1 * y0 - (z0 * x1 - x0 * z1)
    z = w0 * z1 - w1 * z0 - (x0 * y1 - y0 * x1)
    dot = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1
    return math.atan2(math.sqrt(x * x + y * y + z * z), abs(dot))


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
