"""The protocol says what a criterion on ruckig's own limits means, and gives
every run's physics checks one line each."""

import dataclasses
import importlib.metadata
import platform
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from saros_drake.config import load_config
from saros_drake.outputs.protocol import measured_text, physics_lines, protocol_markdown
from saros_drake.scenarios import CriterionResult, run_scenario


@pytest.fixture(scope="module")
def reach():
    return run_scenario("test6", duration=12.0)


def _criterion(signal, measured, passed=True):
    return CriterionResult(
        name="x",
        description="",
        signal=signal,
        metric="max_abs",
        comparison="<=",
        threshold=1.000000001,
        measured=measured,
        passed=passed,
    )


def test_ruckig_reference_ratios_are_said_in_words():
    assert (
        measured_text(_criterion("ruckig_velocity_limit_ratio", 1.0))
        == "ruckig reference velocity ratio 1.000 (at its limit, by construction)"
    )
    assert (
        measured_text(_criterion("ruckig_jerk_limit_ratio", 0.62))
        == "ruckig reference jerk ratio 0.620 (below its limit)"
    )
    # A failing one, and any other signal, shows the number as measured.
    assert (
        measured_text(_criterion("ruckig_jerk_limit_ratio", 1.25, passed=False))
        == "1.25 × the limit"
    )
    assert measured_text(_criterion("joint_velocity_limit_ratio", 1.0)) == "1 × the limit"


def test_the_protocol_has_one_line_per_physics_check(reach):
    text = protocol_markdown(reach, {})
    section = text.split("## Physics checks\n\n")[1].split("\n\n")[0].splitlines()
    assert section == physics_lines(reach.log)
    log = reach.log
    expected = (
        f"{np.max(log['momentum_balance_residual']):.2g} of the momentum",
        f"at most {np.max(log['com_drift']):.2g} m",
        f"at most {np.max(np.abs(log['robot_torque_consistency'])):.2g} N·m",
    )
    assert len(section) == 3
    for line, number in zip(section, expected, strict=True):
        assert number in line, line
    ruckig = [c for c in reach.criteria if c.signal.startswith("ruckig_")]
    assert len(ruckig) == 3
    for criterion in ruckig:
        (row,) = [line for line in text.splitlines() if line.startswith(f"| {criterion.name} |")]
        assert f"| {measured_text(criterion)} |" in row


def test_a_failing_physics_check_is_a_severe_error(reach):
    criteria = [
        dataclasses.replace(c, passed=False) if c.signal == "robot_torque_consistency" else c
        for c in reach.criteria
    ]
    text = protocol_markdown(dataclasses.replace(reach, criteria=criteria, passed=False), {})
    assert "SEVERE: criterion 'robot torque consistency' failed" in text


def test_the_protocol_names_the_software_that_ran(reach):
    """saros_drake's, drake's and Python's versions as installed, and the
    checkout's commit: what the test record must let a reader rebuild."""
    text = protocol_markdown(reach, {})
    section = text.split("## Software\n\n")[1].split("\n\n")[0].splitlines()
    rows = dict((cell.strip() for cell in line.strip("|").split(" | ")) for line in section[2:])
    assert rows["saros_drake"] == importlib.metadata.version("saros-drake")
    assert rows["drake"] == importlib.metadata.version("drake")
    assert rows["Python"].startswith(platform.python_version() + " ")
    root = Path(__file__).resolve().parents[2]
    head = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True
    )
    if head.returncode == 0:  # a checkout (CI's clean clone is one)
        assert rows["git commit"].split()[0] == head.stdout.strip()


def test_the_appendix_runs_again_as_the_same_config(reach, tmp_path):
    """The appendix, saved as a file, loads back into the config that ran."""
    text = protocol_markdown(reach, {})
    appendix = text.split("## Appendix: the configuration that ran\n")[1]
    # The fence is longer than any run of backticks inside it.
    body = re.search(r"(`{3,})yaml\n(.*?)\n\1", appendix, re.S).group(2)
    path = tmp_path / "again.yaml"
    path.write_text(body + "\n")
    assert load_config(path) == reach.config
