"""The argument types every ``saros`` command line shares (argparse ``type=``).

Each turns the text typed into a value or raises ``ArgumentTypeError`` with
what is wrong and the value typed; argparse puts the option's name in front
and :class:`Parser` prints that as one line (``saros run: error: --duration:
must be a finite number > 0 s, got 'nan'``, ``saros run: error: --out
'/x/file': is a file, not a folder``) of at most :data:`MESSAGE_LIMIT`
characters, however long the value was, and exits 2. So a bad option is
refused while the command line is parsed: before a scenario is loaded,
pydrake imported, a folder made or a socket bound.

Standard library only, for that reason (``saros run --dpi x`` answers in
tens of milliseconds).
"""

import argparse
import math
import os
import re
import reprlib
from collections.abc import Callable
from pathlib import Path

EXIT_BAD_INPUT = 2
#: Longest error line (characters), as saros_drake.kinematics.MESSAGE_LIMIT
#: (not imported from there: it imports numpy).
MESSAGE_LIMIT = 300
# argparse's "argument --out: " in front of a type's message.
_ARGPARSE_PREFIX = re.compile(r"argument (?P<name>[^:]+): (?P<message>.*)", re.DOTALL)

_REPR = reprlib.Repr()
# Long enough for a path in a temporary folder, short enough for two in a line.
_REPR.maxstring = _REPR.maxother = 160


def shown(text: str) -> str:
    """``text`` quoted for a message, at most about 160 characters."""
    return _REPR.repr(text)


def one_line(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` with its whitespace runs (newlines too) made one space, cut
    to ``limit`` characters."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Parser(argparse.ArgumentParser):
    """argparse whose errors are one line naming the option and the value,
    at most :data:`MESSAGE_LIMIT` characters, with exit code 2.

    argparse's ``argument --duration: must be ...`` is written
    ``--duration: must be ...``, and ``argument --out: '/x': is a file`` as
    ``--out '/x': is a file``: the forms the commands' own checks use.
    """

    def error(self, message):
        match = _ARGPARSE_PREFIX.fullmatch(message)
        if match:
            text = match["message"]
            space = " " if text[:1] in "'\"" and text else ": "
            message = f"{match['name']}{space}{text}"
        hint = f" (see {self.prog} --help)"
        line = one_line(f"{self.prog}: error: {message}", MESSAGE_LIMIT - len(hint))
        self.exit(EXIT_BAD_INPUT, line + hint + "\n")


def _bounds_text(minimum, strict, maximum, unit) -> str:
    relation = f"{'>' if strict else '>='} {minimum:g}" if minimum is not None else ""
    upper = f"<= {maximum:g}" if maximum is not None else ""
    bounds = " and ".join(part for part in (relation, upper) if part)
    return f"{bounds} {unit}".rstrip() if bounds else unit


def number(
    minimum: float | None = None,
    *,
    strict: bool = False,
    maximum: float | None = None,
    unit: str = "",
) -> Callable[[str], float]:
    """A type for a finite number ``>= minimum`` (``> minimum`` if
    ``strict``) and ``<= maximum``; ``unit`` is named in the message."""
    wanted = f"a finite number {_bounds_text(minimum, strict, maximum, unit)}".rstrip()

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {shown(text)}") from None
        below = minimum is not None and (value <= minimum if strict else value < minimum)
        above = maximum is not None and value > maximum
        if not math.isfinite(value) or below or above:
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {shown(text)}")
        return value

    return parse


def whole_number(minimum: int | None = 1, maximum: int | None = None) -> Callable[[str], int]:
    """A type for an integer in [minimum, maximum] (written as digits; None:
    no bound)."""
    wanted = f"a whole number {_bounds_text(minimum, False, maximum, '')}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {shown(text)}") from None
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {shown(text)}")
        return value

    return parse


#: A positive number of seconds (a run's or an emulator's duration).
duration = number(0.0, strict=True, unit="s")


def _checked_path(text: str, what: str) -> Path:
    """``text`` as a Path that can name something: not empty, not too long
    for the file system (ENAMETOOLONG would otherwise surface as a traceback
    wherever the path is first used)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must name {what}, got {shown(text)}")
    path = Path(text)
    try:
        os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        pass  # said by the caller, in its own terms
    except OSError as error:
        raise argparse.ArgumentTypeError(f"{shown(text)}: {error.strerror or error}") from None
    return path


# The path types return the text typed (a str), checked, as argparse would
# without a type: the commands make their Paths and quote it in messages.


def out_dir(text: str) -> str:
    """A type for a folder to write into, checked without creating it: a
    name the file system takes, not an existing file nor below one. Whether
    it can be created and written into is found when the command makes it,
    before anything runs (``create_run_dir``)."""
    path = _checked_path(text, "a folder")
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{shown(text)}: is a file, not a folder")
    here = path.parent
    while not here.exists() and here != here.parent:
        here = here.parent
    if here.exists() and not here.is_dir():
        # As create_run_dir says it: the file in the way is in the path.
        raise argparse.ArgumentTypeError(f"{shown(text)}: cannot create it (Not a directory)")
    return text


def existing_file(text: str) -> str:
    """A type for a file to read: it exists and is not a folder."""
    path = _checked_path(text, "a file")
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{shown(text)}: no such file")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{shown(text)}: is a folder, not a file")
    return text


def a_path(text: str) -> str:
    """A type for a path the command reads and judges itself (``saros
    replay RUN_DIR``): refused here only an empty text or one too long for
    a path."""
    _checked_path(text, "a path")
    return text


def name_or_path(text: str) -> str:
    """A type for a scenario: a shipped name or a file's path (the command
    finds out which, and says what is wrong with the file). Refused here
    only what can be neither: an empty text, or one too long for a path
    (each part at most 250 characters, so that ``<name>.yaml`` fits too)."""
    path = _checked_path(text, "a scenario (a shipped name or a YAML file)")
    if any(len(part) > 250 for part in path.parts):
        raise argparse.ArgumentTypeError(f"{shown(text)}: File name too long")
    return text
