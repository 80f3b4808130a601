"""The goal drift's low-pass against closed forms: the step response of
(4ω³ s + ω⁴) / (s + ω)⁴, a ramp followed without lag, and the shift that
moves its offset into the move's goal without changing what it does."""

import math

import numpy as np
import pytest

from saros_drake.systems.goal_drift import OMEGA, GoalDriftFilter

PERIOD = 1.0 / 8.0


def _step(omega, t):
    """c, c', c'' of the low-pass's response to a unit step at t = 0 (zero
    before), x = ω t: 1 - e^-x (1 + x + x²/2 - x³/2), ω e^-x (2x² - x³/2),
    ω² e^-x (4x - 7x²/2 + x³/2); and its integral, from ∫ e^-y y^n dy =
    n! (1 - e^-x Σ_k≤n x^k / k!)."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    x = omega * t
    decay = math.exp(-x)

    def moment(n):
        return math.factorial(n) * (
            1.0 - decay * sum(x**k / math.factorial(k) for k in range(n + 1))
        )

    integral = t - (moment(0) + moment(1) + moment(2) / 2.0 - moment(3) / 2.0) / omega
    return (
        integral,
        1.0 - decay * (1.0 + x + x * x / 2.0 - x**3 / 2.0),
        omega * decay * (2.0 * x * x - x**3 / 2.0),
        omega**2 * decay * (4.0 * x - 3.5 * x * x + x**3 / 2.0),
    )


@pytest.mark.parametrize("omega", [1.0, OMEGA])
def test_step_response_is_the_closed_form(omega):
    """A drift that jumps to 1 (and -2, 0.5 on the other joints) reaches the
    low-pass as a ramp over the first period: its response is the step
    response's difference over one period, divided by it. Exact at the
    samples (the discretisation is)."""
    drift = [1.0, -2.0, 0.5]
    filter_ = GoalDriftFilter(PERIOD, omega)
    state = filter_.zero(3)
    for k in range(1, 161):
        state = filter_.step(state, drift)
        now, before = _step(omega, k * PERIOD), _step(omega, (k - 1) * PERIOD)
        # c from the integral, c' from c, c'' from c' (one derivative down).
        shape = [(a - b) / PERIOD for a, b in zip(now[:3], before[:3], strict=True)]
        output = filter_.output(state)
        for row, value in enumerate(shape):
            np.testing.assert_allclose(
                output[3 * row : 3 * row + 3], np.multiply(drift, value), rtol=0, atol=1e-12
            )


@pytest.mark.parametrize("omega", [1.0, OMEGA])
def test_a_ramp_is_followed_without_lag(omega):
    """Goals drifting at a steady rate r: the low-pass's input is the ramp
    through them, one period late (it reaches each period's drift at the
    period's end), and the low-pass adds no lag of its own nor a ripple."""
    rate = 1e-3
    filter_ = GoalDriftFilter(PERIOD, omega)
    state = filter_.zero(3)
    steps = int(60.0 / omega / PERIOD)
    for k in range(steps):
        state = filter_.step(state, [rate * k * PERIOD] * 3)
    c = filter_.output(state)
    np.testing.assert_allclose(c[:3], rate * (steps - 1) * PERIOD, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c[3:6], rate, rtol=1e-9)
    np.testing.assert_allclose(c[6:], 0.0, atol=1e-12)


def test_the_shift_changes_nothing_but_the_offset():
    rng = np.random.default_rng(3)
    filter_ = GoalDriftFilter(PERIOD)
    state = filter_.zero(3)
    drifts = rng.normal(scale=1e-3, size=(40, 3)).cumsum(axis=0)
    for drift in drifts[:20]:
        state = filter_.step(state, drift.tolist())
    shift = filter_.output(state)[:3]
    shifted = filter_.shifted(state, shift)
    np.testing.assert_allclose(filter_.output(shifted)[:3], 0.0, atol=1e-15)
    for drift in drifts[20:]:
        state = filter_.step(state, drift.tolist())
        shifted = filter_.step(shifted, (drift - shift).tolist())
        plain, moved = filter_.output(state), filter_.output(shifted)
        np.testing.assert_allclose(np.subtract(plain[:3], shift), moved[:3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(plain[3:], moved[3:], rtol=0, atol=1e-15)
