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
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from saros_drake.scenarios import MOMENTUM_FLOOR, RUCKIG_LIMIT_RATIOS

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
        if not criterion.passed:
            found.append(
                Finding(
                    SEVERE,
                    f"criterion '{criterion.name}' failed: measured {criterion.measured:.6g}, "
                    f"required {criterion.comparison} {criterion.threshold:.6g}",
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


def measured_text(criterion) -> str:
    """A criterion's measured value as the protocol states it. ruckig's
    reference runs at its own limits by construction, so for it the ratio
    is said in words ("1 <= 1" would say nothing of the plant, which has
    criteria of its own)."""
    limit = RUCKIG_LIMIT_RATIOS.get(criterion.signal)
    if limit is None or not criterion.passed:
        return f"{criterion.measured:.6g}"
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


def protocol_markdown(result, files: dict[str, str], extras: ProtocolExtras | None = None) -> str:
    """The filled-in protocol as Markdown.

    Args:
        result: the ScenarioResult.
        files: what the run wrote, label -> relative path; ``log`` names the
            log file, every ``*.png`` is linked as a figure.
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
        f"Simulated {scenario.duration:g} s in {result.wall_time:.2f} s of wall time "
        f"({scenario.duration / max(result.wall_time, 1e-9):.0f}× real time).",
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
    ]
    for c in result.criteria:
        lines.append(
            f"| {c.name} | {c.signal} | {c.metric} | {c.comparison} {c.threshold:.6g} "
            f"| {measured_text(c)} | {'pass' if c.passed else '**FAIL**'} |"
        )
    lines += ["", "## Physics checks", "", *physics_lines(result.log)]
    for title, body in extras.sections.items():
        lines += ["", f"## {title}", "", body]
    figures = [(label, path) for label, path in files.items() if str(path).endswith(".png")]
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"- [{label}]({path})" for label, path in figures]
    lines += [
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
    ]
    return "\n".join(lines)


def write_protocol(
    result, out_dir: Path, files: dict[str, str], extras: ProtocolExtras | None = None
) -> Path:
    """Writes ``protocol.md`` into ``out_dir``; returns its path."""
    path = Path(out_dir) / "protocol.md"
    path.write_text(protocol_markdown(result, files, extras))
    return path
