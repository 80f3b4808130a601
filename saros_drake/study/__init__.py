"""Design studies: sweeps, Monte Carlo and multi-objective search over
SAROS runs, on a local process pool or a Dask cluster (``saros study``).

    from saros_drake.study import LocalPool, load_study, run_study
    result = run_study(load_study("my_study.yaml"), "runs/my_study", LocalPool(2))

The modules, one job each: ``spec`` (the study file), ``dispersions`` (the
seeded draws and what they do to the plant), ``objectives`` (numbers from a
run's log), ``worker`` (one run, its row), ``engines`` (where runs run),
``store`` (the table on disk), ``optimize`` (NSGA-II), ``report`` (Pareto
set, pareto.png, study.md), ``run`` (a study from start to end), ``cli``
(the commands), ``bench`` (``saros bench study``).

The names below are imported when first used: ``saros`` builds its command
line from ``study.cli`` without importing Drake.
"""

import importlib
from pathlib import Path

#: The example ``saros show-study`` prints.
EXAMPLE_STUDY = Path(__file__).resolve().parent / "example.yaml"

_WHERE = {
    "DaskCluster": "engines",
    "LocalPool": "engines",
    "StudyResult": "run",
    "run_once": "run",
    "run_study": "run",
    "study_case": "run",
    "StudySpec": "spec",
    "load_study": "spec",
    "study_from_data": "spec",
}

__all__ = ["EXAMPLE_STUDY", *_WHERE]


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"saros_drake.study.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'saros_drake.study' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
