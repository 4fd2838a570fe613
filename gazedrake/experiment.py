"""Many trials: condition grids, parallel runs with resume, statistics.

The paper (section III, Fig. 5) compares gaze strategies by the number of
objects correctly placed in 5-minute trials, 15 trials per strategy, at
1 cm and 2 cm grasp sensitivity, with 95% confidence intervals and
two-tailed unpaired t-tests. This module builds such studies as lists of
``TrialSpec`` (``ConditionGrid``), runs them in worker processes
(``run_trials``: each worker builds its own diagram from YAML text, each
trial has its own seed, rows are appended to a CSV as they finish so a
study can be resumed), and summarises them (``condition_stats``,
``welch_tests``, ``markdown_report``).

Trial ``i`` of every condition uses seed ``base_seed + i``, so the
conditions see the same spawn sequences (common random numbers); the tests
are nevertheless unpaired Welch tests, as in the paper.
"""

import concurrent.futures as cf
import contextlib
import csv
import dataclasses as dc
import gzip
import hashlib
import json
import math
import multiprocessing
import os
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import numpy as np
from scipy import stats as scipy_stats

PAPER_STRATEGIES = ("reward", "random", "round_robin")
EXTRA_STRATEGIES = ("uncertainty", "reward_uncertainty", "full_information")
PAPER_SENSITIVITIES = (0.01, 0.02)
ORACLE_CONDITION = "oracle"
DEFAULT_NOISE_VALUES = (0.0, 0.5, 1.0, 2.0, 4.0)
DEFAULT_FOV_VALUES = (30.0, 40.0, 50.0, 60.0, 70.0)
DEFAULT_DECISION_TIMES = ("zero", "measured", "0.25", "0.5", "1.0")
"""Decision-time levels: "zero", "measured", or seconds charged per
decision ("fixed" mode) for every strategy alike."""

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                     "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


@dc.dataclass(frozen=True)
class TrialSpec:
    """One trial of a study: what runs and how it is labelled."""

    condition: str
    """The label that statistics group by (a strategy, or "oracle")."""

    strategy: str
    sensitivity: float
    """task.grasp_sensitivity (m)."""

    seed: int
    overrides: tuple[str, ...] = ()
    """YAML mappings applied in order on top of the base scenario (after
    the strategy, sensitivity, seed and duration are set)."""

    duration: float = 300.0
    """task.seconds_per_trial (s)."""

    factor: str = ""
    """The swept parameter ("" for the paper's comparison)."""

    level: str = ""
    """The swept parameter's value, as text."""

    def key(self, base_scenario_yaml: str = "") -> str:
        """A stable id of this spec run on this base scenario (resume)."""
        text = json.dumps([dc.asdict(self), base_scenario_yaml],
                          sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


SPEC_FIELDS = tuple(f.name for f in dc.fields(TrialSpec))
RESULT_FIELDS = (
    "spec_id", "status", "error", "wall_time", "objects_placed",
    "objects_spawned", "objects_dropped", "options_run_right",
    "options_run_left", "options_failed_right", "options_failed_left",
    "fixations", "grasps_failed", "decisions", "mean_decision_time",
    "decision_time_median", "decision_time_p95")
COLUMNS = SPEC_FIELDS + RESULT_FIELDS
_INT_COLUMNS = {"seed", "objects_placed", "objects_spawned",
                "objects_dropped", "options_run_right", "options_run_left",
                "options_failed_right", "options_failed_left", "fixations",
                "grasps_failed", "decisions"}
_FLOAT_COLUMNS = {"sensitivity", "duration", "wall_time",
                  "mean_decision_time", "decision_time_median",
                  "decision_time_p95"}


@dc.dataclass(frozen=True)
class ConditionGrid:
    """Builds the specs of a study: strategies x sensitivities x trials
    (x the levels of a swept parameter)."""

    strategies: tuple[str, ...] = PAPER_STRATEGIES
    sensitivities: tuple[float, ...] = PAPER_SENSITIVITIES
    trials: int = 15
    base_seed: int = 0
    duration: float = 300.0
    overrides: tuple[str, ...] = ()
    """Extra YAML applied to every trial of the grid (before any sweep)."""

    def _specs(self, condition, strategy, extra=(), factor="", level=""):
        return [TrialSpec(condition, strategy, float(sensitivity),
                          self.base_seed + i, self.overrides + tuple(extra),
                          float(self.duration), factor, level)
                for sensitivity in self.sensitivities
                for i in range(self.trials)]

    def paper(self, oracle: bool = True) -> list[TrialSpec]:
        """The paper's comparison, plus (``oracle``) ground-truth
        perception with the reward strategy as an upper bound."""
        specs = [s for strategy in self.strategies
                 for s in self._specs(strategy, strategy)]
        if oracle:
            specs += self._specs(ORACLE_CONDITION, "reward",
                                 ["perception: {mode: oracle}"])
        return specs

    def sweep(self, factor: str, levels, override) -> list[TrialSpec]:
        """Every strategy at every level; ``override(level)`` gives the YAML
        for one level."""
        return [s for level in levels for strategy in self.strategies
                for s in self._specs(strategy, strategy, [override(level)],
                                     factor, _level_text(level))]

    def noise(self, values=DEFAULT_NOISE_VALUES) -> list[TrialSpec]:
        """perception.observation_noise sweep."""
        return self.sweep("observation_noise", values, lambda v: (
            f"perception: {{observation_noise: {float(v)!r}}}"))

    def field_of_view(self, values=DEFAULT_FOV_VALUES) -> list[TrialSpec]:
        """camera.focal.y sweep (vertical field of view, degrees)."""
        return self.sweep("fov_y_deg", values, lambda v: (
            f"camera: {{focal: !FovDegrees {{y: {float(v)!r}}}}}"))

    def decision_time(self, levels=DEFAULT_DECISION_TIMES
                      ) -> list[TrialSpec]:
        """arbiter.decision_time sweep: "zero", "measured", or a number of
        seconds charged per decision (mode "fixed")."""
        return self.sweep("decision_time", levels, _decision_time_override)


def _level_text(level) -> str:
    return repr(float(level)) if isinstance(level, (int, float)) \
        else str(level)


def _decision_time_override(level) -> str:
    if str(level) in ("zero", "measured"):
        return f"arbiter: {{decision_time: {level}}}"
    return (f"arbiter: {{decision_time: fixed, fixed_decision_time: "
            f"{float(level)!r}}}")


# --- running -------------------------------------------------------------

def build_scenario(spec: TrialSpec, base_scenario_yaml: str = ""):
    """The Scenario of one spec: the base YAML, then the spec's strategy,
    sensitivity, seed and duration, then its overrides in order. Raises
    ``ScenarioError`` naming the field on a bad override."""
    from pydrake.common.yaml import yaml_load_typed

    from gazedrake.scenario import (LoadScenario, Scenario, ScenarioError,
                                    ValidateScenario)
    scenario = LoadScenario(data=base_scenario_yaml or None)
    scenario.random_seed = int(spec.seed)
    scenario.arbiter.strategy = spec.strategy
    scenario.task.grasp_sensitivity = float(spec.sensitivity)
    scenario.task.seconds_per_trial = float(spec.duration)
    ValidateScenario(scenario)
    for text in spec.overrides:
        LoadScenario(data=text)   # names the field of a bad override
        try:
            scenario = yaml_load_typed(schema=Scenario, data=text,
                                       defaults=scenario)
        except (RuntimeError, TypeError, ValueError) as error:
            raise ScenarioError(f"override {text!r}: {error}") from error
        ValidateScenario(scenario)
    return scenario


def _decision_times(log) -> np.ndarray:
    return np.array([d["decision_time"] for d in log.of_kind("decision")],
                    float)


def run_one(spec: TrialSpec, base_scenario_yaml: str = "",
            log_dir: str | None = None) -> dict:
    """Runs one spec in this process; returns its row. Never raises: a
    failure gives a row with status "error" and the message."""
    row = {**dc.asdict(spec), "overrides": json.dumps(list(spec.overrides)),
           "spec_id": spec.key(base_scenario_yaml), "status": "ok",
           "error": ""}
    start = time.perf_counter()
    try:
        from gazedrake.trial import RunTrial
        result = RunTrial(build_scenario(spec, base_scenario_yaml))
        summary, log = result.summary, result.station.log
        times = _decision_times(log)
        row.update(
            objects_placed=summary["objects_placed"],
            objects_spawned=summary["objects_spawned"],
            objects_dropped=summary["objects_dropped"],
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
        if log_dir:
            path = Path(log_dir) / f"{row['spec_id']}.json.gz"
            path.parent.mkdir(parents=True, exist_ok=True)
            with gzip.open(path, "wt") as stream:
                json.dump({"spec": dc.asdict(spec), "summary": summary,
                           "events": log.events}, stream)
    except Exception as error:   # recorded, never raised: see docstring
        row["status"] = "error"
        message = " ".join(f"{type(error).__name__}: {error}".split())
        tail = traceback.extract_tb(error.__traceback__)[-1:]
        where = f" [{Path(tail[0].filename).name}:{tail[0].lineno}]" \
            if tail else ""
        row["error"] = (message + where)[:500]
    row["wall_time"] = time.perf_counter() - start
    return row


def _worker_init():
    for name in _THREAD_VARIABLES:
        os.environ[name] = "1"


@contextlib.contextmanager
def _single_threaded_children():
    """Workers inherit the environment at spawn, before numpy loads."""
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    os.environ.update({name: "1" for name in _THREAD_VARIABLES})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def read_rows(path) -> list[dict]:
    """The rows of a results CSV, with numbers as numbers (None: empty)."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as stream:
        return [_typed(row) for row in csv.DictReader(stream)]


def _typed(row: dict) -> dict:
    out = {}
    for key, value in row.items():
        if value in ("", None) and key not in ("error", "factor", "level"):
            out[key] = None if key not in ("overrides",) else "[]"
        elif key in _INT_COLUMNS:
            out[key] = int(float(value))
        elif key in _FLOAT_COLUMNS:
            out[key] = float(value)
        else:
            out[key] = value if value is not None else ""
    return out


class _CsvSink:
    def __init__(self, path: Path):
        self._path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        new = not path.exists() or path.stat().st_size == 0
        self._stream = path.open("a", newline="")
        self._writer = csv.DictWriter(self._stream, fieldnames=COLUMNS,
                                      extrasaction="ignore")
        if new:
            self._writer.writeheader()
            self._stream.flush()

    def write(self, row: dict):
        self._writer.writerow({k: ("" if row.get(k) is None else row[k])
                               for k in COLUMNS})
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def close(self):
        self._stream.close()


def _drop_failed(path: Path):
    rows = [r for r in read_rows(path) if r["status"] == "ok"]
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=COLUMNS,
                                extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row[k])
                             for k in COLUMNS})


def run_trials(specs, base_scenario_yaml: str = "", workers: int = 1,
               progress: bool = True, csv_path=None, log_dir=None,
               retry_failed: bool = False, tasks_per_worker: int = 20,
               ) -> list[dict]:
    """Runs ``specs`` in ``workers`` spawned processes and returns one row
    per spec, in the order of ``specs``.

    Each worker builds its own diagram from ``base_scenario_yaml`` (text,
    since the Scenario does not pickle) and the spec. With ``csv_path``,
    rows are appended as they finish, and specs already in the file (same
    spec and base scenario) are not run again; ``retry_failed`` first
    removes the file's error rows so that those specs run again. A trial
    that raises gives an error row; a worker process that dies is retried
    once and then recorded as an error. ``log_dir``, if given, receives
    each trial's event log as ``<spec_id>.json.gz``.

    A pool runs at most ``workers * tasks_per_worker`` trials and is then
    replaced by a fresh one, so that no worker builds too many diagrams
    (Python systems leak a little). ``max_tasks_per_child`` would do this,
    but it deadlocks on CPython 3.11-3.13 (python/cpython#115634).
    """
    from tqdm import tqdm

    specs = list(specs)
    keys = [spec.key(base_scenario_yaml) for spec in specs]
    done = {}
    sink = None
    if csv_path is not None:
        csv_path = Path(csv_path)
        if retry_failed and csv_path.exists():
            _drop_failed(csv_path)
        done = {row["spec_id"]: row for row in read_rows(csv_path)}
        sink = _CsvSink(csv_path)
    todo = {}
    for spec, key in zip(specs, keys):
        if key not in done and key not in todo:
            todo[key] = spec
    results = dict(done)
    bar = tqdm(total=len(todo), unit="trial", disable=not progress,
               dynamic_ncols=True)
    crashes = {}
    chunk = max(1, int(workers)) * max(1, int(tasks_per_worker))
    try:
        while todo:
            batch = dict(list(todo.items())[:chunk])
            _run_pool(batch, base_scenario_yaml, workers, log_dir,
                      results, sink, bar, crashes)
            for key in [k for k in todo if k in results]:
                del todo[key]
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return [results[key] for key in keys]


def _run_marked(spec, base_yaml, log_dir, marker_dir):
    """``run_one`` in a worker, leaving a marker file while it runs so
    that the parent can tell which spec a dead worker was running."""
    marker = Path(marker_dir) / spec.key(base_yaml)
    marker.touch()
    row = run_one(spec, base_yaml, log_dir)
    marker.unlink(missing_ok=True)
    return row


def _run_pool(todo, base_yaml, workers, log_dir, results, sink, bar,
              crashes):
    """Runs what ``todo`` holds (removing each finished spec) until done or
    the pool breaks."""
    context = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="gazedrake-running-") as markers, \
            _single_threaded_children(), cf.ProcessPoolExecutor(
                max_workers=max(1, int(workers)), mp_context=context,
                initializer=_worker_init) as pool:
        futures = {pool.submit(_run_marked, spec, base_yaml,
                               None if log_dir is None else str(log_dir),
                               markers): key for key, spec in todo.items()}
        broken = False
        for future in cf.as_completed(futures):
            try:
                row = future.result()
            except cf.process.BrokenProcessPool:
                broken = True
                break
            _finish(futures[future], row, todo, results, sink, bar)
        if broken:
            pool.shutdown(wait=True, cancel_futures=True)
            _after_crash(futures, todo, results, sink, bar, crashes,
                         Path(markers))


def _finish(key, row, todo, results, sink, bar):
    results[key] = row
    todo.pop(key, None)
    if sink is not None:
        sink.write(row)
    bar.set_postfix_str(f"{row['condition']} {row['sensitivity']:g} "
                        f"{row['level']} -> {row.get('objects_placed')}",
                        refresh=False)
    bar.update(1)


def _after_crash(futures, todo, results, sink, bar, crashes, markers):
    """A worker died: finished futures keep their rows; the specs that were
    running (their marker files remain) are charged a crash, and a spec
    with two crashes becomes an error row. The rest run again."""
    for future, key in futures.items():
        if key in todo and future.done() and not future.cancelled() \
                and future.exception() is None:
            _finish(key, future.result(), todo, results, sink, bar)
    dead = [m.name for m in markers.iterdir() if m.name in todo]
    for key in dead or list(todo):   # no marker: the pool died at start
        crashes[key] = crashes.get(key, 0) + 1
        if crashes[key] >= 2:
            spec = todo[key]
            row = {**dc.asdict(spec),
                   "overrides": json.dumps(list(spec.overrides)),
                   "spec_id": key, "status": "error",
                   "error": "worker process died (twice)"}
            _finish(key, row, todo, results, sink, bar)


# --- statistics ----------------------------------------------------------

GROUP_FIELDS = ("factor", "level", "sensitivity", "condition")


def _ok(rows):
    return [r for r in rows if r.get("status", "ok") == "ok"]


def mean_ci(values, confidence: float = 0.95) -> dict:
    """Mean, sample std and the t-distribution confidence interval."""
    x = np.asarray(values, float)
    n = len(x)
    mean = float(np.mean(x)) if n else float("nan")
    std = float(np.std(x, ddof=1)) if n > 1 else float("nan")
    half = (float(scipy_stats.t.ppf(0.5 + confidence / 2, n - 1)
                  * std / math.sqrt(n)) if n > 1 else float("nan"))
    return {"n": n, "mean": mean, "std": std, "ci_half_width": half,
            "ci_low": mean - half, "ci_high": mean + half}


def _groups(rows, fields):
    groups = {}
    for row in rows:
        groups.setdefault(tuple(row.get(f, "") for f in fields),
                          []).append(row)
    return groups


def _level_order(level):
    try:
        return (0, float(level), "")
    except (TypeError, ValueError):
        order = {"zero": -2.0, "measured": -1.0}
        return (0, order[level], "") if level in order else (1, 0.0,
                                                             str(level))


def _condition_order(conditions):
    known = list(PAPER_STRATEGIES + EXTRA_STRATEGIES) + [ORACLE_CONDITION]
    return sorted(conditions, key=lambda c: (known.index(c) if c in known
                                             else len(known), c))


def condition_stats(rows, value: str = "objects_placed",
                    confidence: float = 0.95) -> list[dict]:
    """Per (factor, level, sensitivity, condition): the statistics of
    ``value``, plus the mean fixations, failed grasps and decisions, the
    median over trials of each trial's median and p95 decision time, and
    the number of error rows."""
    errors = _groups([r for r in rows if r.get("status") == "error"],
                     GROUP_FIELDS)
    out = []
    for key, group in _groups(_ok(rows), GROUP_FIELDS).items():
        entry = dict(zip(GROUP_FIELDS, key))
        entry.update(mean_ci([r[value] for r in group], confidence))
        for name in ("fixations", "grasps_failed", "decisions",
                     "objects_spawned", "objects_dropped"):
            entry[f"mean_{name}"] = float(np.mean([r[name] for r in group]))
        for name in ("decision_time_median", "decision_time_p95"):
            entry[name] = float(np.nanmedian([r[name] for r in group]))
        entry["errors"] = len(errors.pop(key, []))
        out.append(entry)
    for key, group in errors.items():   # conditions with no good trial
        out.append({**dict(zip(GROUP_FIELDS, key)), **mean_ci([]),
                    "errors": len(group)})
    return sort_stats(out)


def sort_stats(entries):
    conditions = _condition_order({e["condition"] for e in entries})
    return sorted(entries, key=lambda e: (
        e["factor"], _level_order(e["level"]), e["sensitivity"],
        conditions.index(e["condition"])))


def welch_tests(rows, reference: str = "reward",
                value: str = "objects_placed") -> list[dict]:
    """Two-tailed unpaired Welch t-tests of ``reference`` against every
    other condition, within each (factor, level, sensitivity)."""
    out = []
    for key, group in _groups(_ok(rows), GROUP_FIELDS[:3]).items():
        by_condition = _groups(group, ("condition",))
        if (reference,) not in by_condition:
            continue
        a = np.array([r[value] for r in by_condition[(reference,)]], float)
        for (condition,), others in by_condition.items():
            if condition == reference:
                continue
            b = np.array([r[value] for r in others], float)
            if len(a) > 1 and len(b) > 1:
                with warnings.catch_warnings():   # constant samples
                    warnings.simplefilter("ignore", RuntimeWarning)
                    test = scipy_stats.ttest_ind(a, b, equal_var=False)
                t, p = float(test.statistic), float(test.pvalue)
            else:
                t = p = float("nan")
            out.append({**dict(zip(GROUP_FIELDS[:3], key)),
                        "reference": reference, "condition": condition,
                        "n_reference": len(a), "n_other": len(b),
                        "mean_difference": float(a.mean() - b.mean()),
                        "t": t, "p": p})
    conditions = _condition_order({e["condition"] for e in out})
    return sorted(out, key=lambda e: (e["factor"], _level_order(e["level"]),
                                      e["sensitivity"],
                                      conditions.index(e["condition"])))


def _number(value, digits=2):
    return "n/a" if value is None or not np.isfinite(value) \
        else f"{value:.{digits}f}"


def _p_text(p):
    if p is None or not np.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def markdown_table(stats) -> str:
    """The per-condition table (objects placed: mean ± 95% CI half width,
    std, CI; then fixations, failed grasps, decision times)."""
    sweep = any(e["factor"] for e in stats)
    head = (["factor", "level"] if sweep else []) + [
        "sensitivity (cm)", "condition", "n", "placed mean ± 95% CI",
        "std", "95% CI", "fixations", "failed grasps",
        "decision time median (ms)", "decision time p95 (ms)", "errors"]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" for _ in head) + "|"]
    for e in stats:
        cells = ([e["factor"], e["level"]] if sweep else []) + [
            f"{e['sensitivity'] * 100:g}", e["condition"], str(e["n"]),
            f"{_number(e['mean'])} ± {_number(e['ci_half_width'])}",
            _number(e["std"]),
            f"[{_number(e['ci_low'])}, {_number(e['ci_high'])}]",
            _number(e.get("mean_fixations"), 1),
            _number(e.get("mean_grasps_failed"), 1),
            _number(_ms(e.get("decision_time_median")), 2),
            _number(_ms(e.get("decision_time_p95")), 2),
            str(e.get("errors", 0))]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _ms(seconds):
    return None if seconds is None else seconds * 1000.0


def markdown_tests(tests) -> str:
    """The t-test table."""
    sweep = any(e["factor"] for e in tests)
    head = (["factor", "level"] if sweep else []) + [
        "sensitivity (cm)", "comparison", "n", "mean difference", "t",
        "p (two-tailed Welch)"]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" for _ in head) + "|"]
    for e in tests:
        cells = ([e["factor"], e["level"]] if sweep else []) + [
            f"{e['sensitivity'] * 100:g}",
            f"{e['reference']} vs {e['condition']}",
            f"{e['n_reference']}/{e['n_other']}",
            _number(e["mean_difference"]), _number(e["t"]),
            _p_text(e["p"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_report(rows, title: str = "Objects placed",
                    reference: str = "reward",
                    value: str = "objects_placed") -> str:
    """The Markdown summary of a study: the per-condition table, the
    t-tests and any errors."""
    stats = condition_stats(rows, value)
    tests = welch_tests(rows, reference, value)
    parts = [f"# {title}", "",
             f"{len(_ok(rows))} trials ok, "
             f"{len(rows) - len(_ok(rows))} failed.", "",
             markdown_table(stats), ""]
    if tests:
        parts += [f"## Two-tailed unpaired Welch t-tests, {reference} vs "
                  "each other condition", "", markdown_tests(tests), ""]
    failed = [r for r in rows if r.get("status") == "error"]
    if failed:
        parts += ["## Errors", ""] + [
            f"- {r['condition']} {r['sensitivity']:g} seed {r['seed']}"
            f"{' ' + r['level'] if r.get('level') else ''}: {r['error']}"
            for r in failed] + [""]
    return "\n".join(parts)


def write_markdown(rows, path, **kwargs) -> str:
    """Writes ``markdown_report(rows, **kwargs)`` to ``path``; returns it."""
    text = markdown_report(rows, **kwargs)
    Path(path).write_text(text)
    return text
