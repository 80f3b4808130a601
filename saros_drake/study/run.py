"""A study from start to end: its folder, the cases of its mode, the engine
that runs them, the table they stream into, and what it says at the end.

A study folder belongs to one study (``study.json`` holds its fingerprint):
the same command run again continues it, skipping every run the table
holds. An ``optimize`` study keeps Optuna's state in its storage (SQLite
in the folder by default); it asks a whole generation at a time and tells
the results in trial order, so the search is the same on every engine.
"""

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

from saros_drake.config import ConfigError
from saros_drake.study.report import (
    PARETO_PNG,
    STUDY_MD,
    pareto_rows,
    write_pareto_png,
    write_study_md,
)
from saros_drake.study.spec import StudySpec
from saros_drake.study.store import RESULTS_CSV, RESULTS_PARQUET, ResultsTable, write_parquet
from saros_drake.study.worker import OK, row_columns

STUDY_JSON = "study.json"
OPTUNA_DB = "optuna.db"
_STUDY_FILES = (STUDY_JSON, RESULTS_CSV, RESULTS_PARQUET, PARETO_PNG, STUDY_MD, OPTUNA_DB)


@dataclasses.dataclass
class StudyResult:
    """What a study produced (its table's rows by run id, and its files)."""

    spec: StudySpec
    out_dir: Path
    rows: list[dict]
    pareto: list[dict]
    wall_time: float
    #: Runs made by this call (the others were in the table already).
    session_runs: int = 0
    #: "" when every planned run is in the table; else why it stopped.
    stopped: str = ""

    @property
    def runs_per_hour(self) -> float:
        """Of this call's runs, with every overhead."""
        return 3600.0 * self.session_runs / self.wall_time if self.wall_time > 0 else math.nan

    @property
    def failed(self) -> list[dict]:
        return [row for row in self.rows if row.get("status") != OK]


def prepare_study_dir(spec: StudySpec, out_dir: Path, *, force: bool = False) -> Path:
    """The study's folder: new, or one of the same study to continue (or,
    with ``force``, one whose study files are removed first).

    Raises:
        ConfigError: the folder is a file, not writable, or holds another
            study (without ``force``).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {out_dir}: is a file, not a folder")
    marker = out_dir / STUDY_JSON
    if marker.exists() and not force:
        try:
            held = json.loads(marker.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            held = {}
        if held.get("fingerprint") != spec.fingerprint:
            raise ConfigError(
                f"--out {out_dir}: holds another study ({held.get('name', '?')}, or this one "
                "changed): use another --out, or --force to start it again"
            )
    elif out_dir.exists() and any(out_dir.iterdir()) and not force and not marker.exists():
        raise ConfigError(f"--out {out_dir}: exists and is not a study folder (use another --out)")
    if force:
        for name in _STUDY_FILES:
            (out_dir / name).unlink(missing_ok=True)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".saros-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise ConfigError(f"--out {out_dir}: cannot write there ({error.strerror})") from None
    if not marker.exists():
        marker.write_text(
            json.dumps(
                {"name": spec.name, "fingerprint": spec.fingerprint, "spec": _spec_data(spec)},
                indent=1,
                default=repr,
            ),
            encoding="utf-8",
        )
    return out_dir


def _spec_data(spec: StudySpec) -> dict:
    return dataclasses.asdict(spec)


def grid_cases(spec: StudySpec) -> list[dict]:
    """grid / monte_carlo: run ``point * runs + k`` is the k-th run at the
    point-th design point."""
    return [
        {"run_id": index * spec.runs + k, "design": point}
        for index, point in enumerate(spec.grid_points())
        for k in range(spec.runs)
    ]


class _Progress:
    """runs done, failures, ETA: a bar on a terminal, a line every 10 % of
    the runs (and at the end) otherwise."""

    def __init__(self, total: int, done: int, enabled: bool, stream=sys.stderr):
        self.total, self.done, self.failed = total, done, 0
        self.enabled = enabled
        self.stream = stream
        self.start = time.perf_counter()
        self.started_with = done
        self._bar = None
        self._next_line = done
        if enabled and stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, unit="run", file=stream, dynamic_ncols=True)

    def update(self, row: dict) -> None:
        self.done += 1
        self.failed += row.get("status") != OK
        if self._bar is not None:
            self._bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self._bar.update(1)
        elif self.enabled and (self.done >= self._next_line or self.done == self.total):
            self._next_line = self.done + max(1, self.total // 10)
            elapsed = time.perf_counter() - self.start
            made = self.done - self.started_with
            eta = elapsed / made * (self.total - self.done) if made else math.nan
            print(
                f"  {self.done}/{self.total} runs, {self.failed} failed, ETA {eta:.0f} s",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def run_study(
    spec: StudySpec,
    out_dir: Path,
    engine,
    *,
    force: bool = False,
    stop: Callable[[], str] | None = None,
    progress: bool = True,
) -> StudyResult:
    """Runs (or continues) a study into ``out_dir`` on ``engine`` (a
    LocalPool or DaskCluster) and writes its table, Parquet copy, Pareto
    figure and summary. ``stop()`` returning a reason ends it after the
    runs in flight (Ctrl-C); run again, it continues.
    """
    stop = stop or (lambda: "")
    out_dir = prepare_study_dir(spec, out_dir, force=force)
    columns = row_columns(spec)
    table = ResultsTable(out_dir, columns)
    try:
        done = table.open()
    except ValueError as error:
        raise ConfigError(f"--out {out_dir}: {error}") from None
    meter = _Progress(spec.total_runs, len(done), progress)
    engine_name = engine.describe()
    start = time.perf_counter()

    def on_row(row: dict) -> None:
        table.append(row)
        meter.update(row)

    try:
        if spec.mode == "optimize":
            from saros_drake.study.optimize import run_optimization

            run_optimization(spec, out_dir, engine, table, on_row, stop)
        else:
            cases = [case for case in grid_cases(spec) if case["run_id"] not in done]
            engine.run(spec, cases, on_row, lambda: bool(stop()))
    finally:
        meter.close()
        table.close()
        engine.close()
    wall_time = time.perf_counter() - start
    rows = table.sorted_rows()
    reason = stop()
    stopped = ""
    if len(rows) < spec.total_runs:
        stopped = f"INTERRUPTED ({reason})" if reason else "INCOMPLETE"
    write_parquet(rows, columns, out_dir / RESULTS_PARQUET)
    write_pareto_png(spec, rows, out_dir / PARETO_PNG)
    write_study_md(
        spec,
        rows,
        out_dir / STUDY_MD,
        engine=engine_name,
        wall_time=wall_time,
        session_runs=meter.done - meter.started_with,
        stopped=stopped,
    )
    return StudyResult(
        spec=spec,
        out_dir=out_dir,
        rows=rows,
        pareto=pareto_rows(spec, rows),
        wall_time=wall_time,
        session_runs=meter.done - meter.started_with,
        stopped=stopped,
    )


def study_case(spec: StudySpec, run_id: int, out_dir: Path | None = None) -> dict:
    """Run ``run_id``'s case: its design point (grid, monte_carlo), or the
    trial's design as the study folder's table holds it (optimize).

    Raises:
        ConfigError: naming the run id when the study has no such run.
    """
    if spec.mode != "optimize":
        cases = grid_cases(spec)
        if not 0 <= run_id < len(cases):
            raise ConfigError(f"--rerun {run_id}: the study has runs 0..{len(cases) - 1}")
        return cases[run_id]
    from saros_drake.study.optimize import design_from_params

    table = ResultsTable(Path(out_dir), row_columns(spec)) if out_dir is not None else None
    if table is None or not table.path.exists():
        raise ConfigError(f"--rerun {run_id}: an optimize study's trials are in its folder's table")
    try:
        rows = table.open()
    except ValueError as error:
        raise ConfigError(f"--rerun {run_id}: {error}") from None
    finally:
        table.close()
    if run_id not in rows:
        raise ConfigError(f"--rerun {run_id}: no such trial in {table.path}")
    params = {variable.path: rows[run_id][variable.path] for variable in spec.design}
    return {"run_id": run_id, "design": design_from_params(spec, params)}


def run_once(spec: StudySpec, case: dict, *, meshcat=None, stop=None):
    """One run of the study, here, as a worker runs it (its design values
    and dispersions), with the whole ScenarioResult: to look at a run
    closely, draw it in Meshcat, or write every file of ``saros run``.

    Without ``meshcat`` it is the run the study measured, bit for bit. With
    it, the visualizer's publish events (every
    ``visualization.publish_period``, 1/32 s by default) end integrator
    steps where the study's run had none: the same run within the
    integrator's accuracy (measured: 1.8e-7 rad of a cooperative Test 6's
    1.1e-5 rad peak attitude error, 1e-5 of its actuator energy), not the
    same bits."""
    from saros_drake.scenarios import advance_batches, build_scenario_diagram, simulate
    from saros_drake.study.dispersions import context_preparation
    from saros_drake.study.worker import run_config

    config, draws = run_config(spec, case)
    scenario = build_scenario_diagram(config, meshcat)
    prepare = context_preparation(spec, scenario.saros, draws, config)
    return simulate(
        scenario, drive=advance_batches(None, stop), prepare=prepare, meshcat=meshcat, stop=stop
    )
