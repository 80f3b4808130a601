"""The notebooks under notebooks/: each executes headless from top to bottom
(shortened, with SAROS_NOTEBOOK_TEST=1, and Drake deprecations as errors),
and each is committed without outputs.

The kernel is this interpreter's own (the venv's, with the package
installed): a kernelspec pointing at ``sys.executable`` is written into a
temporary JUPYTER_PATH, so no kernel installed elsewhere on the machine can
be picked up instead.
"""

import json
import sys
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
EXPECTED = {
    "01_quickstart.ipynb",
    "02_test_plan.ipynb",
    "03_hil_loopback.ipynb",
    "04_gnc_study.ipynb",
    "05_design_study.ipynb",
}
KERNEL_NAME = "saros-notebook-test"
CELL_TIMEOUT = 120  # s, per cell
# A hang guard: a notebook in test mode takes well under a minute on a
# quiet machine (printed); the suite must pass on a busy one.
NOTEBOOK_BUDGET = 300  # s
# Drake's own switches for deprecations as errors (1.51 reads the first,
# 1.58 the second; they also reach Drake's C++ side).
DRAKE_DEPRECATION_ENV = {
    "_DRAKE_DEPRECATION_IS_ERROR": "1",
    "DRAKE_DEPRECATION_RUNTIME_SEVERITY": "error",
}

# Run before the notebook's own first cell: a DrakeDeprecationWarning raises
# (pydrake installs a "once" filter on import; this one goes in front of it),
# and the kernel is the one this test configured.
SETUP_CELL = f"""\
import os
import sys
import warnings

from pydrake.common.deprecation import DrakeDeprecationWarning

warnings.simplefilter("error", DrakeDeprecationWarning)
assert sys.prefix == {sys.prefix!r}, sys.prefix
assert os.environ.get("SAROS_NOTEBOOK_TEST") == "1"
"""


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory):
    """A kernelspec for this interpreter, found through a temporary JUPYTER_PATH."""
    root = tmp_path_factory.mktemp("jupyter")
    spec_dir = root / "kernels" / KERNEL_NAME
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"saros notebook test ({sys.executable})",
        "language": "python",
        "env": {"SAROS_NOTEBOOK_TEST": "1", **DRAKE_DEPRECATION_ENV},
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec, indent=2))
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("JUPYTER_PATH", str(root))
        patch.setenv("JUPYTER_RUNTIME_DIR", str(root / "runtime"))
        yield KERNEL_NAME


def _execute(notebook, kernel_name: str) -> None:
    notebook.cells.insert(0, nbformat.v4.new_code_cell(SETUP_CELL))
    client = NotebookClient(
        notebook,
        kernel_name=kernel_name,
        timeout=CELL_TIMEOUT,
        # The kernel's working directory: where the notebook lives.
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    client.execute()


def _errors(notebook) -> list[str]:
    return [
        f"cell {index}: {output.ename}: {output.evalue}"
        for index, cell in enumerate(notebook.cells)
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "error"
    ]


def test_the_expected_notebooks_are_there():
    assert EXPECTED <= {path.name for path in NOTEBOOKS}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_executes(path, kernel_name):
    notebook = nbformat.read(path, as_version=4)
    start = time.monotonic()
    _execute(notebook, kernel_name)
    elapsed = time.monotonic() - start
    print(f"\n{path.name}: executed in {elapsed:.1f} s")
    assert _errors(notebook) == []
    assert elapsed < NOTEBOOK_BUDGET, f"{path.name} took {elapsed:.1f} s in test mode"


def test_a_drake_deprecation_fails_a_notebook(kernel_name):
    """The setup above is what makes a deprecation an error, proven on a
    notebook whose only cell warns."""
    notebook = nbformat.v4.new_notebook(
        cells=[
            nbformat.v4.new_code_cell(
                "import warnings\n"
                "from pydrake.common.deprecation import DrakeDeprecationWarning\n"
                "warnings.warn('deprecated', DrakeDeprecationWarning)"
            )
        ]
    )
    with pytest.raises(CellExecutionError, match="DrakeDeprecationWarning"):
        _execute(notebook, kernel_name)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_is_committed_without_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    dirty = [
        f"cell {index}: {len(cell.outputs)} output(s), execution_count {cell.execution_count}"
        for index, cell in enumerate(notebook.cells)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]
    assert dirty == [], f"{path.name} has outputs; clear them before committing: {dirty}"
