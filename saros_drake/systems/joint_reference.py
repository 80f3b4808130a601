"""The servo's reference between generator samples, at C++ cost.

The joint trajectory generator plans at its samples t_k (8 Hz); the servo
runs at every integrator stage. Between samples the reference must be the
planned trajectory at the current time, yet a Python call per stage costs
more than the rest of the run (BUILD_NOTES.md, "Speed"). So the generator
hands, once per period, the Taylor coefficients of polynomials in
τ = t − t_k to a continuous C++ LinearSystem whose output *is* those
polynomials: for a polynomial y of degree n it holds states z_0..z_{n−1},

    z_i' = z_{i+1} + w_{i+1}  (i < n − 1),   z_{n−1}' = w_n,
    y^(i) = z_i + w_i         (the outputs: value and derivatives),

so with held inputs w_i = y^(i)(0) − z_i(t_k) (and w_n = y^(n)) its output
over the period is exactly y(τ) = Σ y^(i)(0) τ^i / i!. The generator reads
z(t_k) back from the same system's output (the state rows), so rounding in
the integration never accumulates from one period to the next.

Two polynomials per joint: the position (degree 5, the quintic Hermite
interpolant of the planned state at both ends of the period: position,
velocity and acceleration continuous across samples) and the servo's
feed-forward torque (degree 3: the model's joint torques along it).

Output layout (:data:`OUTPUT_SIZES`, one Demultiplexer splits it):
[θ_d; θ̇_d] for the PidController, θ_d, θ̇_d, θ̈_d, τ_ff, then the states.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.primitives import LinearSystem

#: The LinearSystem's state is this times z. Its states are polynomials of
#: time that RK3 integrates exactly up to their cubic terms; the quintic's
#: higher terms (the snap and crackle of a jerk-limited plan) leave ~1e-11
#: rad in a period, and the generator reads the state back every period.
#: But the step-size control judges these states by its lower-order
#: estimate, which overstates their error by orders of magnitude (about
#: h³ y^(5) / 12 for the acceleration-level state): left unscaled, they set
#: a step of ~7 ms (Test 6: 13.4k steps instead of 2.4k). Scaled down, they
#: no longer set the step: the plant's states do.
STATE_SCALE = 1e-4
#: Degree of the position polynomial of a period (quintic Hermite).
POSITION_DEGREE = 5
#: Degree of the feed-forward torque polynomial (the position's second
#: derivative is cubic).
TORQUE_DEGREE = 3


def output_sizes(num_joints: int) -> list[int]:
    """Sizes of the reference's output blocks: [θ_d; θ̇_d], θ_d, θ̇_d, θ̈_d,
    τ_ff, state."""
    n = num_joints
    return [2 * n, n, n, n, n, state_size(n)]


def state_size(num_joints: int) -> int:
    return (POSITION_DEGREE + TORQUE_DEGREE) * num_joints


def input_size(num_joints: int) -> int:
    return (POSITION_DEGREE + 1 + TORQUE_DEGREE + 1) * num_joints


def make_joint_reference(num_joints: int) -> LinearSystem:
    """The LinearSystem described in the module docstring (continuous)."""
    n = num_joints
    chains = [
        (POSITION_DEGREE, 0, 0),
        (TORQUE_DEGREE, POSITION_DEGREE * n, (POSITION_DEGREE + 1) * n),
    ]
    num_x, num_u = state_size(n), input_size(n)
    A, B = np.zeros((num_x, num_x)), np.zeros((num_x, num_u))
    eye = np.eye(n)
    for degree, x0, u0 in chains:
        for i in range(degree):
            rows = slice(x0 + i * n, x0 + (i + 1) * n)
            if i + 1 < degree:
                A[rows, x0 + (i + 1) * n : x0 + (i + 2) * n] = eye
            B[rows, u0 + (i + 1) * n : u0 + (i + 2) * n] = eye

    def derivative(x0, u0, i):
        """Rows of C and D for y^(i) = z_i + w_i."""
        C, D = np.zeros((n, num_x)), np.zeros((n, num_u))
        C[:, x0 + i * n : x0 + (i + 1) * n] = eye
        D[:, u0 + i * n : u0 + (i + 1) * n] = eye
        return C, D

    (_, xp, up), (_, xt, ut) = chains
    blocks = [derivative(xp, up, 0), derivative(xp, up, 1)] * 2
    blocks += [derivative(xp, up, 2), derivative(xt, ut, 0)]
    C = np.vstack([c for c, _ in blocks] + [np.eye(num_x)])
    D = np.vstack([d for _, d in blocks] + [np.zeros((num_x, num_u))])
    # The system's own state is STATE_SCALE · z (see STATE_SCALE).
    return LinearSystem(A, STATE_SCALE * B, C / STATE_SCALE, D)


def hermite_matrix(period: float) -> np.ndarray:
    """H (6 × 6) with H @ [p0; v0; a0; p1; v1; a1] = the derivatives at
    τ = 0 (rows 0..5) of the quintic with position, velocity and
    acceleration (p0, v0, a0) at τ = 0 and (p1, v1, a1) at τ = ``period``."""
    h = period
    # Taylor coefficients c3..c5 from the end conditions (the standard
    # quintic Hermite), then derivatives = i! c_i.
    # (p, v, a) at h of the start state's own quadratic, and the gaps
    # [Δp; Δv; Δa] the rest of the quintic must close, from [start; end].
    coast = np.array([[1.0, h, h * h / 2.0], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    gaps = np.hstack([-coast, np.eye(3)])
    blend = np.array(
        [
            [10.0 / h**3, -4.0 / h**2, 0.5 / h],
            [-15.0 / h**4, 7.0 / h**3, -1.0 / h**2],
            [6.0 / h**5, -3.0 / h**4, 0.5 / h**3],
        ]
    )
    H = np.zeros((6, 6))
    H[:3, :3] = np.eye(3)
    H[3:] = np.diag([6.0, 24.0, 120.0]) @ blend @ gaps
    return H


def taylor_weights(tau: float, rows: int) -> np.ndarray:
    """w with w @ taylor[d:] = the d-th derivative at ``tau`` of the
    polynomial with Taylor rows ``taylor`` (``rows`` = len(taylor) − d)."""
    return np.array([tau**i / math.factorial(i) for i in range(rows)])


def reference_inputs(
    position_taylor: np.ndarray, torque_taylor: np.ndarray, z: np.ndarray
) -> np.ndarray:
    """The LinearSystem's held input for a period: Taylor rows of the
    position (POSITION_DEGREE + 1 rows) and of the torque (TORQUE_DEGREE + 1)
    and z at the period's start (the state rows of its output)."""
    n = position_taylor.shape[1]
    inputs = np.concatenate([position_taylor.reshape(-1), torque_taylor.reshape(-1)])
    # w_i = y^(i)(0) − z_i; the highest derivative of each has no state.
    p = POSITION_DEGREE * n
    inputs[:p] -= z[:p]
    inputs[p + n : p + n + TORQUE_DEGREE * n] -= z[p:]
    return inputs
