"""``saros epos-mock``'s command line: options, the run folder, signals, exit codes.

Bad arguments: exit code 2 with a one-line message naming the option (also
when ``--listen`` cannot be bound or the log cannot be written), before
anything is created. Without ``--log`` the log goes into a new run folder,
``runs/epos-mock-<YYYYmmdd-HHMMSS>/epos_mock_log.csv`` (as ``saros run``'s
files go into ``runs/<scenario>-<timestamp>/``), named on the startup line.
SIGINT and SIGTERM stop the loop within about 1 ms; the log is flushed and
closed, the statistics are printed and ``main`` returns 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import signal
import socket
import sys
import threading
from pathlib import Path

import numpy as np

from saros_drake import cli_args
from saros_drake.hil.auth import load_key
from saros_drake.hil.epos_mock.emulator import PROG, run_mock
from saros_drake.hil.epos_mock.options import (
    MAX_RATE,
    Address,
    MockOptions,
    TargetScript,
    default_listen,
    default_target,
)
from saros_drake.hil.epos_mock.statistics import format_address, format_vector
from saros_drake.run_dirs import RUNS_ROOT, new_run_dir

EXIT_OK = 0
EXIT_BAD_INPUT = 2
#: The log's name in its run folder (without --log).
LOG_NAME = "epos_mock_log.csv"

#: argparse with one-line errors naming the option and the value, exit code 2.
_Parser = cli_args.Parser
#: Longest --latency and --delay SECONDS (s): a datagram held longer is no
#: loop's, and every chaser state of the while stays queued in memory.
MAX_HOLD = 10.0
#: Largest |coordinate| of --target and of where --move takes it (m): no
#: facility is larger, and a target state must stay finite on the wire.
MAX_TARGET = 1000.0


def _address(text: str) -> Address:
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    try:
        number = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer, got {text!r}") from None
    if not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in [0, 65535], got {text!r}")
    try:
        info = socket.getaddrinfo(host, number, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError):
        raise argparse.ArgumentTypeError(f"unknown IPv4 host in {text!r}") from None
    return info[0][4][0], number


def _reply_address(text: str) -> Address:
    address = _address(text)
    if address[1] == 0:
        raise argparse.ArgumentTypeError(f"port must be in [1, 65535], got {text!r}")
    return address


_positive = cli_args.number(0.0, strict=True)
_non_negative = cli_args.number(0.0)
_hold = cli_args.number(0.0, maximum=MAX_HOLD, unit="s")


def _rate(text: str) -> float:
    value = _positive(text)
    if value > MAX_RATE:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_RATE:g} Hz, got {text!r}")
    return value


def _every(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"N must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"N must be an integer >= 1, got {text!r}")
    return value


def _delay(text: str) -> tuple[int, float]:
    every, sep, seconds = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected N:SECONDS, got {text!r}")
    try:
        n = _every(every)
        seconds = _hold(seconds)
    except argparse.ArgumentTypeError as error:
        part = "" if str(error).startswith("N ") else "SECONDS "
        raise argparse.ArgumentTypeError(f"{cli_args.shown(text)}: {part}{error}") from None
    return n, seconds


def _move(text: str) -> tuple[float, tuple[float, float, float], float]:
    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected AFTER:VX,VY,VZ:FOR, got {text!r}")
    values = []
    for name, parse, part in zip(
        ("AFTER", "VX,VY,VZ", "FOR"), (_non_negative, _point, _positive), parts, strict=True
    ):
        try:
            values.append(parse(part))
        except argparse.ArgumentTypeError as error:
            raise argparse.ArgumentTypeError(f"{name} in {text!r}: {error}") from None
    return tuple(values)


def _key(text: str) -> bytes:
    try:
        return load_key(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _point(text: str) -> tuple[float, float, float]:
    cells = text.split(",")
    try:
        values = tuple(float(c) for c in cells)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z (3 finite numbers, m), got {cli_args.shown(text)}"
        )
    return values


def _target(text: str) -> tuple[float, float, float]:
    values = _point(text)
    if not all(abs(v) <= MAX_TARGET for v in values):
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z within +-{MAX_TARGET:g} m, got {cli_args.shown(text)}"
        )
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Emulates DLR's EPOS 2.0 facility for the saros_drake HIL link: receives "
        "chaser states over UDP, moves an emulated robot within limits and sends target "
        "states back, with optional fault injection. Statistics go to stdout at exit.",
        epilog="Negative values need '=', e.g. --target=-0.5,0,1.5. The docstrings of the "
        "saros_drake.hil.epos_mock package's modules describe the robot model (robot), the "
        "faults (faults), the statistics (statistics) and the log (emulator).",
    )
    net = parser.add_argument_group("network")
    net.add_argument(
        "--listen",
        type=_address,
        default=default_listen(),
        metavar="HOST:PORT",
        help="where chaser states arrive (default 127.0.0.1:25000; port 0: any)",
    )
    net.add_argument(
        "--reply",
        type=_reply_address,
        metavar="HOST:PORT",
        help="where target states go (default: the first valid chaser sender)",
    )
    net.add_argument(
        "--rate",
        type=_rate,
        default=MockOptions.rate,
        metavar="HZ",
        help="target states per second (default %(default)g)",
    )
    target = parser.add_argument_group("target").add_mutually_exclusive_group()
    target.add_argument(
        "--target",
        type=_target,
        default=default_target(),
        metavar="X,Y,Z",
        help="fixed target point p_FT in m (default 1.8,0,1.5)",
    )
    target.add_argument(
        "--target-script",
        type=Path,
        metavar="FILE",
        help="CSV or YAML rows time,x,y,z: p_FT interpolated in time since the first chaser state",
    )
    parser.add_argument_group("target").add_argument(
        "--move",
        type=_move,
        metavar="AFTER:VX,VY,VZ:FOR",
        help="move --target at (VX,VY,VZ) m/s for FOR s, starting AFTER s after the first "
        "chaser state (e.g. 2:0,0.01,0:20)",
    )
    robot = parser.add_argument_group("emulated robot")
    for option, metavar, limit, unit in (
        ("max_speed", "M_PER_S", "translation speed", "m/s"),
        ("max_acceleration", "M_PER_S2", "translation acceleration", "m/s^2"),
        ("max_angular_speed", "RAD_PER_S", "rotation speed", "rad/s"),
    ):
        robot.add_argument(
            "--" + option.replace("_", "-"),
            type=_positive,
            default=getattr(MockOptions, option),
            metavar=metavar,
            help=f"{limit} limit (default %(default)g {unit})",
        )
    robot.add_argument(
        "--latency",
        type=_hold,
        default=MockOptions.latency,
        metavar="S",
        help="delay before the robot tracks a received pose, at most "
        f"{MAX_HOLD:g} s (default %(default)g s)",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--log",
        type=Path,
        metavar="FILE",
        help=f"CSV, one row per datagram received (default: {LOG_NAME} in a new run "
        f"folder, {RUNS_ROOT}/epos-mock-<timestamp>/)",
    )
    run.add_argument(
        "--duration",
        type=_positive,
        metavar="S",
        help="stop after S seconds (default: run until SIGINT/SIGTERM)",
    )
    run.add_argument(
        "--quiet",
        action="store_true",
        help="no messages on stderr (the statistics still go to stdout)",
    )
    net.add_argument(
        "--key-file",
        type=_key,
        metavar="FILE",
        help="shared secret (>= 32 bytes, the one saros hil --key-file has): sign and check "
        "every datagram with HMAC-SHA256",
    )
    faults = parser.add_argument_group("faults on the target states (every Nth, counted)")
    faults.add_argument("--drop", type=_every, default=0, metavar="N", help="drop every Nth")
    faults.add_argument(
        "--duplicate", type=_every, default=0, metavar="N", help="send every Nth twice"
    )
    faults.add_argument(
        "--reorder", type=_every, default=0, metavar="N", help="swap every Nth with the next one"
    )
    faults.add_argument(
        "--delay",
        type=_delay,
        metavar="N:SECONDS",
        help=f"hold every Nth back for SECONDS (at most {MAX_HOLD:g})",
    )
    faults.add_argument(
        "--corrupt",
        type=_every,
        default=0,
        metavar="N",
        help="flip a byte of every Nth after packing (CRC error)",
    )
    faults.add_argument(
        "--silent-after",
        type=_non_negative,
        metavar="S",
        help="send no target states from S s after the first chaser state ...",
    )
    faults.add_argument(
        "--silent-for",
        type=_positive,
        metavar="S",
        help="... for S seconds (default: until the end)",
    )
    return parser


def options_from_args(args: argparse.Namespace) -> MockOptions:
    """The MockOptions for parsed arguments; ValueError (naming the option) if bad."""
    script = None
    if args.target_script is not None:
        try:
            script = TargetScript.load(args.target_script)
        except ValueError as error:
            raise ValueError(f"--target-script: {args.target_script}: {error}") from None
    delay_every, delay_seconds = args.delay if args.delay is not None else (0, 0.0)
    options = MockOptions(
        listen=args.listen,
        reply=args.reply,
        rate=args.rate,
        target=args.target,
        target_script=script,
        max_speed=args.max_speed,
        max_acceleration=args.max_acceleration,
        max_angular_speed=args.max_angular_speed,
        latency=args.latency,
        log=args.log,
        duration=args.duration,
        quiet=args.quiet,
        key=args.key_file,
        drop=args.drop,
        corrupt=args.corrupt,
        duplicate=args.duplicate,
        reorder=args.reorder,
        delay_every=delay_every,
        delay_seconds=delay_seconds,
        silent_after=args.silent_after,
        silent_for=args.silent_for,
        move=args.move,
    )
    options.validate()
    if options.move is not None:
        after, velocity, duration = options.move
        with np.errstate(over="ignore"):
            end = np.asarray(options.target) + duration * np.asarray(velocity)
        if not np.all(np.abs(end) <= MAX_TARGET):  # an overflow to inf too
            raise ValueError(
                f"--move: takes the target to {format_vector(end)} m, beyond +-{MAX_TARGET:g} m "
                f"(--target {format_vector(options.target)}, for {duration:g} s)"
            )
    return options


def main(argv: list[str] | None = None) -> int:
    """``saros epos-mock``: 0 after a clean stop, 2 for bad arguments."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        try:
            options = options_from_args(args)
        except ValueError as error:
            parser.error(str(error))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(options.listen)
        except OSError as error:
            sock.close()
            parser.error(f"--listen {format_address(options.listen)}: {error.strerror or error}")
    except SystemExit as exit_:
        return exit_.code if isinstance(exit_.code, int) else EXIT_BAD_INPUT

    try:
        if options.log is None:
            options = dataclasses.replace(
                options, log=new_run_dir("epos-mock", RUNS_ROOT) / LOG_NAME
            )
        open(options.log, "w").close()  # fail now, as a bad argument, not mid-run
    except OSError as error:
        sock.close()
        what = f"--log {options.log}" if args.log is not None else "run folder"
        print(
            f"{PROG}: error: {what}: {error.strerror or error} (see {PROG} --help)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT

    stop = threading.Event()
    received_signal: list[str] = []

    def handler(number, _frame):
        received_signal.append(signal.Signals(number).name)
        stop.set()

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for number in (signal.SIGINT, signal.SIGTERM):
            previous[number] = signal.signal(number, handler)
    try:
        if not options.quiet:
            host, port = sock.getsockname()[:2]
            reply = format_address(options.reply) if options.reply else "the first chaser sender"
            print(
                f"{PROG}: listening on {host}:{port}, target states at {options.rate:g} Hz "
                f"to {reply}, log {options.log}",
                file=sys.stderr,
                flush=True,
            )
        statistics = run_mock(options, stop, sock=sock)
    finally:
        sock.close()
        for number, old in previous.items():
            signal.signal(number, old)
    if received_signal:
        statistics.stopped_by = received_signal[0]
    print("\n".join(statistics.lines()), flush=True)
    if not options.quiet:
        print(f"{PROG}: stopped by {statistics.stopped_by}", file=sys.stderr, flush=True)
    return EXIT_OK
