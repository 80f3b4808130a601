"""The package as a newcomer meets it: its namespace and ``make notebook``."""

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import saros_drake

ROOT = Path(__file__).resolve().parents[1]


def test_dir_lists_each_name_once_before_and_after_first_use():
    script = (
        "import collections, saros_drake\n"
        "before = dir(saros_drake)\n"
        "for name in saros_drake.__all__: getattr(saros_drake, name)\n"
        "after = dir(saros_drake)\n"
        "for names in (before, after):\n"
        "    twice = [n for n, k in collections.Counter(names).items() if k > 1]\n"
        "    assert not twice, twice\n"
        "assert set(saros_drake.__all__) <= set(before)\n"
        "print(len(before), len(after))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_every_exported_name_is_the_defining_modules():
    for name in saros_drake.__all__:
        module = importlib.import_module(saros_drake._EXPORTS[name])
        assert getattr(saros_drake, name) is getattr(module, name)


@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
def test_make_notebook_starts_jupyterlab_for_this_user():
    """As root, JupyterLab refuses to start without --allow-root: the
    recipe passes it exactly then. Its jupyter command is echoed, not run
    (JupyterLab is the notebook extra, not installed by the suite)."""
    dry = subprocess.run(
        ["make", "-n", "-B", "notebook"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    (line,) = [line for line in dry.stdout.splitlines() if "jupyter lab" in line]
    jupyter = line.split()[0]
    assert jupyter.endswith("/bin/jupyter"), line
    echoed = subprocess.run(
        ["sh", "-c", line.replace(jupyter, "echo", 1)], cwd=ROOT, capture_output=True, text=True
    )
    arguments = echoed.stdout.split()
    assert arguments[:4] == ["lab", "notebooks/", "--ip=127.0.0.1", "--no-browser"], line
    assert ("--allow-root" in arguments) == (os.geteuid() == 0), arguments
