"""Rigid-body inertia helpers of the report (section 2.1.2, Eq. 2.15-2.16)."""

from __future__ import annotations

import sys

import numpy as np

from saros_drake.kinematics import as_finite_array, as_finite_vector, positive_number, short_repr

# Relative slack of the inertia checks: it forgives the rounding of numbers
# typed from a table or computed (an eigenvalue carries ~1e-16 of the
# largest), never a body that cannot exist.
_INERTIA_TOLERANCE = 1e-12


def as_inertia_matrix(value, name: str) -> np.ndarray:
    """``value`` as a rigid body's 3×3 rotational inertia (kg·m²), or raises.

    A body's inertia about a point is symmetric and positive definite, and
    its principal moments satisfy the triangle inequality: none exceeds the
    sum of the other two (the mass is real in every direction).

    Raises:
        ArgumentTypeError: naming ``name`` when it is not numbers.
        ValueError: naming ``name`` when it is not a finite 3×3 matrix or is
            not the inertia of a body.
    """
    matrix = as_finite_array(value, name, (3, 3), "a 3×3 inertia matrix")
    # An asymmetric "inertia" is a typo, not a body.
    scale = max(1.0, float(np.max(np.abs(matrix))))
    if np.max(np.abs(matrix - matrix.T)) > _INERTIA_TOLERANCE * scale:
        raise ValueError(f"{name} must be symmetric, got {short_repr(matrix.tolist())}")
    moments = np.linalg.eigvalsh(matrix)  # ascending
    if not moments[0] > 0.0:
        raise ValueError(
            f"{name} must be positive definite, got principal moments "
            f"{short_repr(moments.tolist())} kg·m²"
        )
    if moments[0] + moments[1] < moments[2] * (1.0 - _INERTIA_TOLERANCE):
        raise ValueError(
            f"{name} breaks the triangle inequality: principal moments "
            f"{short_repr(moments.tolist())} kg·m², the largest above the sum of the others"
        )
    return matrix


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

    Raises:
        ValueError: naming the arguments when the moments overflow or
            underflow (a box too large or too small for a float).
    """
    m = positive_number(mass, "mass")
    l = positive_number(length, "length")  # noqa: E741 (l is the report's symbol)
    w = positive_number(width, "width")
    h = positive_number(height, "height")
    try:
        moments = np.array([m * (w**2 + h**2), m * (l**2 + h**2), m * (l**2 + w**2)]) / 12.0
    except OverflowError:  # a side's square beyond the float range (a product gives inf)
        moments = np.full(3, np.inf)
    if not (np.all(np.isfinite(moments)) and np.min(moments) >= sys.float_info.min):
        problem = "overflow" if not np.all(np.isfinite(moments)) else "underflow"
        raise ValueError(
            f"box_inertia(mass={m!r}, length={l!r}, width={w!r}, height={h!r}): the moments "
            f"of inertia {problem} a float ({short_repr(moments.tolist())} kg·m²)"
        )
    return np.diag(moments)


def parallel_axis(I_C, mass: float, p_AC) -> np.ndarray:
    """Steiner's theorem, Eq. 2.15: the inertia about point A from that about C.

    ᴬI = ᶜI + m (p·p I₃ - p pᵀ) with p = p_AC, the centre of mass C measured
    from A; both inertias are expressed in the same frame as p_AC.

    Args:
        I_C: 3×3 inertia about the centre of mass (kg·m²).
        mass: kg.
        p_AC: the centre of mass measured from A (m).

    Raises:
        ValueError, ArgumentTypeError: naming the argument that is not
            valid, or mass and p_AC when the result overflows.
    """
    I_C = as_inertia_matrix(I_C, "I_C")
    m = positive_number(mass, "mass")
    p = as_finite_vector(p_AC, "p_AC")
    with np.errstate(over="ignore", invalid="ignore"):
        I_A = I_C + m * (p @ p * np.eye(3) - np.outer(p, p))
    if not np.all(np.isfinite(I_A)):
        raise ValueError(
            f"parallel_axis overflows a float for mass = {m!r} kg, "
            f"p_AC = {short_repr(p.tolist())} m"
        )
    return I_A
