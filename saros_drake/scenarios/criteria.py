"""The pass criteria: checked against the log's signals before a run,
measured on its log after it (the metrics: saros_drake.metrics)."""

import math
from dataclasses import dataclass

import numpy as np

from saros_drake.config import ConfigError, SarosConfig
from saros_drake.metrics import METRICS
from saros_drake.signals import LOG_SIGNALS, RENAMED_SIGNALS, SIGNALS

# Simulated times this close count as the same (a criterion's window end,
# the run's end): the HIL loop reaches the end as k * period.
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True)
class CriterionResult:
    """A criterion with what was measured."""

    name: str
    description: str
    signal: str
    metric: str
    comparison: str
    threshold: float
    measured: float
    passed: bool
    #: False when the run stopped before the criterion's window ended: then
    #: nothing is measured (NaN) and it does not pass, nor does it fail.
    evaluated: bool = True


def check_criteria_signals(config: SarosConfig) -> None:
    """Every criterion's signal and reference are logged signals and its
    components exist in them, before the run (not after it)."""
    for index, criterion in enumerate(config.scenario.criteria):
        where = f"scenario {config.scenario.name!r}: scenario.criteria[{index}]"
        for field_name in ("signal", "reference"):
            name = getattr(criterion, field_name)
            if name in RENAMED_SIGNALS:
                raise ConfigError(f"{where}.{field_name}: {name} is now {RENAMED_SIGNALS[name]}")
            if (name or field_name == "signal") and name not in LOG_SIGNALS:
                raise ConfigError(
                    f"{where}.{field_name} = {name!r} is not a logged signal (one of "
                    f"{', '.join(LOG_SIGNALS)})"
                )
            if not name:
                continue
            width = SIGNALS[name].size
            for position, component in enumerate(criterion.components):
                if not 0 <= component < width:
                    raise ConfigError(
                        f"{where}.components[{position}] = {component!r} is not a component of "
                        f"{field_name} {name!r} (it has {width}: 0..{width - 1})"
                    )


def evaluate_criterion(
    criterion, log: dict[str, np.ndarray], duration: float, *, sim_time: float | None = None
) -> CriterionResult:
    """Measures one criterion on a log (see :class:`saros_drake.config.Criterion`)
    of a run of ``duration`` (s) that reached ``sim_time`` (s; default: its
    end): a window that ends after ``sim_time`` is not evaluated."""
    if criterion.signal not in log:
        raise ConfigError(
            f"criterion {criterion.name!r}: unknown signal {criterion.signal!r} "
            f"(logged: {', '.join(sorted(log))})"
        )
    values = np.asarray(log[criterion.signal], dtype=float)
    reference = None
    if criterion.reference:
        if criterion.reference not in log:
            raise ConfigError(
                f"criterion {criterion.name!r}: unknown reference {criterion.reference!r}"
            )
        reference = np.asarray(log[criterion.reference], dtype=float).reshape(len(log["time"]), -1)
    values = values.reshape(len(log["time"]), -1)
    if criterion.components:
        values = values[:, criterion.components]
        if reference is not None:
            reference = reference[:, criterion.components]
    end = duration if criterion.end is None else criterion.end
    if sim_time is not None and end > sim_time + TIME_TOLERANCE:
        return CriterionResult(
            name=criterion.name,
            description=criterion.description,
            signal=criterion.signal,
            metric=criterion.metric,
            comparison=criterion.comparison,
            threshold=float(criterion.threshold),
            measured=math.nan,
            passed=False,
            evaluated=False,
        )
    time_s = log["time"]
    window = (time_s >= criterion.start - TIME_TOLERANCE) & (time_s <= end + TIME_TOLERANCE)
    metric = criterion.metric
    if not window.any():
        # Only a log that ends early, judged without ``sim_time``, has no
        # samples in a window validate_config accepted: nothing measured,
        # nothing passed.
        measured = math.nan
    elif metric == "overshoot":
        measured = METRICS[metric].measure(values[window], reference[window])
    elif metric in METRICS:
        x = values[window] if reference is None else values[window] - reference[window]
        measured = METRICS[metric].measure(x)
    else:  # validate_config rejects anything else
        raise ConfigError(f"criterion {criterion.name!r}: unknown metric {metric!r}")
    passed = (
        measured <= criterion.threshold
        if criterion.comparison == "<="
        else measured >= criterion.threshold
    )
    return CriterionResult(
        name=criterion.name,
        description=criterion.description,
        signal=criterion.signal,
        metric=metric,
        comparison=criterion.comparison,
        threshold=float(criterion.threshold),
        measured=measured,
        passed=bool(passed and np.isfinite(measured)),
    )
