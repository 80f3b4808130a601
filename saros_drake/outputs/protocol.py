"""The SAROS Test Protocol of the report's Appendix A, filled in from a run.

Error classification, as Appendix A defines it, applied to a simulated run:

* FATAL: the test could not be completed (the simulation stopped early or
  produced non-finite values).
* SEVERE: the test could be completed, but other results may have been
  influenced; the whole test must be repeated after correction. Here: a
  pass criterion failed.
* MINOR: the test could be completed and the error has no influence on the
  rest of the test. Here: every criterion passed but the log shows an
  anomaly worth a look (an actuator or joint torque at its limit).

A run that stopped early (interrupted, aborted, or on an error) is FATAL;
its criteria whose window it did not reach are "not evaluated", neither
passed nor failed. As a test record, the protocol also states every value
with its unit, the software that ran (saros_drake, drake, Python, the git
commit when run from a checkout) and, as an appendix, the whole config.
"""

import importlib.metadata
import math
import platform
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from saros_drake.scenarios import MOMENTUM_FLOOR, RUCKIG_LIMIT_RATIOS
from saros_drake.schema import scenario_template
from saros_drake.signals import SIGNALS

PROTOCOL_FILE = "protocol.md"
FATAL, SEVERE, MINOR = "FATAL", "SEVERE", "MINOR"
_CLASSIFICATION_TEXT = {
    FATAL: "FATAL, test could not be completed.",
    SEVERE: (
        "SEVERE, test could be completed, but other test results may have been "
        "influenced. Whole test must be repeated after correction."
    ),
    MINOR: "MINOR, test could be completed, error has no influence on the rest of the test.",
}


@dataclass(frozen=True)
class Finding:
    """An error found in a run, with its Appendix A classification."""

    classification: str
    description: str


@dataclass
class ProtocolExtras:
    """What a caller adds to the protocol beyond the result itself."""

    #: Extra sections: title -> Markdown body (for example HIL timing).
    sections: dict[str, str] = field(default_factory=dict)
    #: Remarks for the sheet's "Remarks" field.
    remarks: str = ""


def findings(result) -> list[Finding]:
    """The errors of ``result``, classified (empty: no errors detected); a
    run that stopped early (``result.error``) is FATAL."""
    found = [Finding(FATAL, result.error)] if result.error else []
    bad = [name for name, values in result.log.items() if not np.all(np.isfinite(values))]
    if bad:
        found.append(Finding(FATAL, f"non-finite values in the log: {', '.join(bad)}"))
    for criterion in result.criteria:
        if criterion.evaluated and not criterion.passed:
            found.append(
                Finding(
                    SEVERE,
                    f"criterion '{criterion.name}' failed: measured "
                    f"{quantity(criterion.measured, criterion)}, required "
                    f"{criterion.comparison} {quantity(criterion.threshold, criterion)}",
                )
            )
    limits = (
        ("actuator_torque", result.config.attitude_control.torque_limit, "attitude actuator"),
        ("joint_torques", result.config.joint_servo.torque_limit, "joint servo"),
    )
    for signal, limit, label in limits:
        values = np.abs(np.asarray(result.log[signal]))
        at_limit = np.any(values >= np.asarray(limit) * (1.0 - 1e-9), axis=1)
        if at_limit.any():
            found.append(
                Finding(
                    MINOR,
                    f"{label} torque at its limit in {int(at_limit.sum())} of {len(at_limit)} "
                    f"samples (first at t = {result.log['time'][at_limit][0]:.3f} s)",
                )
            )
    return found


def _check(box: bool) -> str:
    return "[x]" if box else "[ ]"


def signal_unit(signal: str) -> str:
    """The unit of a logged signal as the signal registry gives it ("" for
    a dimensionless one or the plant's state, whose components mix units; a
    limit ratio's unit is its limit, ``ratio``)."""
    if signal.endswith("_limit_ratio"):
        return "ratio"
    unit = SIGNALS[signal].unit
    return "" if unit in ("-", "SI") else unit


def quantity(value: float, criterion) -> str:
    """A criterion's threshold or measured value with its unit: the
    signal's, also in degrees for an angle (and its rates); overshoot as a
    fraction of the step."""
    if criterion.metric == "overshoot":
        return f"{value:.6g} ({value * 100:.3g} % of the step)"
    unit = signal_unit(criterion.signal)
    if unit.startswith("rad"):
        return f"{value:.6g} {unit} ({math.degrees(value):.6g}{unit.replace('rad', '°', 1)})"
    if unit == "ratio":
        return f"{value:.6g} × the limit"
    return f"{value:.6g} {unit or '(dimensionless)'}"


def measured_text(criterion) -> str:
    """A criterion's measured value as the protocol states it. ruckig's
    reference runs at its own limits by construction, so for it the ratio
    is said in words ("1 <= 1" would say nothing of the plant, which has
    criteria of its own)."""
    limit = RUCKIG_LIMIT_RATIOS.get(criterion.signal)
    if limit is None or not criterion.passed:
        return quantity(criterion.measured, criterion)
    # 0.9995 and above shows as 1.000.
    where = "at its limit, by construction" if criterion.measured >= 0.9995 else "below its limit"
    return f"ruckig reference {limit} ratio {criterion.measured:.3f} ({where})"


def physics_lines(log) -> list[str]:
    """One line per check every run makes of its own physics (the signals
    of ``saros_drake.scenarios.PHYSICS_CHECKS``), whatever its criteria."""
    momentum = np.max(np.linalg.norm(log["angular_momentum_W"], axis=1))
    robot = np.max(np.abs(log["robot_torque_on_satellite"]))
    return [
        f"- Momentum balance: |h - h(0) - ∫τ_act,W dt| at most "
        f"{np.max(log['momentum_balance_residual']):.2g} of the momentum the bodies carry "
        f"(or of {MOMENTUM_FLOOR:g} N·m·s if less; the chaser's |h| up to {momentum:.3g} N·m·s).",
        f"- Ensemble CoM drift: at most {np.max(log['com_drift']):.2g} m.",
        f"- Robot torque consistency (the satellite's Euler equation about its CoM): "
        f"at most {np.max(np.abs(log['robot_torque_consistency'])):.2g} N·m, "
        f"the arm's torque on the satellite up to {robot:.3g} N·m.",
    ]


def run_line(result) -> str:
    """How far the run got, in how much wall time, at what real-time factor
    (of what was simulated, not of the scenario's duration)."""
    duration = result.config.scenario.duration
    speed = (
        f"{result.sim_time:g} s simulated in {result.wall_time:.2f} s of wall time "
        f"({result.realtime_factor:.3g}× real time)"
    )
    if not result.stopped:
        return f"**Run:** COMPLETED, {speed}."
    return (
        f"**Run:** {result.stopped} at t = {result.sim_time:g} s of {duration:g} s, {speed}. "
        f"Criteria whose window ends after t = {result.sim_time:g} s are not evaluated."
    )


def software_rows() -> list[tuple[str, str]]:
    """What ran: saros_drake, drake and Python, and the git commit when the
    package runs from a checkout."""
    rows = [
        ("saros_drake", _version("saros_drake")),
        ("drake", _version("drake")),
        ("Python", f"{platform.python_version()} ({platform.python_implementation()})"),
    ]
    commit = _git_commit()
    if commit:
        rows.append(("git commit", commit))
    return rows


def _version(distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "unknown (no package metadata)"


def _git_commit() -> str:
    """HEAD of the checkout the package runs from, and whether its tracked
    files differ from it; "" when it does not run from one (or git is
    missing or slow)."""
    package = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(package), *args],
            capture_output=True,
            text=True,
            timeout=2.0,
            check=True,
        ).stdout.strip()

    try:
        # Tracked, not merely inside a checkout: a venv in one is not it.
        git("ls-files", "--error-unmatch", "__init__.py")
        commit = git("rev-parse", "HEAD")
        changed = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return ""
    return commit + (" (with uncommitted changes)" if changed else "")


def _criterion_row(criterion, result) -> str:
    threshold = f"{criterion.comparison} {quantity(criterion.threshold, criterion)}"
    if not criterion.evaluated:
        measured = "- (its window was not reached)"
        verdict = "not evaluated"
    else:
        measured = measured_text(criterion)
        verdict = "pass" if criterion.passed else "**FAIL**"
    return (
        f"| {criterion.name} | {criterion.signal} | {criterion.metric} | {threshold} "
        f"| {measured} | {verdict} |"
    )


def _fenced(text: str, language: str) -> str:
    # Longer than any run of backticks inside, so a description cannot end it.
    fence = "`" * max(3, 1 + max((len(run) for run in re.findall("`+", text)), default=0))
    return f"{fence}{language}\n{text.rstrip()}\n{fence}"


def protocol_markdown(result, files: dict[str, str], extras: ProtocolExtras | None = None) -> str:
    """The filled-in protocol as Markdown.

    Args:
        result: the ScenarioResult.
        files: what the run wrote, label -> relative path; ``log`` names the
            log file; every one is listed and linked.
        extras: extra sections, remarks.
    """
    extras = extras or ProtocolExtras()
    scenario = result.config.scenario
    found = findings(result)
    worst = next(
        (
            level
            for level in (FATAL, SEVERE, MINOR)
            if any(f.classification == level for f in found)
        ),
        None,
    )
    passed = result.passed and worst not in (FATAL, SEVERE)
    date = result.started_at.strftime("%Y-%m-%d")
    lines = [
        "# SAROS – Test Protocol",
        "",
        f"**Trajectory ID:** {scenario.name}",
        "",
        run_line(result),
        "",
        f"**Date:** {date}  **Test Start Time:** {result.started_at.strftime('%H:%M:%S')}  "
        f"**Test End Time:** {result.finished_at.strftime('%H:%M:%S')} "
        f"({result.started_at.strftime('%Z') or 'local time'})",
        "",
        "**Test Description:**",
        "",
        f"{scenario.description}",
        "",
    ]
    for event in scenario.events:
        if event.note:
            lines.append(f"- t = {event.time:g} s: {event.note}")
    lines += [
        "",
        f"**Log Filename:** {files.get('log', 'log.csv')}",
        "",
        f"**Test Results:** {_check(not found)} No Errors Detected  {_check(bool(found))} Errors",
        "",
        "**Error Description:** " + ("none" if not found else ""),
    ]
    lines += [f"- {f.classification}: {f.description}" for f in found]
    lines += ["", "**Error Classification:**", ""]
    for level in (FATAL, SEVERE, MINOR):
        lines.append(f"- {_check(worst == level)} {_CLASSIFICATION_TEXT[level]}")
    lines += [
        "",
        "## Criteria",
        "",
        "| criterion | signal | metric | threshold | measured | result |",
        "|---|---|---|---|---|---|",
        *(_criterion_row(c, result) for c in result.criteria),
        "",
        "## Physics checks",
        "",
        *physics_lines(result.log),
    ]
    for title, body in extras.sections.items():
        lines += ["", f"## {title}", "", body]
    lines += ["", "## Files", ""]
    lines += [f"- {label}: [{path}]({path})" for label, path in files.items()]
    if len(result.log["time"]) < 2:
        lines.append("- no figures: the log holds one sample, they need two")
    lines += [
        "",
        "## Software",
        "",
        "| software | version |",
        "|---|---|",
        *(f"| {name} | {version} |" for name, version in software_rows()),
        "",
        f"**Remarks:** {extras.remarks or '-'}",
        "",
        f"**Test result:** {_check(passed)} Pass  {_check(not passed)} Fail",
        "",
        "| EPOS Operator | PhD Student |",
        "|---|---|",
        "| Name: | Name: |",
        "| Sign: | Sign: |",
        f"| Date: {date} | Date: {date} |",
        "",
        "## Appendix: the configuration that ran",
        "",
        "Every field, resolved; saved as a file, it runs again with `saros run FILE.yaml`.",
        "",
        # What `saros show` prints (Drake's own dump would list every
        # SimulatorConfig field, which a scenario file may not set).
        _fenced(
            scenario_template(result.config, f"{result.config.scenario.name} as it ran"), "yaml"
        ),
        "",
    ]
    return "\n".join(lines)


def write_protocol(
    result, out_dir: Path, files: dict[str, str], extras: ProtocolExtras | None = None
) -> Path:
    """Writes ``protocol.md`` into ``out_dir``; returns its path."""
    path = Path(out_dir) / PROTOCOL_FILE
    path.write_text(protocol_markdown(result, files, extras))
    return path
