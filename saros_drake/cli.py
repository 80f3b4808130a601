"""The ``saros`` command line: argument parsing and exit codes, nothing else."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK = 0
EXIT_CRITERIA_FAILED = 1
EXIT_BAD_INPUT = 2


def _model(args: argparse.Namespace) -> int:
    from saros_drake.outputs.model_picture import chaser_summary, draw_chaser, format_summary

    print(format_summary(chaser_summary()))
    path = draw_chaser(Path(args.out) / "chaser.png")
    print(f"picture of the chaser at theta = 0: {path}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="saros",
        description=(
            "SAROS: a free-floating chaser satellite with a three-joint TRR arm, "
            "simulated as a Drake diagram."
        ),
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    model = commands.add_parser(
        "model", help="print the chaser's mass properties and draw it at theta = 0"
    )
    model.add_argument("--out", default="runs", help="directory for chaser.png (default: runs/)")
    model.set_defaults(handler=_model)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["model", *(argv or [])])
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
