"""Scenario files read (and YAML written) safely: size, encoding, nesting,
alias expansion and duplicate keys checked, numbers as in YAML 1.2, and the
data turned into a validated config with errors naming the file and field.
"""

import codecs
import math
import os
import re
import stat
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from saros_drake.config.tree import ConfigError, SarosConfig
from saros_drake.config.typecheck import check_yaml_types
from saros_drake.config.validation import validate_config
from saros_drake.kinematics import ArgumentTypeError, one_line, short_repr

#: Largest scenario file (bytes); the shipped ones are below 10 KB.
MAX_FILE_BYTES = 1024 * 1024
#: Deepest nesting of a scenario file; the shipped ones nest 6 deep.
MAX_NESTING = 32
#: Most nodes of a scenario file's YAML, an alias counting as a copy of what
#: it names: what the file stands for once expanded, not its bytes.
MAX_NODES = 100_000


def load_config(path: str | Path) -> SarosConfig:
    """Reads a scenario YAML file into a validated :class:`SarosConfig`.

    The file is YAML 1.2 as far as numbers go (``1e3`` is a float), in
    UTF-8, at most MAX_FILE_BYTES long, nested at most MAX_NESTING deep,
    expanding to at most MAX_NODES nodes, without duplicate keys.

    Raises:
        ConfigError: naming the file, the field and the value, for a missing
            file, one that is not UTF-8 or too large, bad YAML, a duplicate
            or unknown key, a wrong type, a non-finite number or an
            impossible limit.
        ArgumentTypeError: when ``path`` is not a path.
    """
    if not isinstance(path, str | os.PathLike):
        raise ArgumentTypeError(f"path must be a str or a Path, got {short_repr(path)}")
    path = Path(path)
    # The file's name is at the end of its path: a long path keeps its tail.
    source = str(path) if len(str(path)) <= 100 else "..." + str(path)[-97:]
    raw = _parse_yaml(_read_scenario_text(path, source), source)
    if raw is None:
        raw = {}
    if isinstance(raw, dict):
        # Drake's loader drops the document's private keys (anchors and
        # templates live there); so do we, before checking the rest.
        raw = {key: value for key, value in raw.items() if not str(key).startswith("_")}
    return _config_from_data(raw, source)


def load_yaml_data(path: Path, source: str):
    """The YAML data of a file read as a scenario file is (UTF-8, size,
    nesting and alias caps, no duplicate keys, YAML 1.2 numbers), for other
    files of ours (a study's) that follow the same rules."""
    return _parse_yaml(_read_scenario_text(Path(path), source), source)


def _config_from_data(raw, source: str) -> SarosConfig:
    """The validated SarosConfig of a scenario's YAML data (a file's or one
    with overrides), its types checked field by field first."""
    check_yaml_types(raw, SarosConfig, "", source)
    try:
        # The checked data, dumped: what yaml_load_typed reads is exactly
        # what was checked (its own YAML 1.1 loader would read 1e3 as text).
        config = yaml_load_typed(
            data=yaml.safe_dump(raw), schema=SarosConfig, defaults=SarosConfig()
        )
    except (RuntimeError, ValueError, TypeError, SystemExit) as error:
        raise ConfigError(f"{source}: {error}") from None
    validate_config(config, source=source)
    return config


def _read_scenario_text(path: Path, source: str) -> str:
    """The text of the scenario file at ``path``, or ConfigError saying why
    it cannot be one; its size is checked before anything is read."""
    try:
        status = path.stat()
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such scenario file") from None
    except OSError as error:
        raise ConfigError(f"{source}: cannot read it ({error.strerror})") from None
    if stat.S_ISDIR(status.st_mode):
        raise ConfigError(f"{source}: is a directory, not a scenario file")
    if not stat.S_ISREG(status.st_mode):
        # A FIFO or a device would block or never end.
        raise ConfigError(f"{source}: not a regular file (a scenario is a YAML file)")
    too_large = f"larger than a scenario file may be ({MAX_FILE_BYTES // 2**20} MB)"
    if status.st_size > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {status.st_size / 2**20:.1f} MB, {too_large}")
    try:
        with open(path, "rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)  # it may have grown since
    except OSError as error:
        raise ConfigError(f"{source}: cannot read it ({error.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {too_large}")
    save_as = "save it as UTF-8"
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise ConfigError(
            f"{source}: not UTF-8 text but UTF-16 (it starts with a byte-order mark); {save_as}"
        )
    if b"\0" in data:
        line = data.count(b"\n", 0, data.index(b"\0")) + 1
        raise ConfigError(
            f"{source}: not UTF-8 text: a NUL byte at line {line} (UTF-16 or binary?); {save_as}"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise ConfigError(
            f"{source}: not UTF-8 text: byte 0x{data[error.start]:02x} at line {line} "
            f"(Latin-1 or Windows-1252?); {save_as}"
        ) from None


class _Refused(yaml.YAMLError):
    """What YAML allows but a scenario file may not do; the message says
    what and where."""


class _ScenarioLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader as scenario files need it: YAML 1.2 floats (the
    resolver below), duplicate keys refused, nesting and alias expansion
    bounded while composing, before recursion or expansion can grow."""

    def __init__(self, text: str):
        super().__init__(text)
        self._depth = 0
        # Nodes composed so far, an alias counting as a copy of what it
        # names, and each composed node's own count so.
        self._nodes = 0
        self._sizes: dict[int, int] = {}

    def compose_node(self, parent, index):
        event = self.peek_event()
        line = event.start_mark.line + 1
        self._depth += 1
        if self._depth > MAX_NESTING:
            raise _Refused(f"nests deeper than {MAX_NESTING} levels at line {line}")
        before = self._nodes
        node = super().compose_node(parent, index)
        self._depth -= 1
        if isinstance(event, yaml.AliasEvent):
            size = self._sizes.get(id(node))
            if size is None:
                raise _Refused(
                    f"alias *{one_line(event.anchor, 40)} at line {line} is inside the "
                    "node it names (a recursive alias)"
                )
            self._nodes += size
        else:
            self._nodes += 1
            self._sizes[id(node)] = self._nodes - before
        if self._nodes > MAX_NODES:
            raise _Refused(
                f"expands to more than {MAX_NODES} YAML nodes by line {line} (an alias "
                "counts as a copy of what it names)"
            )
        return node

    def compose_mapping_node(self, anchor):
        node = super().compose_mapping_node(anchor)
        # Checked on the keys as written, before merge keys (<<) bring in
        # entries that the mapping's own may override.
        first_marks = {}
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
                continue
            mark = key.start_mark
            first = first_marks.setdefault((key.tag, key.value), mark)
            if first is not mark:
                # Columns too when both are on one line (a flow mapping).
                if first.line == mark.line:
                    at = f"line {mark.line + 1}, column {mark.column + 1}"
                    before = f"column {first.column + 1}"
                else:
                    at, before = f"line {mark.line + 1}", f"line {first.line + 1}"
                raise _Refused(f"duplicate key {short_repr(key.value)} at {at} (first at {before})")
        return node


# YAML 1.2's floats (1e3, 1.0e3, -.5) besides YAML 1.1's (1.0e+3, which
# PyYAML alone knows): a user who types a number gets one.
_FLOAT_TAG = "tag:yaml.org,2002:float"
_ScenarioLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_ScenarioLoader.add_implicit_resolver(
    _FLOAT_TAG,
    re.compile(
        r"""^(?:[-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
        |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.VERBOSE,
    ),
    list("-+0123456789."),
)


class _ScenarioDumper(yaml.SafeDumper):
    """Writes YAML that _ScenarioLoader reads back unchanged: a string that
    it would read as a number (1e3, text to YAML 1.1) is quoted."""


_ScenarioDumper.yaml_implicit_resolvers = _ScenarioLoader.yaml_implicit_resolvers


def yaml_flow(value) -> str:
    """Plain YAML data (see :func:`config_data`) as one line of YAML flow
    that a scenario file reads back as ``value``."""
    # Escaped in double quotes, a string with a line break stays on one line.
    escaped = isinstance(value, str) and not value.isprintable()
    text = yaml.dump(
        value,
        Dumper=_ScenarioDumper,
        default_style='"' if escaped else None,
        default_flow_style=True,
        width=math.inf,
        allow_unicode=True,
        sort_keys=False,
    )
    # A scalar document ends with an explicit end marker.
    return text.removesuffix("...\n").strip()


def _parse_yaml(text: str, source: str):
    """The YAML data of a scenario file's text, or ConfigError naming the
    problem and its line."""
    loader = _ScenarioLoader(text)
    try:
        return loader.get_single_data()
    except _Refused as error:
        raise ConfigError(f"{source}: {error}") from None
    except yaml.MarkedYAMLError as error:
        # PyYAML's own message quotes the line and marks the column on the
        # next: one line here, the place said in words.
        problem = ", ".join(part for part in (error.context, error.problem) if part)
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{source}: not valid YAML: {problem}{where}") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{source}: not valid YAML: {error}") from None
    finally:
        loader.dispose()
