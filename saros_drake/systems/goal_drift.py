"""The smooth part of dynamic correction: the arm follows its goal's drift
through a low-pass filter instead of replanning towards every new goal.

With dynamic correction the joint goal moves every period: the satellite
turns under the arm's reaction, and the target vector p_AT with it (up to
~1.3e-4 rad a period on joint 3 during Test 6's reach). Ruckig's plan is
time-optimal and jerk-limited, so a plan towards a goal moved by δ begins
with a correction pulse of about (δ j² / 2)^(1/3) (1.7e-3 rad/s² for δ = 1e-6
rad at j = 0.1 rad/s³): replanned every period, the arm's acceleration
carried an 8 Hz ripple of ±3e-3 rad/s² (6 % of its limit), in its torque on
the satellite too, and that ripple set the integrator's step while the arm
moved (64 steps a second instead of 8).

So the generator (``joint_trajectory``) holds the goal g0 of a move while
the arm moves (unless the goal drifts by more than ``_DRIFT_DISTANCE``
there, which replans the move), and once the move rests on g0 it follows
the drift u = g − g0 (the satellite's PID is still taking out the attitude
error the reach left) through a low-pass whose output c (with c', c'') is
added to the move:

    C(s) / U(s) = (4ω³ s + ω⁴) / (s + ω)⁴.

Four poles at −ω, so that c, c' and c'' are continuous and only the jerk
changes at the samples; the zero makes it follow a goal drifting at a
steady rate without lag (the error is s² (s² + 4ωs + 6ω²) / (s + ω)⁴ times
the drift: nothing for a ramp once its start has died out, in ~6/ω s). A
plain (s + ω)⁻³ lags such a goal by 3 ġ / ω: at ω = 1 rad/s Test 6's reach
came within 1 mm 14 s later than with ruckig replanned every period. The
input goes linearly from one period's drift to the next (held for the
period, a staircase, it adds an 8 Hz ripple: 1.4e-4 rad/s² for a goal
drifting at 1 mrad/s at ω = 3 rad/s). The exact discretisation (below)
makes it a few multiplications per sample.
"""

from __future__ import annotations

import numpy as np

#: The filter's corner (rad/s). The acceleration and jerk it needs for a
#: given drift grow as ω² and ω³; the lag of what is not a steady drift
#: falls as 1/ω.
OMEGA = 3.0
#: Order of the low-pass (its states per joint; the state holds the last
#: drift besides).
ORDER = 4


def _discretised(period: float, omega: float):
    """(Φ, γ_prev, γ_new) with x(t + T) = Φ x(t) + γ_prev u_prev + γ_new u
    for u going linearly from u_prev to u over the period T, x the state of
    the fourth-order system x⁗ = u − (4ω x‴ + 6ω² x″ + 4ω³ x′ + ω⁴ x) with
    its first three derivatives: the exponential of the system matrix
    augmented by the input and its slope, by its Taylor series (‖M‖ < 2 at
    8 Hz and ω = 3 rad/s: 60 terms are exact to rounding)."""
    A = np.zeros((ORDER, ORDER))
    A[:-1, 1:] = np.eye(ORDER - 1)
    A[-1] = [-(omega**4), -4.0 * omega**3, -6.0 * omega**2, -4.0 * omega]
    size = ORDER + 2
    M = np.zeros((size, size))
    M[:ORDER, :ORDER] = A * period
    M[ORDER - 1, ORDER] = period  # the highest derivative gets u
    M[ORDER, ORDER + 1] = period  # u' = its slope
    exponential, term = np.eye(size), np.eye(size)
    for k in range(1, 60):
        term = term @ M / k
        exponential = exponential + term
    phi = exponential[:ORDER, :ORDER]
    # From u(0) = u_prev and the slope (u - u_prev) / T.
    gamma_u, gamma_slope = exponential[:ORDER, ORDER], exponential[:ORDER, ORDER + 1] / period
    return phi, gamma_u - gamma_slope, gamma_slope


class GoalDriftFilter:
    """The low-pass of the module docstring for ``period``, on every joint
    at once. A state is 5n floats: x and its first three derivatives, each
    for every one of n joints, then the drift of the last period;
    :meth:`output` gives c, c', c''. Each is one small matrix product
    (Python loops over its 60 terms cost 20 times more). Holds no state of
    its own."""

    def __init__(self, period: float, omega: float = OMEGA):
        self.omega = w = float(omega)
        phi, gamma_prev, gamma_new = _discretised(float(period), w)
        # The state one period on, from the state's rows and the new drift.
        self._step = np.hstack([phi, gamma_prev[:, None], gamma_new[:, None]])
        # c and its first two derivatives: ω⁴ x^(i) + 4ω³ x^(i+1).
        self._output = np.zeros((3, ORDER + 1))
        for i in range(3):
            self._output[i, i], self._output[i, i + 1] = w**4, 4.0 * w**3
        self._c0 = w**4

    def zero(self, joints: int) -> np.ndarray:
        """The state at rest with no drift."""
        return np.zeros((ORDER + 1) * joints)

    def step(self, state, drift) -> np.ndarray:
        """The state one period later, the input going linearly from the
        last period's drift to ``drift`` (u per joint)."""
        n = len(drift)
        rows = np.empty((ORDER + 2, n))
        rows[: ORDER + 1] = np.reshape(state, (ORDER + 1, n))
        rows[ORDER + 1] = drift
        return np.concatenate([self._step.dot(rows).reshape(-1), rows[ORDER + 1]])

    def output(self, state) -> list:
        """c, then c', then c'' (rad, rad/s, rad/s²) of every joint, as
        floats."""
        n = len(state) // (ORDER + 1)
        return self._output.dot(np.reshape(state, (ORDER + 1, n))).reshape(-1).tolist()

    def shifted(self, state, shift) -> np.ndarray:
        """The state whose output is that of ``state`` less ``shift`` (per
        joint) and that, driven by the drift less ``shift``, goes on as
        ``state`` would: the filter is linear, time-invariant and of unit
        gain, so only x (by shift / ω⁴) and the last drift move."""
        n = len(shift)
        moved = np.array(state, dtype=float)
        moved[:n] -= np.asarray(shift) / self._c0
        moved[ORDER * n :] -= shift
        return moved
