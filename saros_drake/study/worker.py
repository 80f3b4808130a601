"""One run of a study, where it runs (a pool process or a Dask worker): the
case's config, its dispersions, the run, and its row of the results table.

A worker keeps the diagrams it built (a few, by config): runs that differ
only in what goes into the Context (mass properties, initial attitude and
rate) reuse one. A run of a reused diagram is the same, bit for bit, as one
of a new diagram (``scenarios.simulate`` starts each from a new context).
"""

import collections
import math
import threading
import time
import traceback

from saros_drake.config import ConfigError, apply_overrides, yaml_flow
from saros_drake.study import dispersions as dispersion_draws
from saros_drake.study.objectives import measure
from saros_drake.study.spec import StudySpec, config_value

#: Diagrams a worker keeps (the most recently used).
_CACHE_SIZE = 4
# Per thread: a Dask worker with several threads runs cases side by side,
# and a diagram's systems keep scratch data (the feed-forward model's).
_local = threading.local()

OK = "ok"
FAILED = "failed"


def run_overrides(spec: StudySpec, case: dict) -> tuple[tuple[str, ...], dict]:
    """A case's overrides of the base config (its design values and the
    dispersions of config fields, as ``--set`` texts) and the draws of all
    its dispersions."""
    draws = dispersion_draws.draw(spec, case["run_id"])
    overrides = spec.design_overrides(case["design"])
    for dispersion in spec.dispersions:
        if dispersion.kind == "field" and not dispersion.in_context:
            value = dispersion_draws.field_value(
                dispersion, config_value(spec.base, dispersion.target), draws[dispersion.label]
            )
            overrides.append(f"{dispersion.target}={yaml_flow(value)}")
    return tuple(overrides), draws


def run_config(spec: StudySpec, case: dict):
    """The SarosConfig of a case (see :func:`run_overrides`) and its draws."""
    overrides, draws = run_overrides(spec, case)
    return _built(spec, overrides, build=False)[0], draws


def _built(spec: StudySpec, overrides: tuple[str, ...], *, build: bool = True):
    """(config, diagram or None) of a case's overrides, kept per worker
    thread: the cases of one design point (a Monte Carlo's, whose draws go
    into the Context) share both, read and built once."""
    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = collections.OrderedDict()
    key = (spec.fingerprint, overrides)
    config, scenario = cache.get(key, (None, None))
    if config is None:
        if spec.fingerprint not in _base_configs:
            _base_configs.clear()
            _base_configs[spec.fingerprint] = spec.base_config()
        config = apply_overrides(_base_configs[spec.fingerprint], list(overrides), "study run")
    if build and scenario is None:
        from saros_drake.scenarios import build_scenario_diagram

        scenario = build_scenario_diagram(config)
    cache[key] = (config, scenario)
    cache.move_to_end(key)
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)
    return config, scenario


#: The base config of the spec a worker runs (by fingerprint), read once.
_base_configs: dict[str, object] = {}


def run_case(spec: StudySpec, case: dict) -> dict:
    """Runs one case and returns its row (see :func:`row_columns`). A run
    that fails (its config refused, the simulation raising) is a row too,
    with status "failed" and why; only a worker that dies returns nothing."""
    from saros_drake.scenarios import advance_batches, simulate

    start = time.perf_counter()
    row = {"run_id": case["run_id"], "seed": spec.seed, "status": OK, "error": ""}
    row.update(design_columns(spec, case["design"]))
    try:
        overrides, draws = run_overrides(spec, case)
        for dispersion in spec.dispersions:
            for column, value in zip(dispersion.columns(), draws[dispersion.label], strict=True):
                row[column] = float(value)
        config, scenario = _built(spec, overrides)
        prepare = dispersion_draws.context_preparation(spec, scenario.saros, draws, config)
        result = simulate(scenario, drive=advance_batches(None, None), prepare=prepare)
        for objective in spec.objectives:
            row[objective.name] = measure(objective, result)
        failed = []
        for criterion in result.criteria:
            row[f"criterion: {criterion.name}"] = float(criterion.measured)
            if not criterion.passed:
                failed.append(criterion.name)
        row["criteria_failed"] = len(failed)
        row["failed_criteria"] = "; ".join(failed)
        row["passed"] = bool(result.passed)
        if result.error:
            row["status"], row["error"] = FAILED, result.error
    except (ConfigError, RuntimeError, ValueError) as error:
        row["status"] = FAILED
        row["error"] = " ".join(str(error).split())[:500]
    except Exception as error:  # a bug of ours: say where, keep the study going
        row["status"] = FAILED
        where = traceback.extract_tb(error.__traceback__)[-1]
        row["error"] = f"{type(error).__name__}: {error} ({where.filename}:{where.lineno})"[:500]
    row["wall_time"] = time.perf_counter() - start
    return row


def design_columns(spec: StudySpec, design: dict) -> dict:
    """A case's design values as table cells: numbers and booleans as they
    are, anything else (a list) as its YAML flow text."""
    cells = {}
    for variable in spec.design:
        value = design[variable.path]
        if isinstance(value, bool | int | float):
            cells[variable.path] = value
        else:
            cells[variable.path] = yaml_flow(value)
    return cells


def row_columns(spec: StudySpec) -> list[str]:
    """The results table's columns, in order."""
    from saros_drake.scenarios import checked_config

    criteria = [c.name for c in checked_config(spec.base_config(), None).scenario.criteria]
    columns = ["run_id", "seed", "status", "error"]
    columns += [variable.path for variable in spec.design]
    for dispersion in spec.dispersions:
        columns += dispersion.columns()
    columns += [objective.name for objective in spec.objectives]
    columns += [f"criterion: {name}" for name in criteria]
    columns += ["criteria_failed", "failed_criteria", "passed", "attempts", "wall_time"]
    return columns


def failed_row(spec: StudySpec, case: dict, reason: str, attempts: int) -> dict:
    """The row of a case whose worker died on every attempt."""
    row = {"run_id": case["run_id"], "seed": spec.seed, "status": FAILED, "error": reason}
    row.update(design_columns(spec, case["design"]))
    row["attempts"] = attempts
    row["wall_time"] = math.nan
    return row
