"""The ``saros`` command line: argument parsing and exit codes, nothing else.

Exit codes (:data:`EXIT_CODES`): 0 every criterion passed; 1 a criterion
failed or the simulation stopped on an error; 2 bad input (unknown
scenario, bad file, bad option, an ``--out`` that cannot take the run),
with a one-line message naming what is wrong, before anything runs; 3 the
run was aborted by its own policy (``saros hil``'s deadline misses); 130
and 143: stopped by SIGINT and SIGTERM (128 + the signal's number, as a
shell reports it), the run's files written up to where it stopped.
"""

import argparse
import contextlib
import functools
import os
import select
import signal
import sys
from pathlib import Path

from saros_drake import cli_args, cli_hil
from saros_drake.cli_common import (
    EXIT_ABORTED,
    EXIT_BAD_INPUT,
    EXIT_CODES,
    EXIT_OK,
    EXIT_SIGNAL_BASE,
    FORCE_HELP,
    SET_HELP,
    Interruption,
    ProgressBar,
    exit_code_of,
    print_judgement,
    run_dir,
    stopped_by_signals,
    verdict,
)
from saros_drake.run_dirs import RUNS_ROOT

DEFAULT_SCENARIO = "simulation5"


#: argparse with one-line errors naming the option and the value, exit code 2.
_Parser = cli_args.Parser


#: The slowest pacing --realtime-rate takes (0 aside): slower, a 320 s scenario
#: would take more than 3 days of wall time.
MIN_REALTIME_RATE = 1e-3
#: saros run --meshcat's pacing unless --realtime-rate is given: a run
#: drawn as fast as possible is over before a browser has connected.
MESHCAT_REALTIME_RATE = 1.0


def _realtime_rate(text: str) -> float:
    value = cli_args.number(0.0)(text)
    if 0.0 < value < MIN_REALTIME_RATE:
        raise argparse.ArgumentTypeError(
            f"must be 0 (as fast as possible) or at least {MIN_REALTIME_RATE:g}, "
            f"got {cli_args.shown(text)}"
        )
    return value


def _figure_formats(text: str) -> tuple[str, ...]:
    from saros_drake.outputs.figures import checked_formats

    try:
        return checked_formats([name.strip() for name in text.split(",")])
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _figure_dpi(text: str) -> float:
    from saros_drake.outputs.figures import checked_dpi

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a number of dots per inch, got {text!r}"
        ) from None
    try:
        return checked_dpi(value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _add_run(commands) -> None:
    run = commands.add_parser(
        "run",
        help="run a scenario and write its log, figures, replay and test protocol",
        description=(
            "Run a scenario (a shipped name from 'saros list' or a YAML file) and write "
            "log.csv, log.npz, the chapter-3 figures (PNG), replay.html and protocol.md "
            "into its output directory."
        ),
        epilog=EXIT_CODES,
    )
    run.add_argument(
        "scenario",
        nargs="?",
        type=cli_args.name_or_path,
        default=DEFAULT_SCENARIO,
        help=f"shipped scenario name or path to a scenario YAML (default: {DEFAULT_SCENARIO})",
    )
    run.add_argument(
        "--out",
        type=cli_args.out_dir,
        metavar="DIR",
        help="output directory, a new one (default: runs/<scenario>-<timestamp>/)",
    )
    run.add_argument("--force", action="store_true", help=FORCE_HELP)
    run.add_argument(
        "--meshcat",
        action="store_true",
        help="show the run live in one Meshcat server (localhost), paced at real time "
        "unless --realtime-rate says otherwise; the server then shows the replay and, "
        "when stdin is a terminal, stays up until Enter",
    )
    run.add_argument(
        "--realtime-rate",
        type=_realtime_rate,
        default=None,
        metavar="R",
        help="pace the simulation at R times wall time (default 0: as fast as possible; "
        f"{MESHCAT_REALTIME_RATE:g} with --meshcat)",
    )
    run.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    run.add_argument(
        "--duration",
        type=cli_args.duration,
        metavar="S",
        help="end after S simulated seconds (events and criteria beyond are dropped)",
    )
    run.add_argument(
        "--set",
        action="append",
        dest="overrides",
        metavar="PATH=VALUE",
        help=SET_HELP,
    )
    run.add_argument(
        "--format",
        type=_figure_formats,
        # A tuple, not "png": argparse would pass a text default through the
        # type, importing matplotlib for every command line.
        default=("png",),
        metavar="FORMATS",
        help="the figures' file formats, comma-separated, of png, svg, pdf (default: png)",
    )
    run.add_argument(
        "--dpi",
        type=_figure_dpi,
        metavar="N",
        help="resolution of the PNG figures in dots per inch, 30 to 600 (default 150)",
    )
    run.set_defaults(handler=_run)


@stopped_by_signals
def _run(args, interruption: Interruption) -> int:
    from saros_drake.config import ConfigError, apply_overrides
    from saros_drake.outputs.run_files import write_run_files
    from saros_drake.scenarios import checked_config, resolve_scenario, run_scenario

    try:
        config = resolve_scenario(args.scenario)
        if args.overrides:
            config = apply_overrides(config, args.overrides)
        # Everything run_scenario checks, before "running" is printed.
        config = checked_config(config, args.duration)
    except ConfigError as error:
        print(f"saros run: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    meshcat = None
    realtime_rate = args.realtime_rate
    if args.meshcat:
        from saros_drake.visualization import start_meshcat

        # The run's one server: it draws the run live, then holds the replay.
        meshcat = start_meshcat()
        if realtime_rate is None:
            realtime_rate = MESHCAT_REALTIME_RATE
        pace = f"paced at {realtime_rate:g}x real time" if realtime_rate else "not paced"
        print(f"Meshcat: {meshcat.web_url()} ({pace})", flush=True)
    if realtime_rate is None:
        realtime_rate = 0.0
    if interruption.signum is not None:
        print(
            f"saros run: {interruption.reason()} before the run started: nothing written",
            file=sys.stderr,
        )
        return interruption.exit_code
    # From here on a folder exists, and whatever stops the run, it gets a
    # consistent set of files.
    out_dir = run_dir(args, config.scenario.name)
    if out_dir is None:
        return EXIT_BAD_INPUT

    print(f"running {config.scenario.name}: {config.scenario.description}", flush=True)
    progress = ProgressBar()
    try:
        result = run_scenario(
            config,
            realtime_rate=realtime_rate,
            meshcat=meshcat,
            progress=progress,
            stop=interruption.reason,
        )
        progress.close()
        figure_options = {"formats": args.format}
        if args.dpi is not None:
            figure_options["dpi"] = args.dpi
        files = write_run_files(
            result,
            out_dir,
            replay=not args.no_replay,
            figure_options=figure_options,
            meshcat=meshcat,
        )
    except KeyboardInterrupt:
        with contextlib.suppress(OSError):
            out_dir.rmdir()  # only if nothing was written: no empty folder left behind
        raise

    print(
        f"simulated {result.sim_time:g} s in {result.wall_time:.2f} s "
        f"({result.realtime_factor:.4g}x real time)"
    )
    print_judgement(result)
    print(f"{verdict(result)}: outputs in {out_dir}/")
    print(f"  protocol: {files['protocol']}")
    print(f"  log:      {files['log']} (and log.npz)")
    if "replay" in files:
        print(f"  replay:   {files['replay']} (open in a browser, no server needed)")
    figures = sorted(path.name for path in files.values() if path.suffix[1:] in args.format)
    print(f"  figures:  {', '.join(figures)}")
    if meshcat is not None:
        _keep_meshcat(meshcat, files.get("replay"), interruption)
    if interruption.signum is not None and not result.stopped:
        print(f"{interruption.reason()} came after the simulation's end: the run is complete")
    return exit_code_of(result, interruption)


def _keep_meshcat(meshcat, replay: Path | None, interruption: Interruption) -> None:
    """After ``saros run --meshcat``: the server stays up until Enter (or a
    signal) when stdin is a terminal; otherwise one line says where the
    recording is, and the server closes with the command."""
    if replay is None:
        # --no-replay: the run's own recording (the live drawing) instead.
        meshcat.PublishRecording()
        kept = "the run's recording (Animations panel)"
    else:
        kept = f"the replay (the same as {replay.name})"
    if interruption.signum is not None:
        return  # stopped by a signal: no waiting
    if not (sys.stdin is not None and sys.stdin.isatty()):
        where = f"in {replay}" if replay is not None else "not kept (--no-replay)"
        print(f"Meshcat closes with saros run (stdin is not a terminal): the recording is {where}")
        return
    print(f"Meshcat: {meshcat.web_url()} shows {kept}; press Enter to close it", flush=True)
    # select with a timeout rather than input(): a signal's handler only
    # records it (Interruption), so the wait polls for one.
    while interruption.signum is None:
        readable, _, _ = select.select([sys.stdin], [], [], 0.25)
        if readable:
            sys.stdin.readline()
            return


def _until_the_reader_stops(handler):
    """A command that only prints, ended quietly with exit 0 when its reader
    stops early (``saros list | head -1``), as git's commands end, instead of
    a BrokenPipeError traceback."""

    @functools.wraps(handler)
    def command(args) -> int:
        try:
            code = handler(args)
            sys.stdout.flush()  # a closed pipe is found here, not at exit
        except BrokenPipeError:
            # Python flushes stdout once more at exit: that flush goes to
            # /dev/null instead of failing on the closed pipe.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return EXIT_OK
        return code

    return command


def _add_list(commands) -> None:
    listing = commands.add_parser("list", help="list the shipped scenarios")
    listing.set_defaults(handler=_list)


@_until_the_reader_stops
def _list(args) -> int:
    from saros_drake.scenarios import list_scenarios, resolve_scenario

    for name in list_scenarios():
        scenario = resolve_scenario(name).scenario
        print(f"{name:<12} {scenario.duration:6g} s  {scenario.description}")
    return EXIT_OK


def _add_show(commands) -> None:
    show = commands.add_parser(
        "show",
        help="print a scenario as a YAML file to edit, every field with its unit",
        description=(
            "Print a scenario (a shipped name or a YAML file) with every field of its "
            "configuration, each with its meaning and unit as a comment. Saved to a file, it "
            "runs as it is: saros show test6 > my.yaml; saros run my.yaml. Every key: "
            "docs/scenario-schema.md."
        ),
    )
    show.add_argument(
        "scenario",
        type=cli_args.name_or_path,
        help="shipped scenario name or path to a scenario YAML",
    )
    show.set_defaults(handler=_show)


@_until_the_reader_stops
def _show(args) -> int:
    from saros_drake.config import ConfigError
    from saros_drake.scenarios import resolve_scenario
    from saros_drake.schema import scenario_template

    try:
        config = resolve_scenario(args.scenario)
    except ConfigError as error:
        print(f"saros show: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    sys.stdout.write(scenario_template(config, args.scenario))
    return EXIT_OK


def _add_model(commands) -> None:
    model = commands.add_parser(
        "model", help="print the chaser's mass properties and draw it at theta = 0"
    )
    model.add_argument(
        "--out",
        type=cli_args.out_dir,
        default=str(RUNS_ROOT),
        metavar="DIR",
        help="directory for chaser.png",
    )
    model.set_defaults(handler=_model)


def _model(args) -> int:
    from saros_drake.outputs.model_picture import chaser_summary, draw_chaser, format_summary

    try:
        path = draw_chaser(Path(args.out) / "chaser.png")
    except OSError as error:
        print(
            f"saros model: error: --out {args.out!r}: cannot write chaser.png there "
            f"({error.strerror or error})",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    print(format_summary(chaser_summary()))
    print(f"picture of the chaser at theta = 0: {path}")
    return EXIT_OK


#: Most runs per scenario of saros bench (each one a whole scenario).
MAX_REPEATS = 1000


def _add_bench(commands) -> None:
    bench = commands.add_parser(
        "bench", help="simulated seconds per wall second of each scenario, and where time goes"
    )
    bench.add_argument(
        "scenarios",
        nargs="*",
        type=cli_args.name_or_path,
        help="scenario names (default: all shipped), or 'hil' for the real-time benchmark",
    )
    bench.add_argument(
        "--duration",
        type=cli_args.duration,
        default=60.0,
        metavar="S",
        help="length of each 'bench hil' run (default 60 s)",
    )
    bench.add_argument(
        "--repeats",
        # At most MAX_REPEATS here; >= 1 is bench_scenarios' own check.
        type=cli_args.whole_number(None, MAX_REPEATS),
        default=3,
        metavar="N",
        help=f"runs per scenario, at most {MAX_REPEATS}; the speed is that of the fastest "
        "(default 3)",
    )
    bench.add_argument(
        "--no-profile", action="store_true", help="skip the per-system time breakdown"
    )
    bench.add_argument(
        "--yardstick",
        action="store_true",
        help="also run each scenario as a plain loop without a Drake diagram (pinocchio's "
        "ABA, scipy's RK23 at 1e-6, the same controllers) and as the diagram logging only "
        "the plant's state, as the loop does, interleaved with the diagram's runs; needs "
        "the 'yardstick' extra",
    )
    bench.add_argument(
        "--prediction",
        action="store_true",
        help="with 'hil': the target predictor's acceptance, two runs of 21 s against "
        "saros epos-mock --latency 0.02 with the target moving at 1 cm/s for 20 s, "
        "with and without hil.target_prediction, and their tracking errors",
    )
    bench.add_argument(
        "--soak",
        type=cli_args.duration,
        default=None,
        metavar="S",
        help="with 'hil': one saros hil run of Test 6 lasting S s (e.g. 600) against saros "
        "epos-mock with stress-ng --cpu 1 running; exit 3 if it aborted",
    )
    bench.add_argument(
        "--runs",
        type=cli_args.whole_number(4, 1_000_000),
        default=2000,
        metavar="N",
        help="with 'study': the Monte Carlo's runs (default 2000, as its target says)",
    )
    bench.set_defaults(handler=_bench)


def _bench(args) -> int:
    from saros_drake.bench import bench_scenarios
    from saros_drake.config import ConfigError

    if args.prediction and args.scenarios != ["hil"]:
        print(
            "saros bench: error: --prediction: only with 'saros bench hil', got scenarios "
            f"{cli_args.shown(' '.join(args.scenarios))}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    if args.yardstick and args.scenarios in (["hil"], ["study"]):
        print(
            f"saros bench: error: --yardstick: only with scenarios, got {args.scenarios[0]!r}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    if args.scenarios == ["hil"] and args.prediction:
        from saros_drake.hil.prediction import bench_prediction

        bench_prediction()
        return EXIT_OK
    if args.scenarios == ["study"]:
        from saros_drake.study.bench import bench_study

        return bench_study(args.runs)
    if args.soak is not None and args.scenarios != ["hil"]:
        print(
            "saros bench: error: --soak: only with 'saros bench hil', got scenarios "
            f"{' '.join(args.scenarios)!r}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    if args.scenarios == ["hil"] and args.soak is not None:
        from saros_drake.bench import soak_hil

        return EXIT_ABORTED if soak_hil(args.soak)["aborted"] else EXIT_OK
    if args.scenarios == ["hil"]:
        from saros_drake.bench import bench_hil

        bench_hil(args.duration)
        return EXIT_OK
    try:
        bench_scenarios(
            args.scenarios or None,
            profile=not args.no_profile,
            repeats=args.repeats,
            yardstick=args.yardstick,
        )
    except (ConfigError, ValueError) as error:
        print(f"saros bench: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _add_epos_mock(commands) -> None:
    # Listed here for 'saros --help'; its arguments are the emulator's own
    # parser's (main hands them over before this parser sees them).
    commands.add_parser(
        "epos-mock", help="emulate the EPOS facility on loopback (see saros epos-mock --help)"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="saros",
        description=(
            "SAROS: a chaser satellite with a three-joint TRR arm reaching for a target's "
            "handle, simulated as a Drake diagram. Without a command, runs "
            f"'saros run {DEFAULT_SCENARIO}'."
        ),
        epilog=EXIT_CODES,
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    _add_run(commands)
    cli_hil.add_hil(commands)
    cli_hil.add_replay(commands)
    _add_epos_mock(commands)
    _add_list(commands)
    _add_show(commands)
    _add_model(commands)
    _add_bench(commands)

    from saros_drake.study.cli import add_parsers as add_study_parsers

    add_study_parsers(commands, FORCE_HELP)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in {
        "run",
        "hil",
        "replay",
        "epos-mock",
        "list",
        "show",
        "model",
        "bench",
        "study",
        "show-study",
        "-h",
        "--help",
    }:
        argv = ["run", *argv]
    if argv[0] == "epos-mock":
        from saros_drake.hil.epos_mock import main as mock_main

        return mock_main(argv[1:])
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # said by the command's name, as its own errors are
        parser.exit(
            EXIT_BAD_INPUT,
            cli_args.one_line(
                f"saros {args.command}: error: unrecognized arguments: {' '.join(unknown)}"
            )
            + f" (see saros {args.command} --help)\n",
        )
    try:
        return args.handler(args)
    except KeyboardInterrupt:  # a command that polls no Interruption
        print(f"saros {args.command}: interrupted", file=sys.stderr)
        return EXIT_SIGNAL_BASE + signal.SIGINT


if __name__ == "__main__":
    sys.exit(main())
