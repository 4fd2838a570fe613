"""Runs a study's trials in parallel, resumably, and stops cleanly.

``run_trials`` owns the results CSV, the event logs and the progress bar;
the trials themselves run on a backend: ``LocalPool`` (worker processes of
this machine, the default), ``InlineBackend`` (one after another in this
process: for a debugger, or for strategies registered at run time) or
``DaskBackend`` (a Dask distributed scheduler: a cluster, or a local one
it starts). Both give the same rows:
each trial builds its own diagram from the base scenario's YAML text and
its spec, and depends on nothing else.

Ctrl-C or SIGTERM stops a study within about a second: the trials that
have finished are recorded, the running ones are stopped (and run again by
the next, resumed, run) and ``KeyboardInterrupt`` is raised.
"""

import collections
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from pathlib import Path

from gazedrake.experiment.results_file import ResultsFile, drop_failed, read_rows, set_aside_unreadable
from gazedrake.experiment.worker import THREAD_VARIABLES, TrialOutcome, run_one, serve, spec_row
from gazedrake.output_files import write_whole

POLL_PERIOD = 0.2
"""How long (s) the runner waits for results before it checks for a stop
request."""

STOP_GRACE = 1.0
"""How long (s) a stopped worker gets to exit before it is killed."""


def run_trials(specs, base_scenario_yaml: str = "", workers: int = 1,
               progress: bool = True, csv_path=None, log_dir=None,
               retry_failed: bool = False, tasks_per_worker: int = 20,
               scheduler: str | None = None) -> list[dict]:
    """Runs ``specs`` and returns one row per spec, in their order.

    With ``csv_path``, rows are appended as trials finish, and the specs
    already in the file (same spec and base scenario) are not run again; a
    file that is no results CSV is set aside under a new name, with a
    one-line note on stderr, and the study starts clean; ``retry_failed``
    first removes the file's error rows so that those specs run again. A
    trial that raises gives an error row; a worker that dies is replaced
    and its trial run once more, then recorded as an error. ``log_dir``, if given, receives each trial's event log as
    ``<spec_id>.json.gz``.

    ``scheduler`` None runs ``workers`` local worker processes, each
    replaced after ``tasks_per_worker`` trials (Python systems leak a
    little); "inline" runs the trials in this process, one after another;
    "local" starts a Dask ``LocalCluster`` of ``workers``
    processes; anything else is a Dask scheduler's address. No more
    local processes start than there are trials left to run.
    """
    from tqdm import tqdm

    specs = list(specs)
    keys = [spec.key(base_scenario_yaml) for spec in specs]
    results, sink = {}, None
    if csv_path is not None:
        note = set_aside_unreadable(csv_path)
        if note:
            print(note, file=sys.stderr, flush=True)
        if retry_failed and Path(csv_path).exists():
            note = drop_failed(csv_path)
            if note:
                print(note, file=sys.stderr, flush=True)
        results = {row["spec_id"]: row for row in read_rows(csv_path)}
        sink = ResultsFile(csv_path)
        if sink.note:
            print(sink.note, file=sys.stderr, flush=True)
    todo = {key: spec for key, spec in zip(keys, specs)
            if key not in results}
    bar = tqdm(total=len(todo), unit="trial", disable=not progress,
               dynamic_ncols=True)

    def record(key, outcome: TrialOutcome):
        row = results[key] = outcome.row
        if sink is not None:
            sink.write(row)
        if outcome.log is not None and log_dir is not None:
            _write_log(Path(log_dir), key, outcome.log)
        bar.set_postfix_str(f"{row['condition']} {row['sensitivity']:g} "
                            f"{row['level']} -> {row.get('objects_placed')}",
                            refresh=False)
        bar.update(1)

    try:
        if todo:
            workers = min(workers, len(todo))
            backend = (LocalPool(workers, tasks_per_worker) if scheduler is None
                       else InlineBackend() if scheduler == "inline"
                       else DaskBackend(scheduler, workers))
            interrupt = backend.in_trial if isinstance(backend, InlineBackend) else None
            with _stop_requests(interrupt) as stop, backend:
                _drive(backend, todo, base_scenario_yaml,
                       log_dir is not None, record, stop)
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return [results[key] for key in keys]


def _drive(backend, todo, base_yaml, keep_log, record, stop):
    """Feeds ``todo`` to ``backend`` and records each outcome; on a stop
    request records what has finished and raises KeyboardInterrupt."""
    backend.submit(todo, base_yaml, keep_log)
    while backend.pending():
        for key, outcome in backend.poll(POLL_PERIOD):
            record(key, outcome)
        if stop.is_set():
            for key, outcome in backend.poll(0.0):
                record(key, outcome)
            raise KeyboardInterrupt


@contextlib.contextmanager
def _stop_requests(interrupt=None):
    """An Event set by SIGINT (Ctrl-C) or SIGTERM while the study runs, so
    that the runner stops between results, never in the middle of
    recording one. ``interrupt`` (a function), when it says so, makes the
    signal raise KeyboardInterrupt at once as well: a trial running in
    this process (``InlineBackend``) is abandoned rather than finished, and
    runs again on the next, resumed, run. Signals are left alone outside
    the main thread."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def request(*_):
        stop.set()
        if interrupt is not None and interrupt():
            raise KeyboardInterrupt
    saved = {number: signal.signal(number, request)
             for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for number, handler in saved.items():
            signal.signal(number, handler)


class InlineBackend:
    """Runs each trial in this process when polled, one per poll, so that
    a stop request is seen between trials; one that comes during a trial
    abandons it (``in_trial``, ``_stop_requests``)."""

    def __init__(self):
        self._running = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._todo = collections.deque()

    def in_trial(self) -> bool:
        """Whether a trial is running now (not its result being recorded)."""
        return self._running

    def submit(self, todo: dict, base_yaml: str, keep_log: bool) -> None:
        self._todo = collections.deque(todo.items())
        self._base_yaml, self._keep_log = base_yaml, keep_log

    def pending(self) -> bool:
        return bool(self._todo)

    def poll(self, timeout: float) -> list[tuple[str, TrialOutcome]]:
        """Runs the next trial; with no time to wait (``timeout`` 0, the
        runner's last poll after a stop request) runs none, for none has
        finished."""
        if not self._todo or timeout <= 0:
            return []
        key, spec = self._todo.popleft()
        self._running = True
        try:
            outcome = run_one(spec, self._base_yaml, self._keep_log)
        finally:
            self._running = False
        return [(key, outcome)]


def _write_log(folder: Path, key: str, data: bytes) -> None:
    """Writes a log whole or not at all (temporary file, then rename)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_whole(folder / f"{key}.json.gz", data)


# --- local worker processes -----------------------------------------------

class _Worker:
    """One worker process and the spec it is running (None: idle)."""

    def __init__(self, context):
        self.connection, child_end = context.Pipe()
        self.process = context.Process(
            target=serve, args=(child_end, os.getpid()), daemon=True,
            name="gazedrake-trial-worker")
        with _single_threaded_children():
            self.process.start()
        child_end.close()
        self.key = None
        self.tasks_done = 0


@contextlib.contextmanager
def _single_threaded_children():
    """Workers take the environment at spawn, before numpy loads."""
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update({name: "1" for name in THREAD_VARIABLES})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class LocalPool:
    """Up to ``workers`` spawned worker processes on this machine, one
    trial at a time each. The pool knows which spec each worker runs, so a
    worker that dies costs only that spec one of its two attempts. The
    workers die with this process, even when it is killed (see
    ``process_pool.die_with_parent``)."""

    ATTEMPTS = 2

    def __init__(self, workers: int, tasks_per_worker: int = 20):
        if int(workers) < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self._size = int(workers)
        self._tasks_per_worker = max(1, int(tasks_per_worker))
        self._context = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []
        self._queue = collections.deque()
        self._crashes = collections.Counter()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def submit(self, todo: dict, base_yaml: str, keep_log: bool) -> None:
        self._specs = dict(todo)
        self._task_tail = (base_yaml, keep_log)
        self._queue.extend(todo)

    def pending(self) -> bool:
        return bool(self._queue) or any(w.key for w in self._workers)

    def poll(self, timeout: float) -> list[tuple[str, TrialOutcome]]:
        """Starts queued specs on idle workers, waits up to ``timeout``
        for any to finish, and returns the outcomes that have."""
        self._dispatch()
        busy = [w for w in self._workers if w.key]
        ready = multiprocessing.connection.wait(
            [w.connection for w in busy] + [w.process.sentinel
                                            for w in busy], timeout)
        out = []
        for worker in busy:
            if worker.connection in ready or worker.process.sentinel in ready:
                out += self._collect(worker)
        return out

    def _dispatch(self):
        for worker in [w for w in self._workers if not w.key]:
            if worker.tasks_done >= self._tasks_per_worker or \
                    not self._queue:
                self._retire(worker)
        while self._queue and len(self._workers) < self._size:
            self._workers.append(_Worker(self._context))
        for worker in self._workers:
            if self._queue and not worker.key:
                worker.key = self._queue.popleft()
                worker.connection.send((self._specs[worker.key],
                                        *self._task_tail))

    def _collect(self, worker) -> list[tuple[str, TrialOutcome]]:
        key = worker.key
        try:
            if worker.connection.poll():
                outcome = worker.connection.recv()
                worker.key, worker.tasks_done = None, worker.tasks_done + 1
                return [(key, outcome)]
        except (EOFError, OSError):
            pass
        return self._after_death(worker)

    def _after_death(self, worker) -> list[tuple[str, TrialOutcome]]:
        """A worker died in a trial: it is dropped, and its spec is queued
        again, or recorded as an error on its last attempt."""
        key = worker.key
        self._workers.remove(worker)
        self._stop([worker])
        self._crashes[key] += 1
        if self._crashes[key] < self.ATTEMPTS:
            self._queue.appendleft(key)
            return []
        code = worker.process.exitcode
        return [(key, TrialOutcome(spec_row(
            self._specs[key], key, "error",
            f"worker process died ({self.ATTEMPTS} times, last exit code "
            f"{code})")))]

    def _retire(self, worker):
        self._workers.remove(worker)
        with contextlib.suppress(OSError):
            worker.connection.send(None)
        worker.process.join(STOP_GRACE)
        self._stop([worker])

    def close(self):
        """Stops every worker: idle ones are told to exit, busy ones are
        terminated; any still alive after ``STOP_GRACE`` are killed."""
        workers, self._workers = self._workers, []
        for worker in workers:
            with contextlib.suppress(OSError):
                if worker.key:
                    worker.process.terminate()
                else:
                    worker.connection.send(None)
        self._stop(workers)

    @staticmethod
    def _stop(workers):
        deadline = time.monotonic() + STOP_GRACE
        for worker in workers:
            worker.process.join(max(0.0, deadline - time.monotonic()))
        for worker in workers:
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.connection.close()


# --- Dask ------------------------------------------------------------------

class DaskBackend:
    """Trials as tasks of a Dask distributed scheduler at ``address``, or,
    for "local", of a ``LocalCluster`` of ``workers`` single-threaded
    processes on the loopback interface that lives as long as this
    backend. A worker that dies is retried by the scheduler
    (``distributed.scheduler.allowed-failures``), then recorded as an
    error. The workers need gazedrake importable at the same version."""

    def __init__(self, address: str, workers: int = 1):
        self._address = address
        self._workers = max(1, int(workers))
        self._cluster = self._client = None
        self._futures = {}

    def __enter__(self):
        from distributed import Client, LocalCluster

        if self._address == "local":
            self._cluster = LocalCluster(
                n_workers=self._workers, threads_per_worker=1,
                processes=True, host="127.0.0.1", dashboard_address=None)
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(self._address, timeout="20s")
            except (OSError, ValueError) as error:
                raise ConnectionError(
                    f"no Dask scheduler at {self._address!r}: "
                    f"{' '.join(str(error).split())}") from error
        return self

    def __exit__(self, *exc):
        if self._futures:
            self._client.cancel(list(self._futures))
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def submit(self, todo: dict, base_yaml: str, keep_log: bool) -> None:
        self._specs = dict(todo)
        self._futures = {
            self._client.submit(run_one, spec, base_yaml, keep_log,
                                pure=False): key
            for key, spec in todo.items()}

    def pending(self) -> bool:
        return bool(self._futures)

    def poll(self, timeout: float) -> list[tuple[str, TrialOutcome]]:
        from distributed import wait

        with contextlib.suppress(TimeoutError):
            wait(list(self._futures), timeout=max(timeout, 0.001),
                 return_when="FIRST_COMPLETED")
        out = []
        for future in [f for f in self._futures if f.done()]:
            key = self._futures.pop(future)
            try:
                outcome = future.result()
            except Exception as error:   # e.g. KilledWorker
                outcome = TrialOutcome(spec_row(
                    self._specs[key], key, "error",
                    " ".join(f"{type(error).__name__}: {error}"
                             .split())[:500]))
            out.append((key, outcome))
        return out
