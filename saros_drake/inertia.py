"""Rigid-body inertia helpers of the report (section 2.1.2, Eq. 2.15-2.16)."""

from __future__ import annotations

import math

import numpy as np

from saros_drake.kinematics import as_finite_vector


def positive_number(value, name: str) -> float:
    """``value`` as a float, or ValueError naming ``name`` unless finite and > 0."""
    if not (isinstance(value, int | float | np.floating) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return float(value)


def box_inertia(mass: float, length: float, width: float, height: float) -> np.ndarray:
    """The inertia (kg·m²) of a uniform box about its centre of mass, Eq. 2.16.

    The box's frame has ``length`` along x, ``width`` along y and ``height``
    along z, so the diagonal is (m(w² + h²)/12, m(l² + h²)/12, m(l² + w²)/12):
    the first entry is the moment about the length axis. (Eq. 2.16 as printed
    in the report permutes the three axes; the chaser spec's convention, the
    moment about the length axis being m(w² + h²)/12, is the one used here.)
    A link whose length lies along another axis (link0: 0.5 m along the
    torsion axis z) takes the matching permutation of this diagonal.

    Args:
        mass: kg. length, width, height: m; all positive and finite.

    Returns:
        The 3×3 diagonal inertia matrix about the box's centre of mass.
    """
    m = positive_number(mass, "mass")
    l = positive_number(length, "length")  # noqa: E741 (l is the report's symbol)
    w = positive_number(width, "width")
    h = positive_number(height, "height")
    return np.diag([m * (w**2 + h**2), m * (l**2 + h**2), m * (l**2 + w**2)]) / 12.0


def parallel_axis(I_C, mass: float, p_AC) -> np.ndarray:
    """Steiner's theorem, Eq. 2.15: the inertia about point A from that about C.

    ᴬI = ᶜI + m (p·p I₃ - p pᵀ) with p = p_AC, the centre of mass C measured
    from A; both inertias are expressed in the same frame as p_AC.

    Args:
        I_C: 3×3 inertia about the centre of mass (kg·m²).
        mass: kg.
        p_AC: the centre of mass measured from A (m).
    """
    I_C = np.asarray(I_C, dtype=float)
    if I_C.shape != (3, 3) or not np.all(np.isfinite(I_C)):
        raise ValueError(f"I_C must be a finite 3×3 matrix, got {I_C.tolist()}")
    m = positive_number(mass, "mass")
    p = as_finite_vector(p_AC, "p_AC")
    return I_C + m * (p @ p * np.eye(3) - np.outer(p, p))
