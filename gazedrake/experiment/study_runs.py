"""Runs a registered study (``study_registry``) into its output folder and
writes its reports; checks a study's scenarios and observation models
before any trial runs."""

import dataclasses as dc
import subprocess
import sys
import time
from pathlib import Path

from gazedrake.experiment.report import markdown_report
from gazedrake.experiment.runner import run_trials
from gazedrake.experiment.specs import build_scenario
from gazedrake.experiment.statistics import condition_stats
from gazedrake.experiment.studies import fov_y_degrees
from gazedrake.experiment.study_registry import Study, StudyRequest
from gazedrake.output_files import write_whole
from gazedrake.scenario import (
    REPOSITORY_ROOT,
    LoadScenario,
    RepositoryPath,
    learn_model_command,
    learnt_setting,
    observation_model_file,
)


@dc.dataclass(frozen=True)
class RunSettings:
    """How a study's trials run (the script's runner flags)."""

    workers: int = 1
    scheduler: str | None = None
    """None: local worker processes; "inline": one after another in this
    process; "local" or an address: Dask (``runner.run_trials``)."""
    progress: bool = True
    keep_logs: bool = True
    retry_failed: bool = False

    def where(self, n_trials: int) -> str:
        workers = min(self.workers, n_trials)
        if self.scheduler is None:
            return f"{workers} workers"
        if self.scheduler == "inline":
            return "this process"
        if self.scheduler == "local":
            return f"a Dask cluster of {workers} workers"
        return f"Dask at {self.scheduler}"


def study_specs(study: Study, request: StudyRequest, base_yaml: str) -> list:
    """The trials ``study`` runs for ``request`` on the base scenario ``base_yaml``."""
    return study.specs(request, lambda: fov_y_degrees(LoadScenario(data=base_yaml).camera))


def default_output(study: Study) -> Path:
    """out/experiments/<its output folder>."""
    return Path("out/experiments") / (study.output_name or study.name)


def missing_models(specs, base_yaml) -> dict:
    """path -> LearntSetting of the observation models the specs' scenarios
    name that do not exist (a model that exists but was learnt for another
    setting is refused later, by the scenario check)."""
    missing = {}
    for overrides in dict.fromkeys(spec.overrides for spec in specs):
        spec = next(s for s in specs if s.overrides == overrides)
        scenario = build_scenario(spec, base_yaml, check_files=False)
        path = observation_model_file(scenario.perception)
        if not RepositoryPath(path).exists():
            missing[path] = learnt_setting(scenario)
    return missing


def learn_models(missing: dict, workers: int) -> str | None:
    """Learns the ``missing`` models one after the other (each on
    ``workers`` processes); the error of the first that fails, else None."""
    if not missing:
        print("every observation model of the study exists")
    for path, setting in missing.items():
        command = [sys.executable] + learn_model_command(setting, path, workers)
        print(" ".join(command[1:]), flush=True)
        if subprocess.run(command, cwd=REPOSITORY_ROOT).returncode != 0:
            return f"learning {path} ({setting.describe()}) failed"
    return None


def check_scenarios(specs, base_yaml) -> None:
    """Builds the Scenario of every distinct set of overrides, so that a
    bad level or override stops the study before any trial runs
    (``ScenarioError``). (The geometry the arms must reach and the
    diagram's build are checked on the base scenario: no study changes
    the workspace or the camera's kind.)"""
    seen = set()
    for spec in specs:
        if (spec.strategy, spec.sensitivity, spec.overrides) not in seen:
            seen.add((spec.strategy, spec.sensitivity, spec.overrides))
            build_scenario(spec, base_yaml)


def run_study(study: Study, request: StudyRequest, settings: RunSettings, base_yaml: str,
              output: Path) -> tuple[str, list[dict]]:
    """Runs ``study`` into ``output``; returns its Markdown report and rows."""
    write_whole(output / "base_scenario.yaml", base_yaml)
    specs = study_specs(study, request, base_yaml)
    where = settings.where(len(specs))
    print(f"{study.name}: {len(specs)} trials of {request.duration:g} s on {where} -> {output}", flush=True)
    start = time.perf_counter()
    rows = run_trials(specs, base_yaml, workers=settings.workers, progress=settings.progress,
                      csv_path=output / "results.csv", log_dir=output / "logs" if settings.keep_logs else None,
                      retry_failed=settings.retry_failed, scheduler=settings.scheduler)
    wall = time.perf_counter() - start
    trials = trials_per_condition(rows)
    report = markdown_report(rows, title=f"{study.name}: {trials} trials of {request.duration:g} s per condition",
                             focal=study.focal)
    report += (f"\nWall time of this run: {wall:.0f} s on {where} ({len(specs)} trials in the study; "
               "trials already in results.csv were not run again).\n")
    write_whole(output / study.summary_name, report)
    if study.write_results is not None:
        print(f"wrote the result files into {study.write_results(rows, request, output, trials)}")
    elif study.figure is not None and trials:
        print(f"wrote {study.figure(rows, request, output, trials)}")
    print(f"wrote {output / 'results.csv'} and {output / study.summary_name}")
    print(f"wall time {wall:.0f} s")
    return report, rows


def trials_per_condition(rows) -> int:
    """The most trials any condition of ``rows`` has (0: none)."""
    return max((e["n"] for e in condition_stats(rows)), default=0)


def rewrite_results(study: Study, request: StudyRequest, rows: list[dict]) -> Path:
    """Rewrites ``study``'s result files from ``rows`` (the results.csv of
    its results folder), running nothing; returns the folder."""
    request = dc.replace(request, duration=max(r["duration"] for r in rows))
    return study.write_results(rows, request, None, trials_per_condition(rows))
