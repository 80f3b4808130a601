"""What the study tests share (imported by name: pytest puts this folder on sys.path)."""

import time
from pathlib import Path


def wait_for_rows(table: Path, rows: int, timeout: float = 300.0) -> None:
    """Waits until the study's ``results.csv`` holds ``rows`` rows (a study
    running in another process); fails, saying so, after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if table.exists() and table.read_text().count("\n") >= rows + 1:  # and the header
            return
        time.sleep(0.05)
    raise AssertionError(f"{table}: not {rows} rows after {timeout:g} s")


def study_command(study: Path, out: Path, *options: str) -> list[str]:
    """The installed `saros study STUDY --out OUT --no-progress OPTIONS...`."""
    import sys

    saros = Path(sys.executable).with_name("saros")
    return [str(saros), "study", str(study), "--out", str(out), "--no-progress", *options]
