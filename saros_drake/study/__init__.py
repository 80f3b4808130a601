"""Design studies: sweeps, Monte Carlo and multi-objective search over
SAROS runs, on a local process pool or a Dask cluster (``saros study``).

    from saros_drake.study import LocalPool, load_study, run_study
    result = run_study(load_study("my_study.yaml"), "runs/my_study", LocalPool(2))

The modules, one job each: ``spec`` (the study file), ``dispersions`` (the
seeded draws and what they do to the plant), ``objectives`` (numbers from a
run's log), ``worker`` (one run, its row), ``engines`` (where runs run),
``store`` (the table on disk), ``optimize`` (NSGA-II), ``report`` (Pareto
set, pareto.png, study.md), ``run`` (a study from start to end).
"""

from pathlib import Path

from saros_drake.study.engines import DaskCluster, LocalPool
from saros_drake.study.run import StudyResult, run_once, run_study, study_case
from saros_drake.study.spec import StudySpec, load_study, study_from_data

#: The example ``saros show-study`` prints.
EXAMPLE_STUDY = Path(__file__).resolve().parent / "example.yaml"

__all__ = [
    "EXAMPLE_STUDY",
    "DaskCluster",
    "LocalPool",
    "StudyResult",
    "StudySpec",
    "load_study",
    "run_once",
    "run_study",
    "study_case",
    "study_from_data",
]
