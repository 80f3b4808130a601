"""A run's log as ``log.csv`` and ``log.npz``.

One CSV column per signal component, named with its unit; ``log.npz`` holds
the same signals as arrays under the signal names of ``ScenarioResult.log``
(``time`` (N,), scalars (N,), vectors (N, size)). The signals and their
columns are declared in :mod:`saros_drake.signals` (the README's Signals
table is printed from it: ``python -m saros_drake.signals``).
"""

import csv
from pathlib import Path

import numpy as np

from saros_drake.signals import SIGNALS

#: Signal name -> its CSV column names, in the order written.
LOG_COLUMNS: dict[str, list[str]] = {
    name: list(signal.columns) for name, signal in SIGNALS.items() if signal.logged
}


def log_table(log: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """The CSV header and an (N, columns) table of ``log``.

    Raises:
        ValueError: naming a signal that is missing or has the wrong width.
    """
    header, blocks = [], []
    samples = len(log["time"])
    for signal, columns in LOG_COLUMNS.items():
        if signal not in log:
            raise ValueError(f"log has no signal {signal!r}")
        block = np.asarray(log[signal], dtype=float).reshape(samples, -1)
        if block.shape[1] != len(columns):
            raise ValueError(
                f"log signal {signal!r} has {block.shape[1]} components, "
                f"the CSV documents {len(columns)}"
            )
        header += columns
        blocks.append(block)
    return header, np.hstack(blocks)


def write_log(log: dict[str, np.ndarray], out_dir: Path) -> tuple[Path, Path]:
    """Writes ``log.csv`` and ``log.npz`` into ``out_dir``; returns both paths."""
    out_dir = Path(out_dir)
    header, table = log_table(log)
    csv_path = out_dir / "log.csv"
    with csv_path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        # repr-exact floats: the CSV reads back to the same numbers.
        writer.writerows([repr(float(x)) for x in row] for row in table)
    npz_path = out_dir / "log.npz"
    np.savez_compressed(npz_path, **{signal: np.asarray(log[signal]) for signal in LOG_COLUMNS})
    return csv_path, npz_path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Reads a ``log.csv`` back into column name -> (N,) array."""
    with Path(path).open(newline="") as stream:
        reader = csv.reader(stream)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader])
    return {name: rows[:, index] for index, name in enumerate(header)}
