"""The same study on a Dask LocalCluster and on a `dask scheduler` with two
`dask worker` processes (127.0.0.1): the same table as the local pool, bit
for bit in every objective; a worker killed mid-study is survived."""

import csv
import gc
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from study_helpers import study_command, wait_for_rows

from saros_drake.study import DaskCluster, LocalPool, load_study, run_study

SAROS = Path(sys.executable).with_name("saros")
DASK = Path(sys.executable).with_name("dask")

STUDY = {
    "name": "dask_mc",
    "scenario": "test6",
    "duration": 12.0,
    "mode": "monte_carlo",
    "runs": 5,
    "seed": 11,
    "design": [{"path": "attitude_control.cooperative", "values": [False, True]}],
    "dispersions": [
        {"mass": "satellite", "uniform": [-0.05, 0.05]},
        {"inertia": "satellite", "normal": 0.03},
        {"field": "initial_state.attitude", "normal": 0.002},
        {"field": "target.position_W", "uniform": [-0.002, 0.002]},
    ],
    "objectives": [
        {"kind": "peak_attitude_error", "start": 2.0},
        {"kind": "actuator_energy"},
        {"kind": "reach_time", "bound": 1.0e-2},
    ],
}
#: Columns that depend on the machine, not the run.
MACHINE_COLUMNS = {"wall_time"}


def _table(out_dir: Path) -> dict[str, dict]:
    with open(out_dir / "results.csv", encoding="utf-8", newline="") as file:
        rows = {row["run_id"]: row for row in csv.DictReader(file)}
    for row in rows.values():
        for column in MACHINE_COLUMNS:
            row.pop(column)
    return rows


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dask")
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(STUDY, sort_keys=False))
    local = folder / "local"
    run_study(load_study(path), local, LocalPool(2), progress=False)
    return path, _table(local)


def test_local_cluster_gives_the_local_pools_table(study, tmp_path):
    from distributed import Client, LocalCluster

    path, local = study
    assert len(local) == 10 and all(row["status"] == "ok" for row in local.values())
    # A LocalCluster runs its scheduler in threads of this process, and a
    # garbage collection there would destroy what earlier tests left in
    # reference cycles: a Meshcat, whose destructor aborts the process off
    # the thread that made it (seen once in CI). Collected here, first.
    gc.collect()
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        result = run_study(
            load_study(path), tmp_path / "dask", DaskCluster(client=client), progress=False
        )
    assert not result.failed
    assert _table(tmp_path / "dask") == local  # every cell, as text: bit for bit


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _Cluster:
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1."""

    def __init__(self, tmp_path: Path):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
        log = open(tmp_path / "dask.log", "w")  # noqa: SIM115 (closed in stop)
        self.log = log
        common = dict(stdout=log, stderr=subprocess.STDOUT, env=env, cwd=tmp_path)
        self.scheduler = subprocess.Popen(
            [
                str(DASK),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--no-dashboard",
            ],
            **common,
        )
        self.workers = [
            subprocess.Popen(
                [
                    str(DASK),
                    "worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                **common,
            )
            for _ in range(2)
        ]
        from distributed import Client

        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)

    def stop(self) -> None:
        for process in [*self.workers, self.scheduler]:
            if process.poll() is None:
                process.terminate()
        for process in [*self.workers, self.scheduler]:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        self.log.close()


@pytest.fixture
def cluster(tmp_path):
    cluster = _Cluster(tmp_path)
    yield cluster
    cluster.stop()


def test_dask_scheduler_and_workers_give_the_same_table(study, cluster, tmp_path):
    path, local = study
    out = tmp_path / "remote"
    done = subprocess.run(
        study_command(path, out, "--scheduler", cluster.address),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert "Dask scheduler at tcp://127.0.0.1" in done.stdout
    assert _table(out) == local


def test_a_dask_worker_killed_mid_study_is_survived(study, cluster, tmp_path):
    path, local = study
    out = tmp_path / "killed"
    process = subprocess.Popen(
        study_command(path, out, "--scheduler", cluster.address),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    table = out / "results.csv"
    wait_for_rows(table, 2)
    cluster.workers[0].send_signal(signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=600)
    assert process.returncode == 0, stderr
    rows = _table(out)
    assert sorted(rows, key=int) == [str(i) for i in range(10)]
    # The other worker ran what the dead one held (the scheduler allows each
    # run one worker death here): every run finished, each the same.
    assert rows == local
