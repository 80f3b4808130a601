"""Where a study's runs run: a local pool of processes (the default, no
server), or a Dask cluster (``--scheduler tcp://HOST:PORT``).

An engine runs a list of cases and hands each finished run's row to
``on_row`` as it finishes, in whatever order they finish; ``stop()`` is
polled between submissions: once it says so, nothing new starts and the
runs in flight finish. A worker that dies in a run (killed, out of memory,
a crash in C++) is replaced and its run tried once more; if it dies again,
the run's row says "failed" and why.
"""

import collections
import gc
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from multiprocessing.connection import wait

from saros_drake.config import ConfigError
from saros_drake.study.spec import StudySpec
from saros_drake.study.worker import failed_row, run_case

#: Attempts per run when its worker dies (the first and one retry).
ATTEMPTS = 2
#: Seconds between the polls of ``stop`` while runs are in flight.
_POLL = 0.2


def _worker_main(connection) -> None:
    """A pool process: receives the spec once, then cases, sends rows."""
    # Ctrl-C reaches the whole process group; the study (the parent) decides
    # what stops, and lets the runs in flight finish.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    spec = None
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):  # the study is gone (killed): so are we
            return
        if message is None:
            return
        kind, payload = message
        if kind == "spec":
            spec = payload
        else:
            connection.send(run_case(spec, payload))


def worker_entry(read_fd: int, write_fd: int) -> None:
    """``python -c`` entry of a pool process, on two pipe ends."""
    from multiprocessing.connection import Connection

    class _Duplex:
        def __init__(self):
            self.reader = Connection(read_fd, writable=False)
            self.writer = Connection(write_fd, readable=False)

        def recv(self):
            return self.reader.recv()

        def send(self, value) -> None:
            self.writer.send(value)

    _worker_main(_Duplex())


class _Worker:
    """A pool process: a new interpreter (``python -c``, not a fork: Drake
    and threads do not survive forks, and a spawn would re-run the caller's
    __main__) talking over two pipes."""

    def __init__(self):
        from multiprocessing.connection import Connection

        to_child_r, to_child_w = os.pipe()
        to_parent_r, to_parent_w = os.pipe()
        code = (
            "from saros_drake.study.engines import worker_entry; "
            f"worker_entry({to_child_r}, {to_parent_w})"
        )
        self.process = subprocess.Popen(
            [sys.executable, "-c", code], pass_fds=(to_child_r, to_parent_w)
        )
        os.close(to_child_r)
        os.close(to_parent_w)
        self.sender = Connection(to_child_w, readable=False)
        # Readable when a row arrives, and at EOF when the process dies.
        self.connection = Connection(to_parent_r, writable=False)
        self.spec = None
        self.case = None
        self.attempt = 0

    def use(self, spec: StudySpec) -> None:
        """Makes ``spec`` the study the worker's cases belong to."""
        if self.spec is not spec:
            try:
                self.sender.send(("spec", spec))
            except OSError:  # it died already: its first case finds out
                pass
            self.spec = spec

    def send(self, case: dict) -> None:
        self.case = case
        try:
            self.sender.send(("case", case))
        except OSError:  # it died already: the read end says so
            pass

    def stop(self) -> None:
        try:
            self.sender.send(None)
        except OSError:
            pass
        try:
            self.process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.sender.close()
        self.connection.close()


class LocalPool:
    """``workers`` processes on this machine, each importing Drake once and
    keeping its diagrams between runs. They start with the first run and
    stay for the next ``run`` (an ``optimize`` study's next generation)
    until :meth:`close` (``run_study`` closes the engine it ran on)."""

    def __init__(self, workers: int | None = None):
        count = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ConfigError(f"--workers: a whole number >= 1, got {workers!r}")
        self.workers = count
        self._pool: list[_Worker] = []
        #: worker pid -> (KiB resident after its first run, after its latest).
        self.memory: dict[int, tuple[int, int]] = {}

    def _note_memory(self, pid: int) -> None:
        """Keeps each worker's resident memory after its first and its
        latest run (Linux; ``saros bench study`` prints them)."""
        try:
            with open(f"/proc/{pid}/status", encoding="ascii") as status:
                kib = next(int(line.split()[1]) for line in status if line.startswith("VmRSS"))
        except (OSError, StopIteration, ValueError):
            return
        first, _ = self.memory.get(pid, (kib, kib))
        self.memory[pid] = (first, kib)

    def describe(self) -> str:
        return f"a local pool of {self.workers} worker process{'es' if self.workers > 1 else ''}"

    def run(
        self,
        spec: StudySpec,
        cases: list[dict],
        on_row: Callable[[dict], None],
        stop: Callable[[], bool] = lambda: False,
    ) -> None:
        if not cases:
            return
        pending = collections.deque((case, 1) for case in cases)
        while len(self._pool) < min(self.workers, len(cases)):
            self._pool.append(_Worker())
        workers = self._pool
        for worker in workers:
            worker.use(spec)
        finished = False
        try:
            while True:
                for worker in workers:
                    if worker.case is None and pending and not stop():
                        case, worker.attempt = pending.popleft()
                        worker.send(case)
                busy = [worker for worker in workers if worker.case is not None]
                if not busy:
                    finished = True
                    break
                ready = set(wait([w.connection for w in busy], timeout=_POLL))
                for worker in busy:
                    if worker.connection not in ready:
                        continue
                    try:
                        row = worker.connection.recv()
                    except (EOFError, OSError):
                        row = None
                    if row is not None:
                        row["attempts"] = worker.attempt
                        worker.case = None
                        self._note_memory(worker.process.pid)
                        on_row(row)
                        continue
                    # The worker died in this run: replace it, try once more.
                    case, attempt = worker.case, worker.attempt
                    worker.case = None
                    worker.stop()
                    code = worker.process.returncode
                    replacement = _Worker()
                    replacement.use(spec)
                    workers[workers.index(worker)] = replacement
                    reason = _death(code)
                    if attempt < ATTEMPTS:
                        pending.appendleft((case, attempt + 1))
                    else:
                        on_row(
                            failed_row(
                                spec, case, f"{reason}, in each of {attempt} attempts", attempt
                            )
                        )
        finally:
            if not finished:  # an exception (Ctrl-C twice): workers may hold runs
                self.close()

    def close(self) -> None:
        """Stops the workers (the next ``run`` starts new ones)."""
        for worker in self._pool:
            worker.stop()
        self._pool = []

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _death(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"its worker died of {signal.Signals(-code).name}"
        except ValueError:
            return f"its worker died of signal {-code}"
    return f"its worker exited with code {code}"


class DaskCluster:
    """A Dask distributed cluster: ``address`` (tcp://HOST:PORT) of a running
    scheduler, or a ``distributed.Client`` already connected (a LocalCluster,
    a dask-jobqueue cluster's client).

    Workers should run one thread each (``dask worker --nthreads 1``): a run
    is Python-heavy, so threads in one process would only take turns.
    Dask itself moves the runs of a worker that dies to others; after
    ``distributed.scheduler.allowed-failures`` such deaths (the scheduler's
    setting, 3 by default; start it with
    DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=1 for this pool's
    "retry once") the run is recorded as failed.
    """

    def __init__(self, address=None, *, client=None, timeout: float = 10.0):
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError(
                "--scheduler: Dask distributed is not installed (pip install 'saros-drake[study]')"
            ) from None
        if client is None:
            if not isinstance(address, str) or "://" not in address:
                raise ConfigError(
                    f"--scheduler: an address such as tcp://127.0.0.1:8786, got {address!r}"
                )
            try:
                client = Client(address, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as error:
                message = " ".join(str(error).split()) or type(error).__name__
                raise ConfigError(
                    f"--scheduler {address}: cannot reach the scheduler ({message[:200]})"
                ) from None
            self._own = True
        else:
            self._own = False
        self.client = client
        self.address = address or client.scheduler.address

    def describe(self) -> str:
        workers = self.client.scheduler_info().get("workers", {})
        return f"the Dask scheduler at {self.address} ({len(workers)} workers)"

    def close(self) -> None:
        """Closes the client if this object connected it (not one given)."""
        if self._own and self.client is not None:
            self.client.close()
            self.client = None

    def run(
        self,
        spec: StudySpec,
        cases: list[dict],
        on_row: Callable[[dict], None],
        stop: Callable[[], bool] = lambda: False,
    ) -> None:
        from distributed import as_completed

        if not cases:
            return
        # A client in this process (a LocalCluster's, a notebook's) runs
        # Dask's event loop in threads of its own, where a garbage
        # collection may destroy this thread's objects: a Meshcat left in a
        # reference cycle then aborts the process (Drake checks its thread).
        # What is garbage now is collected here.
        gc.collect()
        client = self.client
        (spec_future,) = client.scatter([spec], broadcast=True, hash=False)
        width = max(2 * len(client.scheduler_info().get("workers", {})), 2)
        pending = collections.deque(cases)
        futures = {}

        def submit() -> None:
            case = pending.popleft()
            future = client.submit(run_case, spec_future, case, pure=False, retries=0)
            futures[future] = case

        for _ in range(min(width, len(pending))):
            submit()
        completed = as_completed(list(futures))
        for future in completed:
            case = futures.pop(future)
            try:
                row = future.result()
                row["attempts"] = 1
            except Exception as error:  # KilledWorker, a lost connection
                message = " ".join(str(error).split())[:300]
                row = failed_row(spec, case, f"{type(error).__name__}: {message}", ATTEMPTS)
            on_row(row)
            if pending and not stop():
                submit()
                completed.add(list(futures)[-1])
        client.cancel([spec_future])
