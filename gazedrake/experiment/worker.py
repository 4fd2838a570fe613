"""Running one trial of a study, and the worker process that runs them.

``run_one`` runs in whichever process executes a trial (a local worker
process or a Dask worker). It never raises: a failure is a row with status
"error". It returns the trial's event log as gzipped bytes rather than
writing it, so that only the process that owns the output folder writes
there (a cluster's workers need not share its disk).
"""

import dataclasses as dc
import gzip
import json
import signal
import time
import traceback
from pathlib import Path

import numpy as np

from gazedrake.experiment.specs import TrialSpec, build_scenario
from gazedrake.process_pool import die_with_parent

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")
"""Set to 1 in every worker: parallelism comes from running trials side by
side, and threaded BLAS in each would oversubscribe the cores."""


@dc.dataclass(frozen=True)
class TrialOutcome:
    """What a worker sends back for one spec."""

    row: dict
    """The results row: the spec's fields, status, error and counts."""

    log: bytes | None = None
    """The trial's event log as gzipped JSON, if asked for and the trial
    ran."""


def spec_row(spec: TrialSpec, key: str, status: str = "ok",
             error: str = "") -> dict:
    """A results row holding only the spec, its id and its status."""
    return {**dc.asdict(spec), "overrides": json.dumps(list(spec.overrides)),
            "spec_id": key, "status": status, "error": error}


def run_one(spec: TrialSpec, base_scenario_yaml: str = "",
            keep_log: bool = False) -> TrialOutcome:
    """Runs one spec in this process. Never raises (see the module
    docstring)."""
    row = spec_row(spec, spec.key(base_scenario_yaml))
    log_bytes = None
    start = time.perf_counter()
    try:
        from gazedrake.trial import RunTrial
        result = RunTrial(build_scenario(spec, base_scenario_yaml))
        row.update(_summary_counts(result.summary, result.log))
        if keep_log:
            log_bytes = gzip.compress(json.dumps({
                "spec": dc.asdict(spec), "summary": result.summary,
                "events": result.log.events}).encode())
    except Exception as error:   # recorded, never raised: see docstring
        row.update(status="error", error=_error_text(error))
    row["wall_time"] = time.perf_counter() - start
    return TrialOutcome(row, log_bytes)


def _summary_counts(summary: dict, log) -> dict:
    """The results columns of a trial's summary (and of its decision
    times, which the summary gives only as a mean)."""
    times = np.array([d["decision_time"] for d in log.of_kind("decision")],
                     float)
    return dict(
        objects_placed=summary["objects_placed"],
        objects_spawned=summary["objects_spawned"],
        objects_dropped=summary["objects_dropped"],
        spawns_skipped=summary.get("spawns_skipped"),
        options_run_right=summary["options_run"]["right"],
        options_run_left=summary["options_run"]["left"],
        options_failed_right=summary["options_failed"]["right"],
        options_failed_left=summary["options_failed"]["left"],
        fixations=summary["fixations"],
        grasps_failed=summary["grasps_failed"],
        decisions=len(times),
        mean_decision_time=summary["mean_decision_time"],
        decision_time_median=(float(np.median(times)) if len(times)
                              else float("nan")),
        decision_time_p95=(float(np.percentile(times, 95)) if len(times)
                           else float("nan")))


def _error_text(error: BaseException) -> str:
    """One line: the exception and the file and line that raised it."""
    message = " ".join(f"{type(error).__name__}: {error}".split())
    tail = traceback.extract_tb(error.__traceback__)[-1:]
    where = f" [{Path(tail[0].filename).name}:{tail[0].lineno}]" \
        if tail else ""
    return (message + where)[:500]


# --- the local worker process ---------------------------------------------

def serve(connection, parent_pid: int) -> None:
    """A local worker process: runs each ``(spec, base_yaml, keep_log)``
    it receives on ``connection`` and sends back its ``TrialOutcome``,
    until it receives None or its parent dies. Ctrl-C is the parent's to
    handle: the worker ignores SIGINT and is stopped by the parent."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = connection.recv()
        except EOFError:
            return
        if task is None:
            return
        connection.send(run_one(*task))
