"""The ``saros`` command line: argument parsing and exit codes, nothing else.

Exit codes: 0 every criterion passed; 1 a criterion failed (or the run
stopped early); 2 bad input (unknown scenario, bad file, bad option), with a
one-line message naming what is wrong.
"""

import argparse
import functools
import math
import os
import sys
import time
from pathlib import Path

EXIT_OK = 0
EXIT_CRITERIA_FAILED = 1
EXIT_BAD_INPUT = 2

DEFAULT_SCENARIO = "simulation5"


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit code 2 as usual)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class ProgressBar:
    """Simulated time against the scenario's duration, on a terminal only.

    Quiet when ``stream`` is not a terminal, and until the run has taken
    ``delay`` seconds of wall time (short runs print nothing).
    """

    def __init__(self, stream=sys.stderr, *, delay: float = 2.0, width: int = 40):
        self._stream = stream
        self._enabled = hasattr(stream, "isatty") and stream.isatty()
        self._delay = delay
        self._width = width
        self._start = time.monotonic()
        self._shown = False

    def __call__(self, sim_time: float, duration: float) -> None:
        if not self._enabled:
            return
        elapsed = time.monotonic() - self._start
        if elapsed < self._delay and sim_time < duration:
            return
        if not self._shown and sim_time >= duration:
            return  # finished before the delay: stay quiet
        filled = int(self._width * sim_time / duration)
        bar = "#" * filled + "." * (self._width - filled)
        self._stream.write(
            f"\r[{bar}] {sim_time:7.1f} / {duration:g} s simulated, {elapsed:5.1f} s"
        )
        self._shown = True
        if sim_time >= duration:
            self._stream.write("\n")
        self._stream.flush()


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 s, got {text!r}")
    return value


def _realtime_rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def _print_judgement(result) -> None:
    """A FATAL line if the run stopped early, then every criterion."""
    if result.error:
        print(f"FATAL: {result.error}")
    for criterion in result.criteria:
        status = "pass" if criterion.passed else "FAIL"
        print(
            f"  {status:4} {criterion.name}: {criterion.measured:.6g} "
            f"{criterion.comparison} {criterion.threshold:.6g}"
        )


def _run(args) -> int:
    from saros_drake.config import ConfigError, apply_overrides
    from saros_drake.outputs.run_files import default_run_dir, write_run_files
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
    out_dir = Path(args.out) if args.out else default_run_dir(config.scenario.name)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f"saros run: error: cannot create --out {str(out_dir)!r}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT

    meshcat = None
    if args.meshcat:
        from saros_drake.visualization import start_meshcat

        meshcat = start_meshcat()
        print(f"Meshcat: {meshcat.web_url()}")
    print(f"running {config.scenario.name}: {config.scenario.description}")
    try:
        result = run_scenario(
            config, realtime_rate=args.realtime_rate, meshcat=meshcat, progress=ProgressBar()
        )
    except ConfigError as error:
        print(f"saros run: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    files = write_run_files(result, out_dir, replay=not args.no_replay)

    duration = config.scenario.duration
    print(
        f"simulated {duration:g} s in {result.wall_time:.2f} s "
        f"({duration / max(result.wall_time, 1e-9):.0f}x real time)"
    )
    _print_judgement(result)
    print(f"{'PASS' if result.passed else 'FAIL'}: outputs in {out_dir}/")
    print(f"  protocol: {files['protocol']}")
    print(f"  log:      {files['log']} (and log.npz)")
    if "replay" in files:
        print(f"  replay:   {files['replay']} (open in a browser, no server needed)")
    figures = sorted(path.name for path in files.values() if path.suffix == ".png")
    print(f"  figures:  {', '.join(figures)}")
    return EXIT_OK if result.passed else EXIT_CRITERIA_FAILED


#: The options of ``saros hil`` that set a field of the link (dest, field).
_LINK_OPTIONS = {
    "epos": "epos_address",
    "listen": "listen_address",
    "peer": "peer",
    "interface": "interface",
    "key_file": "key_file",
}


def _hil(args) -> int:
    from saros_drake.config import ConfigError
    from saros_drake.hil.diagram import HilLink
    from saros_drake.hil.run import hil_config, run_hil, timing_markdown, write_timing_csv
    from saros_drake.outputs.protocol import ProtocolExtras
    from saros_drake.outputs.run_files import default_run_dir, write_run_files

    # Everything is checked before anything is sent: the scenario, each
    # option (named in the error), the output directory; the link's
    # addresses are resolved and its sockets bound.
    try:
        config = hil_config(args.scenario, duration=args.duration)
    except ConfigError as error:
        print(f"saros hil: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    names = {}
    for dest, name in _LINK_OPTIONS.items():
        value = getattr(args, dest)
        if value is not None:
            setattr(config.hil, name, value)
            names[name] = "--" + dest.replace("_", "-")
    out_dir = Path(args.out) if args.out else default_run_dir(f"hil-{config.scenario.name}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(
            f"saros hil: error: --out {str(out_dir)!r}: cannot create it ({error.strerror})",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    try:
        link = HilLink.open(config, names)
    except ConfigError as error:
        print(f"saros hil: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        hil = run_hil(config, link=link)
    finally:
        link.close()
    result = hil.result
    extras = ProtocolExtras(
        sections={"Real time and the EPOS link": timing_markdown(hil)},
        remarks=f"HIL run against {result.config.hil.epos_address}",
    )
    files = write_run_files(result, out_dir, replay=not args.no_replay, extras=extras)
    write_timing_csv(hil, out_dir / "timing.csv")
    print("\n".join(hil.summary_lines()))
    _print_judgement(result)
    print(
        f"{'PASS' if result.passed else 'FAIL'}: outputs in {out_dir}/ "
        f"(protocol {files['protocol'].name}, timing.csv)"
    )
    return EXIT_OK if result.passed else EXIT_CRITERIA_FAILED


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


@_until_the_reader_stops
def _list(args) -> int:
    from saros_drake.scenarios import list_scenarios, resolve_scenario

    for name in list_scenarios():
        scenario = resolve_scenario(name).scenario
        print(f"{name:<12} {scenario.duration:6g} s  {scenario.description}")
    return EXIT_OK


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


def _model(args) -> int:
    from saros_drake.outputs.model_picture import chaser_summary, draw_chaser, format_summary

    print(format_summary(chaser_summary()))
    path = draw_chaser(Path(args.out) / "chaser.png")
    print(f"picture of the chaser at theta = 0: {path}")
    return EXIT_OK


def _bench(args) -> int:
    from saros_drake.bench import bench_scenarios
    from saros_drake.config import ConfigError

    if args.scenarios == ["hil"]:
        from saros_drake.bench import bench_hil

        bench_hil(args.duration)
        return EXIT_OK
    try:
        bench_scenarios(args.scenarios or None, profile=not args.no_profile, repeats=args.repeats)
    except (ConfigError, ValueError) as error:
        print(f"saros bench: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="saros",
        description=(
            "SAROS: a chaser satellite with a three-joint TRR arm reaching for a target's "
            "handle, simulated as a Drake diagram. Without a command, runs "
            f"'saros run {DEFAULT_SCENARIO}'."
        ),
        epilog="Exit codes: 0 all criteria passed, 1 a criterion failed, 2 bad input.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    run = commands.add_parser(
        "run",
        help="run a scenario and write its log, figures, replay and test protocol",
        description=(
            "Run a scenario (a shipped name from 'saros list' or a YAML file) and write "
            "log.csv, log.npz, the chapter-3 figures (PNG), replay.html and protocol.md "
            "into its output directory."
        ),
        epilog="Exit codes: 0 all criteria passed, 1 a criterion failed, 2 bad input.",
    )
    run.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"shipped scenario name or path to a scenario YAML (default: {DEFAULT_SCENARIO})",
    )
    run.add_argument(
        "--out", metavar="DIR", help="output directory (default: runs/<scenario>-<timestamp>/)"
    )
    run.add_argument(
        "--meshcat", action="store_true", help="show the run live in Meshcat (localhost)"
    )
    run.add_argument(
        "--realtime-rate",
        type=_realtime_rate,
        default=0.0,
        metavar="R",
        help="pace the simulation at R times wall time (default 0: as fast as possible)",
    )
    run.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    run.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="end after S simulated seconds (events and criteria beyond are dropped)",
    )
    run.add_argument(
        "--set",
        action="append",
        dest="overrides",
        metavar="PATH=VALUE",
        help="override a field of the scenario by its dotted path, VALUE in YAML "
        "(repeatable): --set attitude_control.kp=[50,50,50] --set "
        "scenario.criteria[0].threshold=2e-3; 'saros show' lists every field",
    )
    run.set_defaults(handler=_run)

    hil = commands.add_parser(
        "hil",
        help="run a scenario in real time with the EPOS facility (or saros epos-mock)",
        description=(
            "Run a scenario at real-time rate 1.0, streaming the chaser state to EPOS at "
            "250 Hz and taking target states back; writes the run's files plus timing.csv."
        ),
        epilog="Exit codes: 0 all criteria passed, 1 a criterion failed, the run aborted or "
        "no target state from the facility was ever accepted (open loop), 2 bad input "
        "(checked before anything is sent).",
    )
    hil.add_argument(
        "scenario",
        nargs="?",
        default="test6",
        help="shipped scenario name or YAML path (default: test6)",
    )
    hil.add_argument(
        "--epos",
        metavar="HOST:PORT",
        help="where chaser states are sent (default: hil.epos_address, 127.0.0.1:25000)",
    )
    hil.add_argument(
        "--listen",
        metavar="HOST:PORT",
        help="receive target states on a socket of their own (default: on the socket "
        "chaser states are sent from, so the facility answers to the sender, as with RSI)",
    )
    hil.add_argument(
        "--peer",
        metavar="HOST[:PORT]",
        help="the only sender of target states accepted (default: exactly --epos; "
        "HOST alone: any port of that host)",
    )
    hil.add_argument(
        "--interface",
        metavar="HOST",
        help="local address every socket binds to (default: hil.interface, 127.0.0.1)",
    )
    hil.add_argument(
        "--key-file",
        metavar="FILE",
        help="shared secret (>= 32 bytes): sign and check every datagram with HMAC-SHA256; "
        "give saros epos-mock the same file",
    )
    hil.add_argument(
        "--duration",
        type=_duration,
        metavar="S",
        help="stop after S simulated seconds (default: the scenario's)",
    )
    hil.add_argument("--out", metavar="DIR", help="output directory")
    hil.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    hil.set_defaults(handler=_hil)

    # Listed here for 'saros --help'; its arguments are the emulator's own
    # parser's (main hands them over before this parser sees them).
    commands.add_parser(
        "epos-mock", help="emulate the EPOS facility on loopback (see saros epos-mock --help)"
    )

    listing = commands.add_parser("list", help="list the shipped scenarios")
    listing.set_defaults(handler=_list)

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
    show.add_argument("scenario", help="shipped scenario name or path to a scenario YAML")
    show.set_defaults(handler=_show)

    model = commands.add_parser(
        "model", help="print the chaser's mass properties and draw it at theta = 0"
    )
    model.add_argument("--out", default="runs", metavar="DIR", help="directory for chaser.png")
    model.set_defaults(handler=_model)

    bench = commands.add_parser(
        "bench", help="simulated seconds per wall second of each scenario, and where time goes"
    )
    bench.add_argument(
        "scenarios",
        nargs="*",
        help="scenario names (default: all shipped), or 'hil' for the real-time benchmark",
    )
    bench.add_argument(
        "--duration",
        type=float,
        default=60.0,
        metavar="S",
        help="length of each 'bench hil' run (default 60 s)",
    )
    bench.add_argument(
        "--repeats",
        type=int,
        default=3,
        metavar="N",
        help="runs per scenario; the speed is that of the fastest (default 3)",
    )
    bench.add_argument(
        "--no-profile", action="store_true", help="skip the per-system time breakdown"
    )
    bench.set_defaults(handler=_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in {
        "run",
        "hil",
        "epos-mock",
        "list",
        "show",
        "model",
        "bench",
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
            f"saros {args.command}: error: unrecognized arguments: {' '.join(unknown)} "
            f"(see saros {args.command} --help)\n",
        )
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
