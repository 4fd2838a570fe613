"""Runs a study of many trials in parallel and summarises it.

Usage (``gazedrake study`` takes the same arguments):
    python scripts/run_experiment.py
        --study fig5|map|hand_eye|goals|learnt|paper|noise|fov|decision_time|all
        [--trials N] [--duration S] [--workers W] [--scheduler ADDRESS]
        [--output DIR] [--results DIR] [--seed N]
        [--extra-strategies NAME ...] [--no-oracle] [--sensitivities M ...]
        [--strategies NAME ...] [--values V ...] [--decision-times MODE ...]
        [--fovs DEG ...] [--noises F ...] [--detector NAME]
        [--learn-models] [--scenario FILE] [--set YAML] [--retry-failed]
        [--no-logs] [--report-only] [--more-workers-than-cores]

The studies of the paper's results, each one command whose small
result files (summary.md, figures, per-trial CSV) go to --results (default
results/<study>):
    fig5           Fig. 5: 15 trials of 300 s at 1 and 2 cm for every gaze
                   strategy the registry marks for it (listed below) and
                   oracle perception, under each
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
                   (--learn-models learns the missing ones and exits),
                   at zero decision time.
    hand_eye       gaze arrival and departure at each reach target against
                   the hand's arrival and the grasp's end, from the event
                   logs of the fig5 trials (runs any fig5 trial missing
                   from its output folder, default out/experiments/fig5).
    goals          arms that choose among goals: reward,
                   reward_horizon, sprague_ballard, random and round_robin
                   (or --strategies) x goal choice nearest and value x both
                   arms and the right arm alone (the left at rest) x 1 and
                   2 cm, 15 trials of 300 s each, at the scenario's
                   deterministic per-strategy decision time; its summary
                   also tests each strategy's value-chosen goals against
                   its nearest ones.
    learnt         the learnt gaze policy, played as trained ("learnt")
                   and by its argmax ("learnt_greedy"), against reward,
                   reward_horizon, random and round_robin (or --strategies)
                   at 1 and 2 cm, 15 trials of 300 s, under zero decision
                   time and the paper's charge, with the projection
                   detector it was trained on; its family of tests is each
                   play against each of the others.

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
started on this machine (--scheduler local), or one after another in this
process (--scheduler inline). No more processes start than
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
--report-only (fig5, map, goals, learnt) rewrites the result files from the results.csv
in --results without running a trial.

Repeated --set texts apply in order (the later --set wins for a field both
give); a --set of what the study sets per trial (the seed, strategy,
sensitivity, duration, perception mode) is refused: use the study's flags.
Every seed (SEED + trial index) must lie in [0, 2**63 - 1], and no value
may be given twice to a flag of several values.
"""

import argparse
import contextlib
import math
import os
import sys
import textwrap
from pathlib import Path

from pydrake.common.yaml import yaml_load_data

from gazedrake.command_line import (
    EXIT_CODES_TEXT,
    EXIT_INTERRUPTED,
    EXIT_TRIAL_FAILED,
    EXIT_USAGE,
    STUDY_EXIT_CODE_TEXT,
    OneLineParser,
    bounded,
    input_path,
    output_path,
    run_main,
)
from gazedrake.decision.decision_time import DECISION_TIME_MODES
from gazedrake.decision.strategies import strategies_help, strategy_names
from gazedrake.experiment import specs as study_specs
from gazedrake.experiment import study_registry as registry
from gazedrake.experiment import study_runs
from gazedrake.experiment.results_file import UnreadableResults, damaged_lines, read_rows
from gazedrake.output_files import FolderLock, FolderLocked
from gazedrake.perception.detection.registry import detector_names
from gazedrake.scenario import (
    DEFAULT_SCENARIO_FILE,
    MAX_TRIAL_SECONDS,
    LoadScenario,
    ScenarioError,
    ScenarioToYaml,
    field_range,
)
from gazedrake.trial import CheckScenarioRuns

MAX_TRIALS = 10_000
"""Trials per condition: the paper runs 15; 10,000 x 300 s is a week of a
2-core machine per condition."""

MAX_SEED = 2**63 - 1
"""The largest seed of a trial (``random_seed``'s range)."""

SET_BY_THE_STUDY = {"random_seed": "--seed", "arbiter.strategy": "--strategies",
                    "task.grasp_sensitivity": "--sensitivities", "task.seconds_per_trial": "--duration",
                    "perception.mode": "the oracle condition, or --no-oracle"}
"""The scenario fields a study sets for each trial (the spec's), and the
flag that sets them: a --set of one would be overridden, or would run
something other than its rows' labels say."""

LIST_FLAGS = ("strategies", "extra_strategies", "sensitivities", "values", "decision_times", "fovs", "noises")
"""The flags of several values, none of which may be given twice."""

REQUEST_FIELDS = ("trials", "duration", "seed", "strategies", "extra_strategies", "no_oracle", "sensitivities",
                  "decision_times", "fovs", "noises", "detector", "results")
"""The arguments a ``study_registry.StudyRequest`` takes by the same name."""


def _parser(prog):
    parser = OneLineParser(
        prog=prog,
        description=__doc__ + "\n" + textwrap.fill(EXIT_CODES_TEXT, 79) + "\n" + textwrap.fill(STUDY_EXIT_CODE_TEXT, 79)
        + "\n\ngaze strategies:\n" + strategies_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", required=True, choices=registry.study_names())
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
                        "ADDRESS (e.g. tcp://10.0.0.1:8786), 'local' "
                        "for a Dask cluster of --workers processes here, or "
                        "'inline' for one trial after another in this "
                        "process")
    parser.add_argument("--output", type=output_path,
                        help="output folder (default out/experiments/"
                        "<study>)")
    parser.add_argument("--seed", type=int, default=0,
                        help="base seed: trial i has seed SEED + i")
    parser.add_argument("--extra-strategies", nargs="*", default=[],
                        choices=strategy_names(), metavar="NAME",
                        help="more strategies for the paper study, e.g. "
                        "uncertainty reward_uncertainty full_information")
    parser.add_argument("--no-oracle", action="store_true",
                        help="paper or fig5 study without the oracle "
                        "condition")
    parser.add_argument("--strategies", nargs="+", choices=strategy_names(),
                        metavar="NAME",
                        help="strategies of a sweep or map (default reward "
                        "random round_robin), or a subset of fig5's, "
                        "goals' or learnt's")
    parser.add_argument("--sensitivities", nargs="+",
                        type=bounded(float, *field_range("task.grasp_sensitivity")[:2]),
                        metavar="M", help="grasp sensitivities in m "
                        "(default: 0.01 0.02 for paper, 0.01 for sweeps; "
                        "the range of task.grasp_sensitivity)")
    parser.add_argument("--values", nargs="+", metavar="V",
                        help="levels of a sweep (default: noise "
                        f"{' '.join(map(str, study_specs.DEFAULT_NOISE_VALUES))}; "
                        f"fov {' '.join(map(str, study_specs.DEFAULT_FOV_VALUES))}; "
                        "decision_time "
                        f"{' '.join(study_specs.DEFAULT_DECISION_TIMES)})")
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
                        help="fig5/map/hand_eye/goals/learnt: folder of the small result "
                        "files (default results/<study>)")
    parser.add_argument("--scenario", type=input_path,
                        default=DEFAULT_SCENARIO_FILE,
                        help="base scenario YAML (default: the paper's)")
    parser.add_argument("--set", dest="overrides", action="append", metavar="YAML",
                        help="YAML applied on top of the base scenario; "
                        "repeated, each applies in order and the later "
                        "--set wins for a field both give")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the trials that failed last time")
    parser.add_argument("--no-logs", action="store_true",
                        help="do not keep each trial's event log")
    parser.add_argument("--report-only", action="store_true",
                        help="fig5/map/goals/learnt: rewrite the result files from the "
                        "results.csv in --results (default results/<study>) "
                        "without running any trial")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def _arguments(argv, prog):
    parser = _parser(prog)
    if not argv:
        parser.print_usage(sys.stderr)
        parser.exit(EXIT_USAGE)
    args = parser.parse_args(argv)
    if args.trials is None:
        args.trials = (15 if args.study == "all" else registry.study(args.study).default_trials)
    if not (math.isfinite(args.duration)
            and 0 < args.duration <= MAX_TRIAL_SECONDS):
        parser.error("--duration must be a positive number of seconds, at "
                     f"most {MAX_TRIAL_SECONDS:g}, got {args.duration}")
    _check_workers(parser, args)
    if args.seed < 0:
        parser.error(f"--seed must be non-negative, got {args.seed}")
    if args.seed + args.trials - 1 > MAX_SEED:
        parser.error(f"--seed {args.seed} with --trials {args.trials}: the last trial's seed "
                     f"{args.seed + args.trials - 1} is past 2**63 - 1")
    _refuse_unused_flags(parser, args)
    _refuse_repeated_values(parser, args)
    for name in ("fovs", "noises"):
        for value in getattr(args, name) or ():
            if not (math.isfinite(value) and value >= 0
                    and (value > 0 or name == "noises")):
                parser.error(f"--{name} must be positive numbers, got "
                             f"{value}")
    if args.study == "hand_eye" and args.no_logs:
        parser.error("--no-logs: the hand_eye study reads the trial logs")
    args.levels = {}
    for study in registry.chosen_studies(args.study):
        if args.values and study.name in registry.SWEEP_FACTORS:
            try:
                args.levels[study.name] = _levels(study.name, args.values)
            except ValueError as error:
                parser.error(f"--values for the {study.name} study: {error}")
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
    """One line for the first flag given that the study does not use (a
    flag ignored without a word would mislead)."""
    defaults = _parser(parser.prog)
    for name, studies_using in registry.flag_users().items():
        given = getattr(args, name) != defaults.get_default(name)
        if given and args.study not in studies_using:
            flag = "--" + name.replace("_", "-")
            parser.error(f"{flag}: the {args.study} study does not use it "
                         f"(only {', '.join(studies_using)})")


def _refuse_repeated_values(parser, args):
    """One line for a value given twice to a flag of several values (it
    would run its trials once, and be counted twice)."""
    for name in LIST_FLAGS:
        values = getattr(args, name) or ()
        repeated = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if repeated is not None:
            shown = f"{repeated:g}" if isinstance(repeated, float) else repeated
            parser.error(f"--{name.replace('_', '-')}: {shown} is given twice")


def _refuse_fields_the_study_sets(args, base):
    """A ``ScenarioError`` for a --set of a field the study sets per trial
    (``SET_BY_THE_STUDY``), or a base scenario that is not the camera's
    particle filter (its rows would be labelled by strategy alone)."""
    for text in args.overrides or ():
        given = yaml_load_data(text)   # Drake's reading: its tags (!FovDegrees) too
        for field, flag in SET_BY_THE_STUDY.items():
            section, _, name = field.rpartition(".")
            holder = given.get(section) if section else given
            if isinstance(holder, dict) and name in holder:
                raise ScenarioError(f"--set {field}: the study sets it for every trial; use {flag}")
    if base.perception.mode != "particle_filter":
        raise ScenarioError(f"--scenario {args.scenario}: perception.mode {base.perception.mode}: the study "
                            f"sets it for every trial; use {SET_BY_THE_STUDY['perception.mode']}")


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


def _request(args, study) -> registry.StudyRequest:
    """The study's request from the parsed arguments."""
    fields = {name: getattr(args, name) for name in REQUEST_FIELDS}
    for name in ("strategies", "sensitivities", "decision_times", "fovs", "noises"):
        fields[name] = tuple(fields[name]) if fields[name] else None
    fields["extra_strategies"] = tuple(fields["extra_strategies"])
    levels = args.levels.get(study.name)
    return registry.StudyRequest(**fields, levels=tuple(levels) if levels else None)


def _settings(args) -> study_runs.RunSettings:
    return study_runs.RunSettings(workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress,
                                  keep_logs=not args.no_logs, retry_failed=args.retry_failed)


def report_only(args, prog) -> int:
    """Rewrites a study's result files from its results.csv, running
    nothing."""
    study = registry.study(args.study)
    request = _request(args, study)
    path = study.results_folder(request) / "results.csv"
    try:
        rows, damaged = read_rows(path), damaged_lines(path)
    except UnreadableResults as error:
        return _fail(prog, f"--report-only: {path} {error}")
    if not rows:
        return _fail(prog, f"--report-only: no trials in {path}")
    print(f"wrote the result files into {study_runs.rewrite_results(study, request, rows)}")
    if damaged:
        lines = "1 line" if damaged == 1 else f"{damaged} lines"
        print(f"{prog}: note: {lines} of {path} failed the row check (torn or changed), "
              "left out of the report; the file is unchanged", file=sys.stderr)
    return 0


def _output_folder(study, args) -> Path:
    if args.output is None:
        return study_runs.default_output(study)
    return args.output / study.name if args.study == "all" else args.output


def _fail(prog, message) -> int:
    """Prints one error line under the command's name; exit code 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def main(argv=None, *, prog: str) -> int:
    """The command line under the name ``prog`` (its usage and its error
    lines say it); every way it ends has its exit code (see the module
    docstring)."""
    return run_main(lambda arguments: _main(arguments, prog), sys.argv[1:] if argv is None else argv, prog)


def _main(argv, prog) -> int:
    args = _arguments(argv, prog)
    if args.report_only:
        return report_only(args, prog)
    try:
        base = LoadScenario(filename=args.scenario, data=args.overrides)
        _refuse_fields_the_study_sets(args, base)
    except ScenarioError as error:
        return _fail(prog, error)
    base.random_seed = args.seed   # base_scenario.yaml records the seed that ran
    base_yaml = ScenarioToYaml(base)
    chosen = registry.chosen_studies(args.study)
    try:
        specs = [s for study in chosen for s in study_runs.study_specs(study, _request(args, study), base_yaml)]
        missing = study_runs.missing_models(specs, base_yaml)
        if args.learn_models:
            error = study_runs.learn_models(missing, args.workers)
            return _fail(prog, error) if error else 0
        if missing:
            return _fail(prog, "no observation model " + ", ".join(
                f"{path} ({setting.describe()})"
                for path, setting in missing.items())
                + ": learn them with the same command and --learn-models")
        study_runs.check_scenarios(specs, base_yaml)
        CheckScenarioRuns(base)
    except ScenarioError as error:
        return _fail(prog, error)
    outputs = {study: _output_folder(study, args) for study in chosen}
    error = _check_folders(args, outputs)
    if error:
        return _fail(prog, error)
    with contextlib.ExitStack() as locks:
        try:
            for output in dict.fromkeys(outputs.values()):
                locks.enter_context(FolderLock(output))
        except FolderLocked as error:
            return _fail(prog, f"--output {error}: another study is writing "
                         "there; wait for it to end or choose another "
                         "--output")
        return _run_studies(args, base_yaml, outputs, prog)


def _check_folders(args, outputs) -> str | None:
    """Creates the output and results folders before any trial runs; the
    one-line error of the first that cannot be made or written (or whose
    logs/ is a file), else None."""
    folders = {output: f"--output {output}" for output in outputs.values()}
    for study in outputs:
        if study.write_results is not None:
            folder = study.results_folder(_request(args, study))
            folders[folder] = f"--results {folder}"
    for folder, flag in folders.items():
        try:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / ".write_test").write_text("")
            (folder / ".write_test").unlink()
        except OSError as error:
            return f"{flag} cannot be created or written: {error.strerror or error}"
    for output in outputs.values():
        if not args.no_logs and (output / "logs").exists() and not (output / "logs").is_dir():
            return f"--output {output}: logs is a file, not a folder (the trials' event logs go there)"
    return None


def _failed_trials(rows) -> str | None:
    """One line naming the trials that failed (the first five), None when
    none did."""
    failed = [r for r in rows if r["status"] != "ok"]
    if not failed:
        return None
    names = [f"{r['condition']} {r['sensitivity']:g}{' ' + r['level'] if r['level'] else ''} seed {r['seed']}"
             for r in failed[:5]]
    more = f" and {len(failed) - 5} more" if len(failed) > 5 else ""
    return (f"{len(failed)} of {len(rows)} trials failed: {', '.join(names)}{more} (their errors are in "
            "results.csv; the others are kept, and --retry-failed runs these again)")


def _run_studies(args, base_yaml, outputs, prog) -> int:
    """Runs each study into its folder; prints the reports."""
    reports, failures = [], []
    try:
        for study, output in outputs.items():
            report, rows = study_runs.run_study(study, _request(args, study), _settings(args), base_yaml, output)
            reports.append(report)
            failed = _failed_trials(rows)
            if failed:
                failures.append(f"{study.name}: {failed}")
    except BrokenPipeError:
        raise   # stdout closed: run_main's one line, not the scheduler's
    except ConnectionError as error:
        return _fail(prog, f"--scheduler: {error}")
    except KeyboardInterrupt:
        print("\nstopped: finished trials are in results.csv; run the same "
              "command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print()
    print("\n\n".join(reports))
    if failures:
        print(f"{prog}: error: {'; '.join(failures)}", file=sys.stderr)
        return EXIT_TRIAL_FAILED
    return 0
