"""Everything a run leaves in its directory, from a ScenarioResult only.

``write_run_files(result, out_dir)`` writes:

* ``log.csv``, ``log.npz``: every logged signal (columns: ``log_files``);
* one PNG per figure kind of the report's chapter 3 (``figures``), and
  ``attitude_error_comparison.png`` when the scenario names another in
  ``scenario.compare_with`` (which is then run for as long as this one);
* ``replay.html``: an offline Meshcat replay of the run (``replay``);
* ``protocol.md``: the Appendix A test protocol, filled in (``protocol``).
"""

import datetime
from pathlib import Path

from saros_drake.outputs.log_files import write_log
from saros_drake.outputs.protocol import ProtocolExtras, write_protocol
from saros_drake.scenarios import run_scenario


def default_run_dir(scenario_name: str, root: Path = Path("runs")) -> Path:
    """``runs/<scenario>-<YYYYmmdd-HHMMSS>``; a suffix keeps it unique."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    candidate = root / f"{scenario_name}-{stamp}"
    suffix = 1
    while candidate.exists():
        suffix += 1
        candidate = root / f"{scenario_name}-{stamp}-{suffix}"
    return candidate


def write_run_files(
    result, out_dir: Path, *, replay: bool = True, extras: ProtocolExtras | None = None
) -> dict[str, Path]:
    """Writes the run's files into ``out_dir`` (created if missing).

    Returns:
        label -> path of every file written, the protocol last.
    """
    # Imported here: matplotlib and Meshcat are only needed to write files.
    from saros_drake.outputs.figures import write_figures

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, npz_path = write_log(result.log, out_dir)
    files: dict[str, Path] = {"log": csv_path, "log_npz": npz_path}
    files.update(write_figures(result, out_dir))
    if result.config.scenario.compare_with:
        files["attitude_error_comparison"] = write_comparison(result, out_dir)
    if replay:
        from saros_drake.outputs.replay import write_replay

        files["replay"] = write_replay(result, out_dir / "replay.html")
    relative = {label: path.relative_to(out_dir).as_posix() for label, path in files.items()}
    files["protocol"] = write_protocol(result, out_dir, relative, extras)
    return files


def write_comparison(result, out_dir: Path) -> Path:
    """Runs the scenario ``result`` is compared with, as long as ``result``
    ran, and writes both runs' attitude errors on one plot into ``out_dir``.

    Raises:
        ConfigError: naming the scenario, if it cannot be run.
    """
    from saros_drake.outputs.figures import write_attitude_error_comparison

    scenario = result.config.scenario
    other = run_scenario(scenario.compare_with, duration=scenario.duration)
    return write_attitude_error_comparison(
        result.log, scenario.name, other.log, other.config.scenario.name, Path(out_dir)
    )
