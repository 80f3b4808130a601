"""The criteria's metrics: what each measures and how, one table that the
config's validator (the names) and the scenarios' evaluator (the functions)
both read."""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Metric:
    #: What it measures, for the schema and the protocol.
    meaning: str
    #: The measure of a window ``x`` (samples × components), after the
    #: reference was subtracted; "overshoot" takes (x, reference) instead.
    measure: Callable[..., float]


def _overshoot(x: np.ndarray, reference: np.ndarray) -> float:
    """The largest fraction by which a component passes its final reference,
    relative to its step from the window's first sample."""
    step = reference[-1] - x[0]
    worst = 0.0
    for index in np.flatnonzero(np.abs(step) > 1e-12):
        beyond = (x[:, index] - reference[-1, index]) * np.sign(step[index])
        worst = max(worst, float(np.max(beyond)) / abs(step[index]))
    return worst


METRICS: dict[str, Metric] = {
    "max_abs": Metric("max |x|", lambda x: float(np.max(np.abs(x)))),
    "final_abs": Metric(
        "max |x| at the last sample of the window", lambda x: float(np.max(np.abs(x[-1])))
    ),
    "max_change": Metric("max |x(t) - x(start)|", lambda x: float(np.max(np.abs(x - x[0])))),
    "final_change": Metric(
        "max |x(end) - x(start)|", lambda x: float(np.max(np.abs(x[-1] - x[0])))
    ),
    "max_norm": Metric(
        "max over the window of the Euclidean norm over components",
        lambda x: float(np.max(np.linalg.norm(x, axis=1))),
    ),
    "final_norm": Metric(
        "the Euclidean norm over components at the window's end",
        lambda x: float(np.linalg.norm(x[-1])),
    ),
    "max_norm_change": Metric(
        "max ‖x(t) - x(start)‖", lambda x: float(np.max(np.linalg.norm(x - x[0], axis=1)))
    ),
    "overshoot": Metric(
        "with a reference (not subtracted then): the largest fraction by which a component "
        "passes the reference's final value, relative to its step from the window's first sample",
        _overshoot,
    ),
}
