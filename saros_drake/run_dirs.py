"""New run folders, ``runs/<name>-<YYYYmmdd-HHMMSS>``: one per run, never shared.

``saros run`` (through ``outputs.run_files``) and ``saros epos-mock`` name
their folders so. ``saros study`` writes to ``RUNS_ROOT/<study name>``,
without a time stamp: a study started again with the same command must find
its own folder to continue it; ``saros model`` writes its one picture to
``RUNS_ROOT`` itself. The emulator runs on the EPOS host, which has no
pydrake: this module imports the standard library only.
"""

import datetime
from pathlib import Path

#: Where a run's folder goes unless the command is told otherwise.
RUNS_ROOT = Path("runs")


def new_run_dir(name: str, root: Path = RUNS_ROOT) -> Path:
    """Creates and returns the folder ``root/<name>-<YYYYmmdd-HHMMSS>``, with
    ``-2``, ``-3``, ... appended when a run started in the same second has
    that one; ``root`` is created if missing.

    Raises:
        OSError: the folder cannot be created (its ``filename`` says where).
    """
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base, suffix = f"{name}-{stamp}", 1
    while True:
        folder = Path(root) / (base if suffix == 1 else f"{base}-{suffix}")
        try:
            # mkdir, not exists(): two runs started in the same second get
            # a folder each.
            folder.mkdir(parents=True)
            return folder
        except FileExistsError:
            suffix += 1
