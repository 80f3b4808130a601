"""``saros hil`` and ``saros replay``: the commands of the EPOS facility's
link, their options and what they print (saros_drake.cli registers them)."""

import argparse
import contextlib
import sys
from pathlib import Path

from saros_drake import cli_args
from saros_drake.cli_common import (
    EXIT_BAD_INPUT,
    EXIT_CRITERIA_FAILED,
    FORCE_HELP,
    SET_HELP,
    Interruption,
    exit_code_of,
    print_judgement,
    run_dir,
    stopped_by_signals,
    verdict,
)

#: The options of ``saros hil`` that set a field of the link (dest, field).
_LINK_OPTIONS = {
    "epos": "epos_address",
    "listen": "listen_address",
    "peer": "peer",
    "interface": "interface",
    "key_file": "key_file",
}


def add_hil(commands) -> None:
    hil = commands.add_parser(
        "hil",
        help="run a scenario in real time with the EPOS facility (or saros epos-mock)",
        description=(
            "Run a scenario at real-time rate 1.0, streaming the chaser state to EPOS at "
            "250 Hz and taking target states back; writes the run's files plus timing.csv."
        ),
        epilog="Exit codes: 0 all criteria passed; 1 a criterion failed or no target state "
        "from the facility was ever accepted (open loop); 2 bad input (checked before anything "
        "is sent); 3 the run aborted on deadline misses (hil.miss_policy); 130 SIGINT, 143 "
        "SIGTERM (the run stops at the next cycle, telling the facility, and its files are "
        "written, the protocol marked INTERRUPTED; a second signal stops at once).",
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
        type=cli_args.duration,
        metavar="S",
        help="stop after S simulated seconds (default: the scenario's)",
    )
    hil.add_argument(
        "--set",
        action="append",
        dest="overrides",
        metavar="PATH=VALUE",
        help=SET_HELP + " (hil.miss_policy=warn: a run of deadline misses does not abort)",
    )
    hil.add_argument(
        "--out",
        metavar="DIR",
        help="output directory, a new one (default: runs/hil-<scenario>-<timestamp>/)",
    )
    hil.add_argument("--force", action="store_true", help=FORCE_HELP)
    hil.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    hil.set_defaults(handler=_hil)


@stopped_by_signals
def _hil(args, interruption: Interruption) -> int:
    from saros_drake.config import ConfigError, apply_overrides
    from saros_drake.hil.diagram import HilLink
    from saros_drake.hil.record import RECORD_FILE
    from saros_drake.hil.run import (
        hil_config,
        run_hil,
        timing_markdown,
        write_link_record,
        write_timing_csv,
    )
    from saros_drake.outputs.protocol import ProtocolExtras
    from saros_drake.outputs.run_files import write_run_files
    from saros_drake.scenarios import resolve_scenario

    # Everything is checked before anything is sent: the scenario, each
    # option (named in the error); the link's addresses are resolved and
    # its sockets bound; then the output folder is made.
    try:
        config = resolve_scenario(args.scenario)
        if args.overrides:
            config = apply_overrides(config, args.overrides)
        config = hil_config(config, duration=args.duration)
    except ConfigError as error:
        print(f"saros hil: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    names = {}
    for dest, name in _LINK_OPTIONS.items():
        value = getattr(args, dest)
        if value is not None:
            setattr(config.hil, name, value)
            names[name] = "--" + dest.replace("_", "-")
    try:
        link = HilLink.open(config, names)
    except ConfigError as error:
        print(f"saros hil: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        out_dir = run_dir(args, f"hil-{config.scenario.name}")
        if out_dir is None:
            return EXIT_BAD_INPUT
        try:
            # A signal ends the run at the next cycle (the facility told by
            # an ABORTING datagram); its files are still written.
            hil = run_hil(config, link=link, stop=interruption.reason)
        except KeyboardInterrupt:
            with contextlib.suppress(OSError):
                out_dir.rmdir()  # a second signal before any file: no empty folder
            raise
    finally:
        link.close()
    result = hil.result
    extras = ProtocolExtras(
        sections={"Real time and the EPOS link": timing_markdown(hil)},
        remarks=f"HIL run against {result.config.hil.epos_address}",
    )
    files = write_run_files(
        result,
        out_dir,
        replay=not args.no_replay,
        extras=extras,
        more_files=lambda folder: {
            "timing": write_timing_csv(hil, folder / "timing.csv"),
            "link_record": write_link_record(hil, folder / RECORD_FILE),
        },
    )
    print("\n".join(hil.summary_lines()))
    print_judgement(result)
    print(
        f"{verdict(result)}: outputs in {out_dir}/ "
        f"(protocol {files['protocol'].name}, {files['timing'].name})"
    )
    return exit_code_of(result, interruption)


def _key_file(text: str) -> str:
    """A shared secret's file, read and checked as saros hil and the emulator do."""
    from saros_drake.hil.auth import load_key

    cli_args.existing_file(text)
    try:
        load_key(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def add_replay(commands) -> None:
    replay = commands.add_parser(
        "replay",
        help="run a saros hil run again offline from its link record (no facility)",
        description=(
            "Replay the HIL run in RUN_DIR as fast as possible, without sockets: the same "
            "diagram, its receiver fed with the datagrams of RUN_DIR/link_record.npz at the "
            "simulated times they were consumed at; every logged signal is compared with "
            "RUN_DIR/log.npz. Writes its own run folder (log, figures, protocol)."
        ),
        epilog="Exit codes: 0 reproduced and all criteria passed, 1 not reproduced (beyond "
        "1e-9) or a criterion failed, 2 bad input (no record, a signed run without its key), "
        "3 the replayed run aborted.",
    )
    replay.add_argument(
        "run_dir",
        type=cli_args.a_path,
        metavar="RUN_DIR",
        help="the folder of a saros hil run",
    )
    replay.add_argument(
        "--out",
        type=cli_args.out_dir,
        metavar="DIR",
        help="output directory, a new one (default: RUN_DIR-replay-<timestamp>/ next to it)",
    )
    replay.add_argument("--force", action="store_true", help=FORCE_HELP)
    replay.add_argument(
        "--key-file",
        type=_key_file,
        metavar="FILE",
        help="the shared secret of a signed run (default: its own)",
    )
    replay.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    replay.set_defaults(handler=_replay)


def _replay(args) -> int:
    from saros_drake.config import ConfigError
    from saros_drake.hil.replay import prepare_replay, run_replay
    from saros_drake.outputs.protocol import ProtocolExtras
    from saros_drake.outputs.run_files import RunDirError, create_run_dir, write_run_files

    run_dir = Path(args.run_dir)
    try:
        prepared = prepare_replay(run_dir, key_file=args.key_file)
    except ConfigError as error:
        print(f"saros replay: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:  # next to the run it replays, unless --out says where
        out_dir = create_run_dir(
            Path(args.out) if args.out else None,
            f"{run_dir.resolve().name}-replay",
            force=args.force,
            root=run_dir.resolve().parent,
        )
    except RunDirError as error:
        where = f"--out {args.out!r}" if args.out else "run folder"
        print(f"saros replay: error: {where}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    replay = run_replay(prepared)
    extras = ProtocolExtras(
        sections={"Replay of a HIL run": replay.markdown()},
        remarks=f"offline replay of the HIL run in {run_dir} (no facility, no sockets)",
    )
    files = write_run_files(replay.result, out_dir, replay=not args.no_replay, extras=extras)
    print("\n".join(replay.lines()))
    print_judgement(replay.result)
    print(f"{verdict(replay.result)}: outputs in {out_dir}/ (protocol {files['protocol'].name})")
    return exit_code_of(replay.result) if replay.reproduced else EXIT_CRITERIA_FAILED
