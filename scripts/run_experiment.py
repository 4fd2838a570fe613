"""Runs a study of many trials in parallel and summarises it.

Usage:
    python scripts/run_experiment.py
        --study fig5|map|hand_eye|goals|paper|noise|fov|decision_time|all
        [--trials N] [--duration S] [--workers W] [--scheduler ADDRESS]
        [--output DIR] [--results DIR] [--seed N]
        [--extra-strategies NAME ...] [--no-oracle] [--sensitivities M ...]
        [--strategies NAME ...] [--values V ...] [--decision-times MODE ...]
        [--fovs DEG ...] [--noises F ...] [--detector NAME]
        [--learn-models] [--scenario FILE] [--set YAML] [--retry-failed]
        [--no-logs] [--report-only] [--more-workers-than-cores]

The studies of the paper's results (issue 9), each one command whose small
result files (summary.md, figures, per-trial CSV) go to --results (default
results/<study>):
    fig5           Fig. 5: 15 trials of 300 s at 1 and 2 cm for every gaze
                   strategy the scenario offers (reward, random,
                   round_robin, static, uncertainty, reward_uncertainty,
                   full_information) and oracle perception, under each
                   --decision-times condition (default: zero, and the
                   scenario's deterministic per-strategy charge, or
                   "measured" while it has none). Trial k of every
                   condition has seed SEED + k.
    map            where reward helps: reward, random and round_robin over
                   --fovs (default 0.6, 0.8, 1, 1.2 times the scenario's
                   field of view) x --sensitivities (0.5, 1, 2 cm) x
                   --noises (0.5, 1, 2), 10 trials per cell, with the
                   --detector (default projection) and its observation
                   model learnt at each cell's field of view and noise
                   (--learn-models learns the missing ones and exits).
    hand_eye       gaze arrival and departure at each reach target against
                   the hand's arrival and the grasp's end, from the event
                   logs of the fig5 trials (runs any fig5 trial missing
                   from its output folder, default out/experiments/fig5).
    goals          arms that choose among goals (issue 19): reward,
                   reward_horizon, sprague_ballard, random and round_robin
                   (or --strategies) x goal choice nearest and value x both
                   arms and the right arm alone (the left at rest) x 1 and
                   2 cm, 15 trials of 300 s each, at the scenario's
                   deterministic per-strategy decision time; its summary
                   also tests each strategy's value-chosen goals against
                   its nearest ones.

Other studies (their files stay in the output folder):
    paper          the paper's comparison (section III, Fig. 5): reward,
                   random and round_robin (plus --extra-strategies), plus
                   ground-truth perception ("oracle") as an upper bound, at
                   1 and 2 cm grasp sensitivity, --trials trials of 300 s.
    noise          perception.observation_noise sweep.
    fov            camera vertical field of view sweep (degrees).
    decision_time  arbiter decision time: zero, measured, fixed seconds.
    all            paper, noise, fov and decision_time, into DIR/<study>.

Trials run in --workers local processes, or as tasks of a Dask scheduler
(--scheduler tcp://HOST:PORT), or of a Dask cluster of --workers processes
started on this machine (--scheduler local). No more processes start than
there are trials left to run; more than this machine's cores needs
--more-workers-than-cores. A flag the chosen study does not use is refused.
One study at a time writes an output folder: a second one started there
while the first runs is refused (exit code 2).

Writes into the output folder (default out/experiments/<study>):
results.csv (one row per trial, appended as trials finish; re-running the
same command resumes; a results.csv that is not one, such as another
file's or a folder, is moved aside to results.csv.unreadable and the study
starts clean), summary.md (per-condition table, Welch and paired
tests of reward against every other condition, each p beside its
Holm-corrected p over the study's family), a figure (paper: objects
placed per strategy grouped by sensitivity, as Fig. 5; sweeps: objects
placed against the swept value), logs/ (each trial's event log, gzipped
JSON) and base_scenario.yaml. Prints the Markdown table at the end.
--report-only (fig5, map, goals) rewrites the result files from the results.csv
in --results without running a trial.

Exit codes: 0 done; 1 every trial of a study failed; 2 a bad argument or
scenario value (one line); 3 an internal error (a bug: a traceback, then one
line); 4 an output could not be written (a full disk: one line, no
half-written file left); 130 stopped by Ctrl-C or SIGTERM (finished trials
are kept: run the same command again to resume).
"""

import argparse
import contextlib
import math
import os
import sys
import time
from pathlib import Path

from gazedrake import experiment as ex
from gazedrake.command_line import (
    EXIT_ALL_FAILED,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    OneLineParser,
    bounded,
    output_path,
    run_main,
)
from gazedrake.decision.strategies import STRATEGY_NAMES
from gazedrake.experiment import specs as study_specs
from gazedrake.experiment import studies
from gazedrake.experiment.figures import plot_paper, plot_sweep
from gazedrake.experiment.results_file import UnreadableResults
from gazedrake.experiment.specs import DECISION_TIME_MODES
from gazedrake.experiment.statistics import family_tests
from gazedrake.output_files import FolderLock, FolderLocked, write_whole
from gazedrake.perception.detectors import detector_names
from gazedrake.scenario import (
    DEFAULT_SCENARIO_FILE,
    MAX_TRIAL_SECONDS,
    REPOSITORY_ROOT,
    LoadScenario,
    RepositoryPath,
    ScenarioError,
    ScenarioToYaml,
    field_range,
    learn_model_command,
    learnt_setting,
)
from gazedrake.trial import CheckScenarioRuns

RESULT_STUDIES = ("fig5", "map", "hand_eye", "goals")
"""The studies whose small result files go to --results."""
STUDIES = ("paper", "noise", "fov", "decision_time")
"""The studies "all" runs."""
DEFAULT_TRIALS = {"map": 10}
"""Trials per condition where a study's default is not the paper's 15."""
SWEEP_FACTORS = {"noise": "observation noise scale",
                 "fov": "vertical field of view (degrees)",
                 "decision_time": "decision time (s per decision)"}
MAX_TRIALS = 10_000
"""Trials per condition: the paper runs 15; 10,000 x 300 s is a week of a
2-core machine per condition."""

STUDY_FLAGS = {
    "extra_strategies": ("paper", "all"),
    "no_oracle": ("paper", "fig5", "hand_eye", "all"),
    "values": ("noise", "fov", "decision_time", "all"),
    "decision_times": ("fig5", "hand_eye"),
    "fovs": ("map",), "noises": ("map",), "detector": ("map",),
    "results": RESULT_STUDIES,
    "report_only": ("fig5", "map", "goals"),
}
"""The flags only some studies use, and those studies; any other study
refuses them (a flag ignored without a word would mislead)."""


def _parser():
    parser = OneLineParser(
        prog="run_experiment.py", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", required=True,
                        choices=RESULT_STUDIES + STUDIES + ("all",))
    parser.add_argument("--trials", type=bounded(int, 1, MAX_TRIALS),
                        help="trials per condition (default 15, as the "
                        f"paper; map 10; at most {MAX_TRIALS:,})")
    parser.add_argument("--duration", type=float, default=300.0,
                        help="simulated seconds per trial (default 300; at "
                        f"most {MAX_TRIAL_SECONDS:g})")
    parser.add_argument("--workers", type=int, default=os.cpu_count(),
                        help="worker processes (default: all cores; with "
                        "--scheduler local, the cluster's workers); never "
                        "more than the trials left to run")
    parser.add_argument("--more-workers-than-cores", action="store_true",
                        help="allow --workers beyond this machine's "
                        f"{os.cpu_count()} cores")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the trials on the Dask scheduler at "
                        "ADDRESS (e.g. tcp://10.0.0.1:8786), or 'local' "
                        "for a Dask cluster of --workers processes here")
    parser.add_argument("--output", type=output_path,
                        help="output folder (default out/experiments/"
                        "<study>)")
    parser.add_argument("--seed", type=int, default=0,
                        help="base seed: trial i has seed SEED + i")
    parser.add_argument("--extra-strategies", nargs="*", default=[],
                        choices=STRATEGY_NAMES, metavar="NAME",
                        help="more strategies for the paper study, e.g. "
                        "uncertainty reward_uncertainty full_information")
    parser.add_argument("--no-oracle", action="store_true",
                        help="paper or fig5 study without the oracle "
                        "condition")
    parser.add_argument("--strategies", nargs="+", choices=STRATEGY_NAMES,
                        metavar="NAME",
                        help="strategies of a sweep or map (default reward "
                        "random round_robin), or a subset of fig5's or "
                        "goals'")
    parser.add_argument("--sensitivities", nargs="+",
                        type=bounded(float, *field_range("task.grasp_sensitivity")[:2]),
                        metavar="M", help="grasp sensitivities in m "
                        "(default: 0.01 0.02 for paper, 0.01 for sweeps; "
                        "the range of task.grasp_sensitivity)")
    parser.add_argument("--values", nargs="+", metavar="V",
                        help="levels of a sweep (default: noise "
                        f"{' '.join(map(str, ex.DEFAULT_NOISE_VALUES))}; "
                        f"fov {' '.join(map(str, ex.DEFAULT_FOV_VALUES))}; "
                        "decision_time "
                        f"{' '.join(ex.DEFAULT_DECISION_TIMES)})")
    parser.add_argument("--decision-times", nargs="+", metavar="MODE",
                        help="fig5/hand_eye decision-time conditions: "
                        "modes (zero, measured, or one the scenario adds) "
                        "or seconds per decision (default: zero and "
                        f"{study_specs.fig5_decision_times()[1]})")
    parser.add_argument("--fovs", nargs="+", type=float, metavar="DEG",
                        help="map: vertical fields of view in degrees")
    parser.add_argument("--noises", nargs="+", type=float, metavar="F",
                        help="map: observation noise scales (default "
                        + " ".join(map(str, study_specs.DEFAULT_MAP_NOISES))
                        + ")")
    parser.add_argument("--detector", choices=detector_names(),
                        help="map: the detector (default "
                        f"{study_specs.MAP_DETECTOR})")
    parser.add_argument("--learn-models", action="store_true",
                        help="learn the observation models the study's "
                        "cells lack (each learnt at its cell's detector, "
                        "field of view and noise), then exit")
    parser.add_argument("--results", type=output_path,
                        help="fig5/map/hand_eye: folder of the small result "
                        "files (default results/<study>)")
    parser.add_argument("--scenario", type=Path,
                        default=DEFAULT_SCENARIO_FILE,
                        help="base scenario YAML (default: the paper's)")
    parser.add_argument("--set", dest="overrides",
                        help="YAML applied on top of the base scenario")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the trials that failed last time")
    parser.add_argument("--no-logs", action="store_true",
                        help="do not keep each trial's event log")
    parser.add_argument("--report-only", action="store_true",
                        help="fig5/map/goals: rewrite the result files from the "
                        "results.csv in --results (default results/<study>) "
                        "without running any trial")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def _arguments(argv):
    parser = _parser()
    if not argv:
        parser.print_usage(sys.stderr)
        parser.exit(EXIT_USAGE)
    args = parser.parse_args(argv)
    if args.trials is None:
        args.trials = DEFAULT_TRIALS.get(args.study, 15)
    if args.trials < 1:
        parser.error(f"--trials must be at least 1, got {args.trials}")
    if not (math.isfinite(args.duration)
            and 0 < args.duration <= MAX_TRIAL_SECONDS):
        parser.error("--duration must be a positive number of seconds, at "
                     f"most {MAX_TRIAL_SECONDS:g}, got {args.duration}")
    _check_workers(parser, args)
    if args.seed < 0:
        parser.error(f"--seed must be non-negative, got {args.seed}")
    _refuse_unused_flags(parser, args)
    for name in ("fovs", "noises"):
        for value in getattr(args, name) or ():
            if not (math.isfinite(value) and value >= 0
                    and (value > 0 or name == "noises")):
                parser.error(f"--{name} must be positive numbers, got "
                             f"{value}")
    if args.study == "hand_eye" and args.no_logs:
        parser.error("--no-logs: the hand_eye study reads the trial logs")
    args.levels = {}
    chosen = STUDIES if args.study == "all" else (args.study,)
    for study in [s for s in chosen if s in STUDIES[1:] and args.values]:
        try:
            args.levels[study] = _levels(study, args.values)
        except ValueError as error:
            parser.error(f"--values for the {study} study: {error}")
    return args


def _check_workers(parser, args):
    """At least one worker; more than the cores only when asked for."""
    if args.workers is None or args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    cores = os.cpu_count() or 1
    if args.workers > cores and not args.more_workers_than_cores and (
            args.scheduler in (None, "local")):
        parser.error(f"--workers {args.workers} is more than this "
                     f"machine's {cores} cores; add "
                     "--more-workers-than-cores if that is meant")


def _refuse_unused_flags(parser, args):
    """One line for the first flag given that the study does not use."""
    defaults = _parser()
    for name, studies_using in STUDY_FLAGS.items():
        given = getattr(args, name) != defaults.get_default(name)
        if given and args.study not in studies_using:
            flag = "--" + name.replace("_", "-")
            parser.error(f"{flag}: the {args.study} study does not use it "
                         f"(only {', '.join(studies_using)})")


def _levels(study, values):
    """The --values of a sweep as its levels; ValueError names a bad one."""
    levels = []
    for text in values:
        if study == "decision_time" and text in DECISION_TIME_MODES:
            levels.append(text)
            continue
        try:
            number = float(text)
        except ValueError:
            number = math.nan
        if not math.isfinite(number) or number < 0:
            expected = " or ".join(DECISION_TIME_MODES) + " or seconds" \
                if study == "decision_time" else "numbers"
            raise ValueError(f"expected non-negative {expected}, got "
                             f"{text!r}")
        levels.append(text if study == "decision_time" else number)
    return levels


def _map_fovs(args, base_yaml):
    return tuple(args.fovs or study_specs.map_fovs(studies.fov_y_degrees(
        LoadScenario(data=base_yaml).camera)))


def _map_detector(args) -> str:
    return args.detector or study_specs.MAP_DETECTOR


def _map_noises(args):
    return tuple(args.noises or study_specs.DEFAULT_MAP_NOISES)


def _result_specs(study, args, base_yaml):
    if study == "map":
        grid = ex.ConditionGrid(
            strategies=tuple(args.strategies or ex.PAPER_STRATEGIES),
            sensitivities=tuple(args.sensitivities
                                or study_specs.DEFAULT_MAP_SENSITIVITIES),
            trials=args.trials, base_seed=args.seed,
            duration=args.duration)
        return grid.map(_map_fovs(args, base_yaml), _map_noises(args),
                        _map_detector(args))
    grid = ex.ConditionGrid(
        sensitivities=tuple(args.sensitivities or ex.PAPER_SENSITIVITIES),
        trials=args.trials, base_seed=args.seed, duration=args.duration)
    if study == "goals":
        return grid.goals(args.strategies)
    return grid.fig5(args.decision_times, args.strategies,
                     oracle=not args.no_oracle)


def _missing_models(specs, base_yaml) -> dict:
    """path -> LearntSetting of the observation models the specs' scenarios
    name that do not exist (a model that exists but was learnt for another
    setting is refused later, by the scenario check)."""
    missing = {}
    for overrides in dict.fromkeys(spec.overrides for spec in specs):
        spec = next(s for s in specs if s.overrides == overrides)
        scenario = ex.build_scenario(spec, base_yaml, check_files=False)
        path = scenario.perception.observation_model_file()
        if not RepositoryPath(path).exists():
            missing[path] = learnt_setting(scenario)
    return missing


def learn_models(specs, args, base_yaml) -> int:
    """Learns the observation models the study lacks, one after the other
    (each uses --workers processes)."""
    import subprocess
    missing = _missing_models(specs, base_yaml)
    if not missing:
        print("every observation model of the study exists")
    for path, setting in missing.items():
        command = [sys.executable] + learn_model_command(
            setting, path, args.workers)
        print(" ".join(command[1:]), flush=True)
        if subprocess.run(command, cwd=REPOSITORY_ROOT).returncode != 0:
            return _fail(f"learning {path} ({setting.describe()}) failed")
    return 0


def _specs(study, args, base_yaml=""):
    if study in RESULT_STUDIES:
        return _result_specs(study, args, base_yaml)
    sweep = study != "paper"
    sensitivities = tuple(args.sensitivities or (
        (0.01,) if sweep else ex.PAPER_SENSITIVITIES))
    if sweep:
        strategies = tuple(args.strategies or ex.PAPER_STRATEGIES)
    else:
        strategies = tuple(dict.fromkeys(
            (args.strategies or list(ex.PAPER_STRATEGIES))
            + list(args.extra_strategies)))
    grid = ex.ConditionGrid(strategies=strategies,
                            sensitivities=sensitivities, trials=args.trials,
                            base_seed=args.seed, duration=args.duration)
    if study == "paper":
        return grid.paper(oracle=not args.no_oracle)
    levels = args.levels.get(study)
    if study == "noise":
        return grid.noise(levels or ex.DEFAULT_NOISE_VALUES)
    if study == "fov":
        return grid.field_of_view(levels or ex.DEFAULT_FOV_VALUES)
    return grid.decision_time(levels or ex.DEFAULT_DECISION_TIMES)


def run_study(study, args, base_yaml, output: Path):
    """Runs one study into ``output``; returns its report and rows."""
    write_whole(output / "base_scenario.yaml", base_yaml)
    specs = _specs(study, args, base_yaml)
    workers = min(args.workers, len(specs))   # the runner starts no more
    where = (f"{workers} workers" if args.scheduler is None else
             f"a Dask cluster of {workers} workers"
             if args.scheduler == "local" else f"Dask at {args.scheduler}")
    print(f"{study}: {len(specs)} trials of {args.duration:g} s on "
          f"{where} -> {output}", flush=True)
    start = time.perf_counter()
    rows = ex.run_trials(specs, base_yaml, workers=args.workers,
                         progress=not args.no_progress,
                         csv_path=output / "results.csv",
                         log_dir=None if args.no_logs else output / "logs",
                         retry_failed=args.retry_failed,
                         scheduler=args.scheduler)
    wall = time.perf_counter() - start
    stats = ex.condition_stats(rows)
    trials = max(e["n"] for e in stats) if stats else 0
    title = (f"{study}: {trials} trials of {args.duration:g} s per "
             "condition")
    report = ex.markdown_report(rows, title=title)
    report += (f"\nWall time of this run: {wall:.0f} s on {where} "
               f"({len(specs)} trials in the study; trials already "
               "in results.csv were not run again).\n")
    summary_name = "summary_hand_eye.md" if study == "hand_eye" \
        else "summary.md"   # hand_eye shares the fig5 output folder
    write_whole(output / summary_name, report)
    if study in RESULT_STUDIES:
        _write_results(study, args, rows, output, trials)
    elif any(e["n"] for e in stats):
        if study == "paper":
            figure = output / "objects_placed.png"
            plot_paper(stats, family_tests(rows), figure,
                       f"Objects correctly placed ({trials} trials of "
                       f"{args.duration:g} s per bar)")
        else:
            figure = output / f"{study}_sweep.png"
            plot_sweep(stats, figure, SWEEP_FACTORS[study],
                       f"Objects placed vs {SWEEP_FACTORS[study]} "
                       f"({trials} trials of {args.duration:g} s per point)")
        print(f"wrote {figure}")
    print(f"wrote {output / 'results.csv'} and {output / summary_name}")
    print(f"wall time {wall:.0f} s")
    return report, rows


def _write_results(study, args, rows, output, trials):
    """The small result files of a fig5, map, hand_eye or goals study."""
    folder = args.results or Path("results") / study
    length = f"{trials} trials of {args.duration:g} s per condition"
    if study == "fig5":
        studies.write_fig5(rows, folder, f"Objects correctly placed "
                           f"({length})")
    elif study == "map":
        studies.write_map(rows, folder, f"Where reward-based gaze helps "
                          f"({length}, {_map_detector(args)} detector)")
    elif study == "goals":
        studies.write_goals(rows, folder, f"Arms that choose among goals "
                            f"({length})")
    else:
        studies.write_hand_eye(rows, output / "logs", folder,
                               f"Hand-eye timing ({length})")
    print(f"wrote the result files into {folder}")


def report_only(args) -> int:
    """Rewrites a fig5, map or goals study's result files from its results.csv,
    running nothing."""
    path = (args.results or Path("results") / args.study) / "results.csv"
    try:
        rows = ex.read_rows(path)
    except UnreadableResults as error:
        return _fail(f"--report-only: {path} {error}")
    if not rows:
        return _fail(f"--report-only: no trials in {path}")
    args.duration = max(r["duration"] for r in rows)
    trials = max(e["n"] for e in ex.condition_stats(rows))
    _write_results(args.study, args, rows, None, trials)
    return 0


def _check_scenarios(specs, base_yaml):
    """Builds the Scenario of every distinct set of overrides, so that a
    bad level or override stops the study before any trial runs. (The
    geometry the arms must reach and the diagram's build are checked on
    the base scenario: no study changes the workspace or the camera's
    kind.)"""
    seen = set()
    for spec in specs:
        if (spec.strategy, spec.sensitivity, spec.overrides) not in seen:
            seen.add((spec.strategy, spec.sensitivity, spec.overrides))
            ex.build_scenario(spec, base_yaml)


def _output_folder(study, args) -> Path:
    if args.output is None:
        return Path("out/experiments") / (
            "fig5" if study == "hand_eye" else study)
    return args.output / study if args.study == "all" else args.output


def _fail(message) -> int:
    print(f"run_experiment.py: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def main(argv=None) -> int:
    """The command line; every way it ends has its exit code (see the module
    docstring)."""
    return run_main(_main, sys.argv[1:] if argv is None else argv,
                    "run_experiment.py")


def _main(argv) -> int:
    args = _arguments(argv)
    if args.report_only:
        return report_only(args)
    try:
        base = LoadScenario(filename=args.scenario, data=args.overrides)
    except ScenarioError as error:
        return _fail(error)
    base_yaml = ScenarioToYaml(base)
    chosen = STUDIES if args.study == "all" else (args.study,)
    try:
        specs = [s for study in chosen for s in _specs(study, args, base_yaml)]
        if args.learn_models:
            return learn_models(specs, args, base_yaml)
        missing = _missing_models(specs, base_yaml)
        if missing:
            return _fail("no observation model " + ", ".join(
                f"{path} ({setting.describe()})"
                for path, setting in missing.items())
                + ": learn them with the same command and --learn-models")
        _check_scenarios(specs, base_yaml)
        CheckScenarioRuns(base)
    except ScenarioError as error:
        return _fail(error)
    outputs = {study: _output_folder(study, args) for study in chosen}
    for output in outputs.values():
        try:
            output.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            return _fail(f"--output {output}: {error.strerror or error}")
    with contextlib.ExitStack() as locks:
        try:
            for output in dict.fromkeys(outputs.values()):
                locks.enter_context(FolderLock(output))
        except FolderLocked as error:
            return _fail(f"--output {error}: another study is writing "
                         "there; wait for it to end or choose another "
                         "--output")
        return _run_studies(args, base_yaml, outputs)


def _run_studies(args, base_yaml, outputs) -> int:
    """Runs each study into its folder; prints the reports."""
    reports, all_failed = [], []
    try:
        for study, output in outputs.items():
            report, rows = run_study(study, args, base_yaml, output)
            reports.append(report)
            if rows and not any(r["status"] == "ok" for r in rows):
                all_failed.append(study)
    except ConnectionError as error:
        return _fail(f"--scheduler: {error}")
    except KeyboardInterrupt:
        print("\nstopped: finished trials are in results.csv; run the same "
              "command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print()
    print("\n\n".join(reports))
    if all_failed:
        print(f"error: every trial failed in {', '.join(all_failed)} (see "
              "summary.md)", file=sys.stderr)
        return EXIT_ALL_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
