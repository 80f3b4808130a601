"""The suite's tiers, assigned by file (or ``file::test``) in one place.

``make test`` runs every tier (CI); ``make test-fast`` only the deterministic
one (no marker). The markers:

* ``realtime``: runs paced to the wall clock (HIL loopback, the emulator);
  they measure timing on a shared machine and take tens of seconds.
* ``notebook``: executes the notebooks headless.
* ``browser``: renders a replay in headless Chromium.
* ``slow``: long deterministic runs (whole scenarios, conservation).
"""

from pathlib import Path

import pytest

TIERS = {
    "realtime": ("hil/test_hil_loopback.py", "hil/test_epos_mock.py", "test_meshcat.py"),
    "notebook": ("test_notebooks.py",),
    "browser": ("test_browser_replay.py",),
    "slow": (
        "test_conservation.py",
        "test_cooperative.py",
        "test_scenarios.py",
        "test_physics_checks.py",
        "outputs/test_replay.py",
        "test_cli.py",
        "test_interrupts.py",
        "hil/test_bad_input.py",
        "test_show_and_set.py",
        "test_bad_input_cli.py",
        "study/test_study_local.py",
        "study/test_study_dask.py",
        "study/test_study_optimize.py",
        "study/test_study_bad_input.py",
        "outputs/test_figures.py",
        "test_run_folders.py",
        # One `saros` process per malformed file (~1 s each, 45 files);
        # test_load_config_refuses checks every file in-process in the
        # fast tier.
        "test_bad_scenario_files.py::test_saros_run_refuses",
    ),
}
_TESTS = Path(__file__).resolve().parent


def pytest_configure(config):
    for marker in TIERS:
        config.addinivalue_line("markers", f"{marker}: see tests/conftest.py")


def pytest_collection_modifyitems(items):
    by_place = {}
    for marker, places in TIERS.items():
        for place in places:
            path, _, test = place.partition("::")
            by_place[(_TESTS / path, test or None)] = marker
    for item in items:
        path = Path(str(item.fspath)).resolve()
        marker = by_place.get((path, item.originalname)) or by_place.get((path, None))
        if marker:
            item.add_marker(getattr(pytest.mark, marker))
