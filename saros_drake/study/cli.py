"""``saros study``, ``saros show-study`` and ``saros bench study``: their
options and what they print (saros_drake.cli registers them)."""

import signal
import sys
from pathlib import Path

from saros_drake import cli_args
from saros_drake.run_dirs import RUNS_ROOT

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def add_parsers(commands, force_help: str) -> None:
    """Adds ``study`` and ``show-study`` to the ``saros`` subcommands."""
    study = commands.add_parser(
        "study",
        help="a design study: a grid, a Monte Carlo or a multi-objective search of runs",
        description=(
            "Runs every run of STUDY.yaml (saros show-study prints an example; "
            "docs/studies.md says every key) on a local process pool or a Dask cluster, "
            "streaming results.csv as runs finish; then results.parquet, pareto.png and "
            "study.md. Run the same command again to continue a study that was stopped "
            "or killed: no run is lost or repeated."
        ),
    )
    study.add_argument("study", help="the study file (YAML)")
    study.add_argument(
        "--out", metavar="DIR", help="the study's folder (default: runs/<study name>)"
    )
    engines = study.add_mutually_exclusive_group()
    engines.add_argument(
        "--workers",
        type=cli_args.whole_number(1, 1024),
        metavar="N",
        help="worker processes on this machine (default: the number of cores)",
    )
    engines.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on a Dask cluster instead (a running dask scheduler's address)",
    )
    study.add_argument("--force", action="store_true", help=force_help)
    study.add_argument(
        "--rerun",
        type=cli_args.whole_number(0),
        metavar="ID",
        help="run one run of the study again, here, with every output of saros run "
        "(figures, protocol, log) into DIR/run-ID",
    )
    study.add_argument(
        "--no-progress", action="store_true", help="no progress bar or progress lines"
    )
    study.set_defaults(handler=study_command)

    show = commands.add_parser(
        "show-study",
        help="print an example study file to copy and edit",
        description="Prints a small Monte Carlo study of Test 6 (32 runs, under a minute "
        "on two cores): saros show-study > my_study.yaml; saros study my_study.yaml",
    )
    show.set_defaults(handler=show_study_command)


def show_study_command(args) -> int:
    from saros_drake.study import EXAMPLE_STUDY

    sys.stdout.write(EXAMPLE_STUDY.read_text(encoding="utf-8"))
    return EXIT_OK


class _Stop:
    """SIGINT / SIGTERM: the study stops after the runs in flight."""

    def __init__(self):
        self.signum = None
        self._previous = {}

    def __enter__(self):
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._record)
        return self

    def __exit__(self, *exc_info):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _record(self, signum, frame):
        if self.signum is None:
            print(
                f"\nsaros study: {signal.Signals(signum).name}: stopping after the runs in "
                "flight (again to stop at once)",
                file=sys.stderr,
                flush=True,
            )
            self.signum = signum
        else:
            raise KeyboardInterrupt

    def reason(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else ""


def _error(message: str) -> int:
    print(f"saros study: error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_BAD_INPUT


def study_command(args) -> int:
    try:
        from saros_drake.study import DaskCluster, LocalPool, load_study, run_study
    except ImportError as error:
        return _error(
            f"a study needs Dask, Optuna and pyarrow ({error.name} is missing): "
            "pip install 'saros-drake[study]'"
        )
    from saros_drake.config import ConfigError

    try:
        spec = load_study(args.study)
    except ConfigError as error:
        return _error(error)
    out_dir = Path(args.out) if args.out else RUNS_ROOT / spec.name
    if args.rerun is not None:
        return _rerun(spec, out_dir, args)
    try:
        engine = DaskCluster(args.scheduler) if args.scheduler else LocalPool(args.workers)
    except ConfigError as error:
        return _error(error)
    print(
        f"study {spec.name}: {spec.mode}, {spec.total_runs} runs of {spec.scenario} "
        f"on {engine.describe()}; results in {out_dir}/",
        flush=True,
    )
    with _Stop() as stop:
        try:
            result = run_study(
                spec,
                out_dir,
                engine,
                force=args.force,
                stop=stop.reason,
                progress=not args.no_progress,
            )
        except ConfigError as error:
            return _error(error)
        except KeyboardInterrupt:
            print("saros study: stopped at once; run the same command to continue", file=sys.stderr)
            return 128 + signal.SIGINT
        finally:
            if hasattr(engine, "close"):
                engine.close()
    rows, failed = result.rows, result.failed
    print(
        f"{len(rows)} of {spec.total_runs} runs in the table ({result.session_runs} now, in "
        f"{result.wall_time:.1f} s: {result.runs_per_hour:.0f} runs per hour), "
        f"{len(failed)} failed, {len(result.pareto)} Pareto-optimal"
    )
    for name in ("results.csv", "results.parquet", "pareto.png", "study.md"):
        print(f"  {out_dir / name}")
    if result.stopped:
        print(f"{result.stopped}: run the same command again to continue")
        return 128 + (stop.signum or signal.SIGINT)
    return EXIT_OK


def _rerun(spec, out_dir: Path, args) -> int:
    """One run of the study, with every output of ``saros run``."""
    from saros_drake.config import ConfigError
    from saros_drake.outputs.run_files import RunDirError, create_run_dir, write_run_files
    from saros_drake.study.run import run_once, study_case
    from saros_drake.study.worker import run_config

    try:
        case = study_case(spec, args.rerun, out_dir)
        config, _ = run_config(spec, case)
        run_dir = create_run_dir(
            out_dir / f"run-{args.rerun}", config.scenario.name, force=args.force
        )
    except (ConfigError, RunDirError) as error:
        return _error(error)
    print(f"run {args.rerun} of study {spec.name}: {config.scenario.description}", flush=True)
    with _Stop() as stop:
        result = run_once(spec, case, stop=stop.reason)
        files = write_run_files(result, run_dir)
    verdict = result.stopped or ("PASS" if result.passed else "FAIL")
    print(f"{verdict}: outputs in {run_dir}/ (protocol: {files['protocol']})")
    if result.stopped:
        return 128 + (stop.signum or signal.SIGINT)
    return EXIT_OK if result.passed else 1
