"""A run's folder, and everything a run leaves in it, from a ScenarioResult only.

``create_run_dir`` makes the folder before the run starts: a new one (or,
with ``force``, one whose earlier run's files it removes), checked to be
writable, so that no simulated time is spent on a run whose files cannot
be written. ``write_run_files(result, out_dir)`` then writes:

* ``log.csv``, ``log.npz``: every logged signal (columns: ``log_files``);
* one PNG per figure kind of the report's chapter 3 (``figures``), and
  ``attitude_error_comparison.png`` when the scenario names another in
  ``scenario.compare_with`` (which is then run for as long as this one);
* ``replay.html``: an offline Meshcat replay of the run (``replay``);
* ``protocol.md``: the Appendix A test protocol, filled in (``protocol``),
  last, listing every file written.

Each file is written under a temporary name in a hidden folder inside
``out_dir`` and renamed into place once complete, so a file that is there
is whole, and a folder with ``protocol.md`` holds every file it lists.
"""

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from saros_drake.hil.record import RECORD_FILE
from saros_drake.outputs.log_files import write_log
from saros_drake.outputs.protocol import PROTOCOL_FILE, ProtocolExtras, write_protocol
from saros_drake.run_dirs import RUNS_ROOT, new_run_dir
from saros_drake.scenarios import run_scenario

REPLAY_FILE = "replay.html"
#: The names a run writes besides its figures (``saros hil`` adds timing.csv
#: and its link record).
RUN_FILE_NAMES = ("log.csv", "log.npz", REPLAY_FILE, PROTOCOL_FILE, "timing.csv", RECORD_FILE)
#: The figures' formats that ``--force`` recognises as a run's.
_FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
#: The hidden folder a run's files are written in before they are renamed.
_STAGING_PREFIX = ".saros-writing-"


class RunDirError(ValueError):
    """Why a folder cannot take a run's files: one line, without the path
    (the caller names it, as ``--out`` for instance)."""


def create_run_dir(
    out: Path | None, scenario_name: str, *, force: bool = False, root: Path = RUNS_ROOT
) -> Path:
    """Creates the folder a run will write into and checks that it can.

    Args:
        out: the folder; None: a new ``root/<scenario>-<YYYYmmdd-HHMMSS>``
            (a suffix keeps it unique).
        force: ``out`` may hold an earlier run: its files are removed.

    Returns:
        the folder, existing, empty and writable.

    Raises:
        RunDirError: ``out`` is not a folder; holds anything (without
            ``force``) or anything a run does not write (with it, and then
            nothing is removed); cannot be created or written into.
    """
    if out is None:
        try:
            created = new_run_dir(scenario_name, root)
        except OSError as error:
            raise RunDirError(
                f"cannot create {str(error.filename or root)!r} ({error.strerror or error})"
            ) from None
        return _checked_writable(created, created=True)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunDirError("is a file, not a folder")
    if not out.is_dir():
        try:
            out.mkdir(parents=True)
        except OSError as error:
            raise RunDirError(f"cannot create it ({error.strerror or error})") from None
        return _checked_writable(out, created=True)
    try:
        entries = sorted(entry.name for entry in out.iterdir())
    except OSError as error:
        raise RunDirError(f"cannot read it ({error.strerror or error})") from None
    if entries and not force:
        raise RunDirError(
            f"exists and holds {len(entries)} entries (an earlier run?): name a new folder, "
            "or add --force to replace the run in it"
        )
    foreign = [name for name in entries if not _is_run_file(name)]
    if foreign:
        raise RunDirError(
            f"holds {foreign[0]!r}, which no run writes: --force only replaces a run's own "
            "files (nothing removed)"
        )
    _checked_writable(out, created=False)
    for name in entries:
        path = out / name
        try:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        except OSError as error:
            raise RunDirError(f"cannot remove {name!r} ({error.strerror or error})") from None
    return out


def _checked_writable(path: Path, *, created: bool) -> Path:
    # Writing is the only test that holds for root, read-only mounts and
    # /proc alike (os.access answers for permission bits only).
    try:
        handle, probe = tempfile.mkstemp(prefix=_STAGING_PREFIX, dir=path)
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        if created:
            path.rmdir()
        raise RunDirError(f"cannot write into it ({error.strerror or error})") from None
    return path


def _is_run_file(name: str) -> bool:
    from saros_drake.outputs.figures import COMPARISON_FILE, FIGURE_FILES

    stem, suffix = os.path.splitext(name)
    figures = {Path(file_name).stem for file_name in (*FIGURE_FILES.values(), COMPARISON_FILE)}
    return (
        name in RUN_FILE_NAMES
        or name.startswith(_STAGING_PREFIX)
        or (stem in figures and suffix in _FIGURE_SUFFIXES)
    )


def write_run_files(
    result,
    out_dir: Path,
    *,
    replay: bool = True,
    extras: ProtocolExtras | None = None,
    more_files: Callable[[Path], dict[str, Path]] | None = None,
    figure_options: dict | None = None,
    meshcat=None,
) -> dict[str, Path]:
    """Writes the run's files into ``out_dir`` (created if missing).

    Args:
        meshcat: draw the replay into this Meshcat (``saros run --meshcat``'s
            live one, which then shows the replay) rather than a new one.
        more_files: writes files beyond the result's into the folder it is
            given and returns label -> path of each (``saros hil``'s
            timing.csv); they are renamed into ``out_dir`` with the others.
        figure_options: keyword arguments of ``figures.write_figures`` for
            every figure (``formats``, ``dpi``).

    Returns:
        label -> path of every file written, the protocol last.
    """
    # Imported here: matplotlib and Meshcat are only needed to write files.
    from saros_drake.outputs.figures import write_figures

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=out_dir))
    files: dict[str, Path] = {}

    def place(label: str, path: Path) -> None:
        files[label] = out_dir / path.name
        os.replace(path, files[label])

    try:
        csv_path, npz_path = write_log(result.log, staging)
        place("log", csv_path)
        place("log_npz", npz_path)
        # The figures need two samples: a run stopped within its first log
        # period has one, and its protocol says there are no figures.
        if len(result.log["time"]) >= 2:
            options = figure_options or {}
            for label, path in write_figures(result, staging, **options).items():
                place(label, path)
            if result.config.scenario.compare_with:
                for label, path in write_comparison(result, staging, **options).items():
                    place(label, path)
        if replay:
            from saros_drake.outputs.replay import write_replay

            place("replay", write_replay(result, staging / REPLAY_FILE, meshcat=meshcat))
        if more_files is not None:
            for label, path in more_files(staging).items():
                place(label, path)
        relative = {label: path.name for label, path in files.items()}
        place("protocol", write_protocol(result, staging, relative, extras))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return files


def write_comparison(result, out_dir: Path, **figure_options) -> dict[str, Path]:
    """Runs the scenario ``result`` is compared with, as long as ``result``
    ran, and writes both runs' attitude errors on one plot into ``out_dir``
    (label -> path, per format of ``figure_options``).

    Raises:
        ConfigError: naming the scenario, if it cannot be run.
    """
    from saros_drake.outputs.figures import write_attitude_error_comparison

    scenario = result.config.scenario
    other = run_scenario(scenario.compare_with, duration=result.sim_time)
    return write_attitude_error_comparison(
        result.log,
        scenario.name,
        other.log,
        other.config.scenario.name,
        Path(out_dir),
        **figure_options,
    )
