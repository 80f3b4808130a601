"""The results table on disk: one CSV row per finished run, written (and
fsync'ed) as it finishes, so that a study killed at any point (SIGKILL
included) loses no finished run and, started again, repeats none; the
Parquet copy is written from it at the end.

Numbers are written as Python's repr of the float, which reads back to the
same bits: two tables of the same study compare equal as text.
"""

import csv
import io
import math
import os
from pathlib import Path

RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def parse_cell(text: str):
    """A cell as written by the table: bool, int, float or str."""
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


class ResultsTable:
    """``results.csv`` of a study folder, appended row by row."""

    def __init__(self, out_dir: Path, columns: list[str]):
        self.path = Path(out_dir) / RESULTS_CSV
        self.columns = list(columns)
        self.rows: dict[int, dict] = {}
        self._file = None

    def open(self) -> dict[int, dict]:
        """Opens the table to append, after reading the rows it holds
        (a last line cut by a kill is dropped: that run runs again)."""
        if self.path.exists():
            data = self.path.read_bytes()
            if data and not data.endswith(b"\n"):
                data = data[: data.rfind(b"\n") + 1]
                with open(self.path, "r+b") as file:
                    file.truncate(len(data))
            reader = csv.reader(io.StringIO(data.decode("utf-8")))
            header = next(reader, None)
            if header is not None and header != self.columns:
                raise ValueError(
                    f"{self.path} has other columns than this study's: it belongs to another "
                    "study (use another --out, or --force to start again)"
                )
            for cells in reader:
                row = {name: parse_cell(cell) for name, cell in zip(header, cells, strict=True)}
                self.rows[int(row["run_id"])] = row
            new = header is None
        else:
            new = True
        self._file = open(self.path, "a", encoding="utf-8", newline="")
        if new:
            self._write(self.columns)
        return dict(self.rows)

    def _write(self, cells: list[str]) -> None:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(cells)
        self._file.write(buffer.getvalue())
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, row: dict) -> None:
        """Writes one finished run's row (missing columns empty)."""
        self._write([_cell(row.get(name)) for name in self.columns])
        self.rows[int(row["run_id"])] = {name: row.get(name) for name in self.columns}

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def sorted_rows(self) -> list[dict]:
        return [self.rows[run_id] for run_id in sorted(self.rows)]


def write_parquet(rows: list[dict], columns: list[str], path: Path) -> Path:
    """The table as Parquet: each column typed by its values (float,
    int, bool or string; empty cells as nulls)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for name in columns:
        values = [row.get(name) for row in rows]
        values = [None if value == "" else value for value in values]
        present = [value for value in values if value is not None]
        if present and all(isinstance(v, bool) for v in present):
            kind = pa.bool_()
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            kind = pa.int64()
        elif present and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in present
        ):
            kind = pa.float64()
            values = [None if v is None else float(v) for v in values]
        else:
            kind = pa.string()
            values = [None if v is None else _cell(v) for v in values]
        arrays[name] = pa.array(values, type=kind)
    table = pa.table(arrays)
    temporary = path.with_name(path.name + ".tmp")
    pq.write_table(table, temporary)
    os.replace(temporary, path)
    return path


def finite(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
