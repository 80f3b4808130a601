"""The scenario schema, read from the config dataclasses themselves.

A field's meaning and unit is its ``#:`` comment in ``saros_drake/config/tree.py``
(Sphinx's convention), read from the source once; a field on the line right
after another, without a comment of its own, shares that one's (the pairs
``workspace_min_F`` and ``workspace_max_F``). A section's is the first
paragraph of its class docstring, unless it has a comment of its own. A
Drake config struct (``simulator``, ``plant``, ``visualization``) has no
``#:`` comments of its own: its keys and their comments are those of its
class in ``saros_drake.config.DRAKE_SECTIONS``. An angle
field is shown in degrees (``{deg: [...]}``) where that reads back exactly.
From these:

* :func:`scenario_template`: a scenario as a YAML file to edit, every field
  with its value and its comment (``saros show``);
* :func:`schema_markdown`: ``docs/scenario-schema.md``, every key with its
  type, default and meaning, regenerated with
  ``python -m saros_drake.schema > docs/scenario-schema.md`` (a test fails
  while the committed file differs).
"""

import ast
import dataclasses
import functools
import inspect
import re
import sys
import textwrap
import typing

from saros_drake.config import (
    DRAKE_SECTIONS,
    METRIC_MEANINGS,
    SarosConfig,
    angle_fields,
    config_data,
    in_degrees,
    section_fields,
    yaml_flow,
)
from saros_drake.config.typecheck import optional_inner
from saros_drake.signals import LOG_SIGNALS

#: Longest line the template and the comments in it are wrapped to.
WIDTH = 99


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """Field name -> its ``#:`` comment as one line ("" if it has none), for
    the dataclass ``cls`` (or Drake struct: its keys), in field order."""
    keys = section_fields(cls)
    if cls in DRAKE_SECTIONS:
        return {name: field_docs(DRAKE_SECTIONS[cls]).get(name, "") for name in keys}
    lines, _ = inspect.getsourcelines(cls)
    (class_node,) = ast.parse(textwrap.dedent("".join(lines))).body
    docs = {}
    previous_end, previous_doc = None, ""
    for node in class_node.body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        comment = []
        row = node.lineno - 2  # the line above the field, 0-based
        while row >= 0 and lines[row].lstrip().startswith("#:"):
            comment.insert(0, lines[row].lstrip()[2:])
            row -= 1
        if comment:
            doc = " ".join(" ".join(comment).split())
        elif previous_end == node.lineno - 1 and not _is_section(keys[node.target.id]):
            # A section shares no comment: it has its own summary.
            doc = previous_doc
        else:
            doc = ""
        docs[node.target.id] = doc
        previous_end, previous_doc = node.end_lineno, doc
    return docs


def summary(cls: type) -> str:
    """The first paragraph of ``cls``'s docstring, as one line."""
    return " ".join(_docstring(cls).split("\n\n")[0].split())


def _docstring(cls: type) -> str:
    """A section's docstring (a Drake struct's: its keys class's)."""
    return inspect.cleandoc(DRAKE_SECTIONS.get(cls, cls).__doc__)


def _is_section(hint) -> bool:
    return section_fields(hint) is not None


def type_name(hint) -> str:
    """A field's annotation in words: ``list of float``, ``bool or null``."""
    inner = optional_inner(hint)
    if inner is not None:
        return f"{type_name(inner)} or null"
    if typing.get_origin(hint) is list:
        return f"list of {type_name(typing.get_args(hint)[0])}"
    return hint.__name__


def sections() -> list[tuple[str, type]]:
    """Every section of a scenario file as (path, dataclass), in file order;
    a list's items are ``path[i]``."""
    found = []

    def visit(cls: type, prefix: str) -> None:
        for name, hint in section_fields(cls).items():
            path = f"{prefix}.{name}" if prefix else name
            item = _list_item(hint)
            if _is_section(hint):
                found.append((path, hint))
                visit(hint, path)
            elif item is not None:
                found.append((f"{path}[i]", item))
                visit(item, f"{path}[i]")

    visit(SarosConfig, "")
    return found


def _list_item(hint) -> type | None:
    """The item dataclass of a ``list[...]`` annotation, else None."""
    if typing.get_origin(hint) is list:
        (item,) = typing.get_args(hint)
        if dataclasses.is_dataclass(item):
            return item
    return None


def section_defaults(path: str, cls: type) -> dict:
    """The default YAML data of the section at ``path`` (as from
    :func:`sections`): a list item's are its class's defaults."""
    if "[i]" in path:
        return config_data_of(cls())
    data = config_data(SarosConfig())
    for key in path.split("."):
        data = data[key]
    return data


def config_data_of(section) -> dict:
    """A section object as YAML data (what :func:`config_data` holds)."""
    from saros_drake.config import plain_data

    return plain_data(section)


def shown(cls: type, name: str, value):
    """A field's value as a template shows it: an angle field in degrees
    where that reads back exactly."""
    return in_degrees(value) if name in angle_fields(cls) else value


# -- saros show ---------------------------------------------------------------


def scenario_template(config: SarosConfig, title: str) -> str:
    """``config`` as a scenario file to edit: every field with its value, its
    meaning and unit in a comment above it. ``saros run`` reads the text back
    as ``config``. ``title`` (what was shown: a name or a file) heads it."""
    lines = [
        f"# {title}: every field of a SAROS scenario, its unit in the comment above it.",
        "# Save it, edit it, run it with 'saros run FILE.yaml'; a key left out keeps its",
        "# default. Angles are in rad or, as shown where exact, in degrees: {deg: [...]}.",
        "# Every key, type and default: docs/scenario-schema.md.",
    ]
    _write_section(lines, SarosConfig, config_data(config), "")
    return "\n".join(lines) + "\n"


def _comment(lines: list[str], text: str, indent: str, hanging: str = "") -> None:
    lines.extend(
        textwrap.wrap(
            text,
            WIDTH,
            initial_indent=f"{indent}# ",
            subsequent_indent=f"{indent}# {hanging}",
            break_on_hyphens=False,
        )
    )


def _write_section(lines: list[str], cls: type, data: dict, indent: str) -> None:
    docs, hints = field_docs(cls), section_fields(cls)
    above = None  # the comment above the field before: a group shares one
    for name, value in data.items():
        hint = hints[name]
        if _is_section(hint):
            lines.append("")
            _comment(lines, docs[name] or summary(hint), indent)
            lines.append(f"{indent}{name}:")
            _write_section(lines, hint, value, indent + "  ")
            above = None
            continue
        if docs[name] != above:
            _comment(lines, docs[name], indent)
            above = docs[name]
        item = _list_item(hint)
        if item is None:
            lines.append(f"{indent}{name}: {yaml_flow(shown(cls, name, value))}")
            continue
        _comment(lines, f"Each item ({item.__name__}). {summary(item)}", indent)
        for key, doc in field_docs(item).items():
            _comment(lines, f"  {key}: {doc}", indent, hanging="    ")
        if not value:
            lines.append(f"{indent}{name}: []")
            continue
        lines.append(f"{indent}{name}:")
        _write_items(lines, item, value, indent + "  ")


def _write_items(lines: list[str], cls: type, items: list[dict], indent: str) -> None:
    """Each item with the fields it sets: those left unset (null, empty, as
    their default is) are left out, so that an event says what it changes."""
    defaults = config_data_of(cls())
    unset = {name for name, value in defaults.items() if value in (None, "", [])}
    for entry in items:
        keys = [
            key for key, value in entry.items() if key not in unset or value not in (None, "", [])
        ]
        for number, key in enumerate(keys):
            lead = "- " if number == 0 else "  "
            lines.append(f"{indent}{lead}{key}: {yaml_flow(shown(cls, key, entry[key]))}")


# -- docs/scenario-schema.md ----------------------------------------------------


def _markdown(text: str) -> str:
    """Docstring text as Markdown: reST roles and double backticks as code."""
    return re.sub(r":\w+:`", "`", text).replace("``", "`")


def _cell(text: str) -> str:
    return _markdown(text).replace("|", "\\|")


def _anchor(path: str) -> str:
    """GitHub's heading anchor of a section heading ``path``."""
    return re.sub(r"[^a-z0-9_ -]", "", path.lower()).replace(" ", "-")


def schema_markdown() -> str:
    """The text of ``docs/scenario-schema.md``: every section of a scenario
    file with each key's type, default and meaning, the criterion metrics
    and the signals a criterion may judge."""
    out = [
        "# Scenario files: every key",
        "",
        "<!-- Generated from the dataclasses of saros_drake/config/tree.py (their #: comments) by",
        "`python -m saros_drake.schema > docs/scenario-schema.md`; tests/test_schema_doc.py",
        "fails while this file differs from what that prints. Edit the comments, not this. -->",
        "",
        "A scenario is a YAML file (UTF-8; numbers as in YAML 1.2, so `1e3` is a float) with",
        "any of the sections below; a key left out keeps the default listed here, and keys",
        "starting with `_` are ignored (a place for anchors). Lists of three are per axis",
        "(x, y, z of S) or per joint (joint1, joint2, joint3). Angles are in rad; a key of",
        "type *angles* also reads degrees, `{deg: [10, -5, 15]}` (each converted by",
        "`math.radians`: `{deg: [10]}` is exactly `[0.17453292519943295]`), and `saros show`",
        "prints them so where that reads back bit for bit. `simulator`, `plant` and",
        "`visualization` are Drake's own `SimulatorConfig`, `MultibodyPlantConfig` and",
        "`VisualizationConfig` (the keys listed; the others keep Drake's defaults, or those",
        "their section names). Frames and signs: [conventions.md](conventions.md).",
        "",
        "- `saros show NAME` prints a shipped scenario (or a file) with every key, its value",
        "  and its unit: save it, edit it, `saros run FILE.yaml`.",
        "- `saros run NAME --set PATH=VALUE` (repeatable; `saros hil` too) overrides one key",
        "  for one run. PATH is a key's dotted path as in the headings below, list items by index",
        "  (`attitude_control.kp`, `scenario.criteria[0].threshold`); VALUE is YAML flow",
        "  (`true`, `0.1`, `[50,50,50]`, `'text'`); a mapping for a section sets the keys it",
        "  names. The result is checked as a file is.",
        "",
        "Sections:",
        "",
    ]
    for path, cls in sections():
        out.append(f"- [`{path}`](#{_anchor(path)}): {_markdown(summary(cls))}")
    out.append(f"- [Criterion metrics](#{_anchor('Criterion metrics')})")
    out.append(f"- [Signals](#{_anchor('Signals')})")
    for path, cls in sections():
        out += ["", f"## {path}", "", _markdown(_docstring(cls)), ""]
        out += ["| key | type | default | meaning and unit |", "|---|---|---|---|"]
        docs, hints = field_docs(cls), section_fields(cls)
        defaults, angles = section_defaults(path, cls), angle_fields(cls)
        group = None  # the first field of a group that shares one comment
        for name, hint in hints.items():
            nested = f"{path}.{name}"
            default = yaml_flow(shown(cls, name, defaults[name]))
            if group is None or docs[name] != docs[group]:
                group = name
            if group != name:
                doc = f"As `{group}` above."
            elif _is_section(hint):
                default, doc = "", f"section [`{nested}`](#{_anchor(nested)})"
            elif _list_item(hint) is not None:
                doc = f"{_cell(docs[name])} Items: [`{nested}[i]`](#{_anchor(nested + '[i]')})"
            else:
                doc = _cell(docs[name])
            default = f"`{_cell(default)}`" if default else ""
            kind = type_name(hint).replace("list of float", "angles") if name in angles else None
            kind = kind or type_name(hint)
            out.append(f"| `{name}` | {kind} | {default} | {doc} |")
    out += ["", "## Criterion metrics", ""]
    out += [
        "What `scenario.criteria[i].metric` measures over the window's samples x(t), the",
        "signal less its reference (if set), of the chosen components:",
        "",
        "| metric | measures |",
        "|---|---|",
    ]
    out += [f"| `{name}` | {_cell(meaning)} |" for name, meaning in METRIC_MEANINGS.items()]
    out += ["", "## Signals", ""]
    out += [
        "The names `scenario.criteria[i].signal` and `.reference` may use: every signal of a",
        "run's log (`log.npz`; each one's size, unit, frame and `log.csv` columns: the",
        "README's [Signals](../README.md#signals) table, from `saros_drake/signals.py`):",
        "",
    ]
    out += textwrap.wrap(", ".join(f"`{name}`" for name in LOG_SIGNALS), 88)
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.stdout.write(schema_markdown())
