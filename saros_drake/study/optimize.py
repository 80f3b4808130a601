"""``mode: optimize``: a multi-objective search with Optuna's NSGA-II.

The study asks a whole generation (``population`` trials) at a time, runs it
on the engine, and tells the results in trial order: the search depends on
the seed alone, not on which worker finished first. A run that fails every
criterion is told with its objectives and the number of failed criteria as
NSGA-II's constraint (feasible when 0); a run that fails to finish is told
as failed. Trial number = run id.
"""

from collections.abc import Callable
from pathlib import Path

from saros_drake.config import yaml_flow
from saros_drake.study.spec import StudySpec
from saros_drake.study.store import ResultsTable, finite
from saros_drake.study.worker import OK

#: The trial's constraint (feasible when <= 0): its failed criteria.
_CONSTRAINT = "criteria_failed"


def _scalar_choices(values: tuple) -> bool:
    return all(isinstance(v, bool | int | float | str) for v in values)


def suggest(trial, spec: StudySpec) -> dict:
    """The trial's design values, drawn by the sampler."""
    design = {}
    for variable in spec.design:
        if variable.values:
            if _scalar_choices(variable.values):
                design[variable.path] = trial.suggest_categorical(
                    variable.path, list(variable.values)
                )
            else:  # lists: Optuna's choices are scalars; choose an index
                index = trial.suggest_categorical(
                    variable.path, [yaml_flow(v) for v in variable.values]
                )
                design[variable.path] = variable.values[
                    [yaml_flow(v) for v in variable.values].index(index)
                ]
        elif variable.integer:
            design[variable.path] = trial.suggest_int(
                variable.path, int(variable.low), int(variable.high), log=variable.log
            )
        else:
            design[variable.path] = trial.suggest_float(
                variable.path, variable.low, variable.high, log=variable.log
            )
    return design


def design_from_params(spec: StudySpec, params: dict) -> dict:
    """What :func:`suggest` made of a stored trial's ``params``."""
    design = {}
    for variable in spec.design:
        value = params[variable.path]
        if variable.values and not _scalar_choices(variable.values):
            value = variable.values[[yaml_flow(v) for v in variable.values].index(value)]
        design[variable.path] = value
    return design


def base_params(spec: StudySpec) -> dict | None:
    """The base config's design as the sampler's parameters, or None when
    the design space does not hold it (then the search starts without it)."""
    from saros_drake.study.spec import config_value

    params = {}
    for variable in spec.design:
        current = config_value(spec.base, variable.path)
        if variable.relative:
            value = 1.0
        elif isinstance(current, list):
            if len(set(current)) != 1:
                return None  # the components differ: no one number says it
            value = current[0]
        else:
            value = current
        if variable.values:
            choices = list(variable.values) if _scalar_choices(variable.values) else None
            if choices is None:
                texts = [yaml_flow(v) for v in variable.values]
                if yaml_flow(current) not in texts:
                    return None
                params[variable.path] = yaml_flow(current)
                continue
            if value not in choices or type(value) is not type(choices[choices.index(value)]):
                return None
            params[variable.path] = value
        elif variable.low <= value <= variable.high:
            params[variable.path] = int(value) if variable.integer else float(value)
        else:
            return None
    return params


def _open_study(spec: StudySpec, out_dir: Path):
    import optuna

    from saros_drake.study.run import OPTUNA_DB

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = spec.storage or f"sqlite:///{(Path(out_dir) / OPTUNA_DB).resolve()}"
    sampler = optuna.samplers.NSGAIISampler(population_size=spec.population, seed=spec.seed)
    return optuna.create_study(
        study_name=f"{spec.name}-{spec.fingerprint}",
        storage=storage,
        sampler=sampler,
        directions=["minimize"] * len(spec.objectives),
        load_if_exists=True,
    )


def _tell(study, spec: StudySpec, trial, row: dict) -> None:
    from optuna.trial import TrialState

    values = [row.get(objective.name) for objective in spec.objectives]
    if row.get("status") == OK and all(finite(value) for value in values):
        trial.set_constraint(_CONSTRAINT, float(row.get("criteria_failed") or 0))
        study.tell(trial, [float(value) for value in values])
    else:
        study.tell(trial, state=TrialState.FAIL)


def run_optimization(
    spec: StudySpec,
    out_dir: Path,
    engine,
    table: ResultsTable,
    on_row: Callable[[dict], None],
    stop: Callable[[], str],
) -> None:
    """Runs (or continues) the search until ``spec.trials`` trials are in
    the table or ``stop()`` says so."""
    import optuna
    from optuna.trial import TrialState

    study = _open_study(spec, out_dir)
    if not study.get_trials(deepcopy=False):
        base = base_params(spec)
        if base is not None:  # trial 0: the base design, to beat
            study.enqueue_trial(base)
    # Continuing: a trial asked but not told when the study was killed is
    # told from its row if that was written, else run again.
    rerun = []
    for frozen in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        trial = optuna.trial.Trial(study, frozen._trial_id)
        if frozen.number in table.rows:
            _tell(study, spec, trial, table.rows[frozen.number])
        else:
            rerun.append((trial, design_from_params(spec, frozen.params)))
    batches = [rerun] if rerun else []
    while True:
        if not batches:
            asked = len(study.get_trials(deepcopy=False))
            remaining = spec.trials - asked
            if remaining <= 0 or stop():
                break
            batch = []
            for _ in range(min(spec.population, remaining)):
                trial = study.ask()
                batch.append((trial, suggest(trial, spec)))
            batches.append(batch)
        batch = batches.pop(0)
        cases = [{"run_id": trial.number, "design": design} for trial, design in batch]
        engine.run(spec, cases, on_row, lambda: bool(stop()))
        for trial, _ in sorted(batch, key=lambda item: item[0].number):
            row = table.rows.get(trial.number)
            if row is not None:
                _tell(study, spec, trial, row)
        if stop():
            break
