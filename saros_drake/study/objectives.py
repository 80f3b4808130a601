"""A study's objectives, computed from a run's log (see spec.OBJECTIVE_KINDS)."""

import math

import numpy as np

from saros_drake.config import Criterion
from saros_drake.scenarios.criteria import TIME_TOLERANCE, evaluate_criterion
from saros_drake.study.spec import Objective


def measure(objective: Objective, result) -> float:
    """The objective's value for a run's ``result`` (a ScenarioResult)."""
    log = result.log
    time_s = log["time"]
    duration = result.config.scenario.duration
    end = duration if objective.end is None else objective.end
    window = (time_s >= objective.start - TIME_TOLERANCE) & (time_s <= end + TIME_TOLERANCE)
    kind = objective.kind
    if kind == "peak_attitude_error":
        error = log["attitude_angles"][window] - log["attitude_command"][window]
        return float(np.abs(error).max(initial=0.0))
    if kind == "peak_robot_torque":
        torque = log["robot_torque_on_satellite"][window]
        return float(np.linalg.norm(torque, axis=1).max(initial=0.0))
    if kind in ("actuator_energy", "actuator_impulse"):
        return _held_integral(kind, result, objective.start, end)
    if kind == "final_distance_error":
        return float(log["distance_error"][-1])
    if kind == "reach_time":
        above = np.flatnonzero(log["distance_error"] >= objective.bound)
        if len(above) == 0:
            return float(time_s[0])
        if above[-1] == len(time_s) - 1:
            return float(result.sim_time)  # never settles: the run's end
        return float(time_s[above[-1] + 1])
    criterion = Criterion(
        name=objective.name,
        signal=objective.signal,
        metric=objective.metric,
        threshold=math.inf,
        reference=objective.reference,
        components=list(objective.components),
        start=objective.start,
        end=objective.end,
    )
    return float(evaluate_criterion(criterion, log, duration, sim_time=result.sim_time).measured)


def _held_integral(kind: str, result, start: float, end: float) -> float:
    """∫ |τ|² dt or ∫ |τ| dt of the attitude torque as applied (each sample
    held from the one before it) over [start, end]."""
    times, torque_W = result.applied_torque_W
    magnitude = np.linalg.norm(torque_W, axis=1)
    integrand = magnitude**2 if kind == "actuator_energy" else magnitude
    # Row j holds over (times[j-1], times[j]]: clip each hold to the window.
    left = np.clip(times[:-1], start, end)
    right = np.clip(times[1:], start, end)
    return float(np.sum(integrand[1:] * (right - left)))
