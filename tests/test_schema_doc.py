"""docs/scenario-schema.md is what its generator prints now (it cannot go
stale), every config field has the comment it is documented by, and the
README's references to the docs resolve to files of this repository."""

import re
import subprocess
import sys
from pathlib import Path

from saros_drake.config import DRAKE_SECTIONS, METRICS, section_fields
from saros_drake.schema import field_docs, schema_markdown, sections

ROOT = Path(__file__).resolve().parent.parent
SCHEMA_DOC = ROOT / "docs" / "scenario-schema.md"
REGENERATE = "python -m saros_drake.schema > docs/scenario-schema.md"


def test_the_committed_schema_is_the_generated_one():
    assert SCHEMA_DOC.read_text(encoding="utf-8") == schema_markdown(), (
        f"docs/scenario-schema.md is stale: run {REGENERATE}"
    )


def test_the_documented_command_prints_it():
    printed = subprocess.run(
        [sys.executable, "-m", "saros_drake.schema"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert printed.stdout == schema_markdown()


def test_every_key_metric_and_window_is_in_it():
    text = schema_markdown()
    for path, cls in sections():
        assert f"\n## {path}\n" in text
        for name in section_fields(cls):
            assert f"\n| `{name}` |" in text, (path, name)
            assert field_docs(cls)[name], f"{cls.__name__}.{name} has no #: comment"
    for metric in METRICS:
        assert f"\n| `{metric}` |" in text
    window = text.split("\n## scenario.criteria[i]\n")[1].split("\n## ")[0]
    assert "| `start` | float | `0.0` | Start of the window (s). |" in window
    assert "| `end` | float or null | `null` | End of the window (s); null: the end" in window


def test_the_readme_points_at_docs_in_this_repository():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "chaser-spec.md" not in readme
    links = re.findall(r"\]\((docs/[^)]+)\)", readme)
    assert {"docs/conventions.md", "docs/scenario-schema.md"} <= set(links)
    for link in links:
        assert (ROOT / link).is_file(), link
    conventions = (ROOT / "docs" / "conventions.md").read_text(encoding="utf-8")
    for term in ("X_WS", "p_AT", "w_WS_S", "RollPitchYaw", "robot_torque_on_satellite"):
        assert term in conventions


def test_every_documented_drake_key_is_a_field_of_this_drake():
    """The keys a scenario may set in Drake's structs exist in this Drake
    (1.51 and 1.58 alike: the schema is the same on both)."""
    for struct, keys in DRAKE_SECTIONS.items():
        documented = list(keys.__annotations__)
        assert list(section_fields(struct)) == documented, struct.__name__
        for name in documented:
            assert field_docs(struct)[name], f"{struct.__name__}.{name} has no #: comment"
