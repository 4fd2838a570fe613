"""Runs one trial of the gaze-allocation task and writes its records.

Usage (``gazedrake simulate`` takes the same arguments):
    python scripts/simulate.py [--scenario FILE] [--duration S] [--seed N]
                               [--strategy NAME] [--output DIR] [--meshcat]
                               [--set YAML] [--no-replay] [--check]

Writes into the output folder: replay.html (a self-contained Meshcat replay
of the robot, objects, containers, gaze and beliefs), trial_log.jsonl (every
event, one JSON object a line, between a header with the scenario and a
closing summary) and diagram.svg (the block diagram). Prints a short
summary. Every bad argument or scenario value ends in one line naming it
and exit code 2, before anything is simulated: beyond each field's range,
--check and the start of a run check that both palms reach every goal of
the task palm-down (IK) and that the diagram builds and takes its first
update.

Repeated --set texts apply in order, each on top of the ones before: the
later --set wins for a field both give. The output folder is locked while a
trial writes it: a second simulate.py (or a study) started there meanwhile
is refused (exit code 2). With the replay on, a trial's memory grows with
its length; one that would outgrow the machine is refused up front.
"""

import argparse
import contextlib
import logging
import math
import sys
import textwrap
import time
from pathlib import Path

from gazedrake.command_line import EXIT_CODES_TEXT, EXIT_USAGE, OneLineParser, input_path, output_path, run_main
from gazedrake.decision.strategies import strategies_help, strategy_names
from gazedrake.experiment import hand_eye
from gazedrake.output_files import FolderLock, FolderLocked, write_whole
from gazedrake.scenario import (
    DEFAULT_SCENARIO_FILE,
    MAX_TRIAL_SECONDS,
    LoadScenario,
    ScenarioError,
    ScenarioToYaml,
    ValidateScenario,
)
from gazedrake.scenario.validation import available_memory_mb, cut_text
from gazedrake.task_model import SIDES

OUTPUT_FILES = ("trial_log.jsonl", "replay.html", "diagram.svg")
"""What a trial writes into its output folder."""

REPLAY_MB_PER_SIMULATED_SECOND = 1.6
"""How fast the Meshcat recording behind the replay grows (MB per simulated
second): it keeps every keyframe in memory until the trial ends. Measured
on the default scenario as peak RSS: 611 MB for 30 s and 756 MB for 120 s
with the replay, (756 - 611) / 90 = 1.6; 506 and 509 MB without it."""


def _arguments(argv, prog):
    parser = OneLineParser(prog=prog,
                           description=__doc__.splitlines()[0],
                           epilog=__doc__.split("\n\n")[-1].strip() + "\n\n" + textwrap.fill(EXIT_CODES_TEXT, 79)
                           + "\n\ngaze strategies:\n" + strategies_help(),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", type=input_path,
                        default=DEFAULT_SCENARIO_FILE,
                        help="scenario YAML (default: the paper's set-up)")
    parser.add_argument("--duration", type=float,
                        help="simulated seconds (default: the scenario's; "
                        f"at most {MAX_TRIAL_SECONDS:g})")
    parser.add_argument("--seed", type=int, help="random seed (>= 0)")
    parser.add_argument("--strategy", choices=strategy_names(), metavar="NAME",
                        help="gaze strategy, one of those listed below "
                        "(default: the scenario's, reward)")
    parser.add_argument("--output", type=output_path, default=Path("out/trial"),
                        help="output folder (default: out/trial)")
    parser.add_argument("--set", dest="overrides", action="append", metavar="YAML",
                        help="YAML applied on top of the scenario, e.g. "
                        "'task: {grasp_sensitivity: 0.02}'; repeated, each "
                        "applies in order and the later --set wins for a "
                        "field both give")
    parser.add_argument("--meshcat", action="store_true",
                        help="print the Meshcat URL, show the trial live "
                        "there and keep the view open at the end (needs a "
                        "terminal)")
    parser.add_argument("--no-replay", action="store_true",
                        help="skip the Meshcat replay (faster)")
    parser.add_argument("--check", action="store_true",
                        help="check the arguments and the scenario (the "
                        "arms' reach included), build the diagram and take "
                        "its first update, then exit without simulating")
    return parser.parse_args(argv)


def _scenario(args):
    scenario = LoadScenario(filename=args.scenario, data=args.overrides)
    if args.seed is not None:
        if not 0 <= args.seed < 2**63:
            raise ScenarioError(f"--seed must be in [0, 2**63), got "
                                f"{args.seed}")
        scenario.random_seed = args.seed
    if args.strategy is not None:
        scenario.arbiter.strategy = args.strategy
    if args.duration is not None:
        if not (math.isfinite(args.duration)
                and 0 <= args.duration <= MAX_TRIAL_SECONDS):
            raise ScenarioError(f"--duration must be in [0, "
                                f"{MAX_TRIAL_SECONDS:g}] s, got "
                                f"{args.duration}")
        scenario.task.seconds_per_trial = args.duration
    return ValidateScenario(scenario)


def _check_output(folder: Path):
    """Creates the output folder; one-line errors when it cannot be, or when
    a file the trial writes is a folder there (found before the trial runs,
    not after)."""
    shown = cut_text(str(folder), 120)
    try:
        if folder.exists() and not folder.is_dir():
            raise ScenarioError(f"--output {shown} is a file, not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise ScenarioError(f"--output {shown} cannot be created or written: "
                            f"{error.strerror or error}") from error
    for name in OUTPUT_FILES:
        if (folder / name).is_dir():
            raise ScenarioError(f"--output {shown}: {name} is a folder, where the trial writes a file")


def _check_arguments(args, scenario):
    if args.meshcat and not sys.stdin.isatty():
        raise ScenarioError("--meshcat keeps the view open until Enter is "
                            "pressed: it needs a terminal on stdin")
    if not args.no_replay:
        _check_replay_memory(scenario.task.seconds_per_trial)


def _check_replay_memory(seconds: float):
    """Refuses a replay whose recording would outgrow the memory available,
    with the arithmetic (``REPLAY_MB_PER_SIMULATED_SECOND``)."""
    needed, available = REPLAY_MB_PER_SIMULATED_SECOND * seconds, available_memory_mb()
    if available is not None and needed > available:
        raise ScenarioError(
            f"--duration {seconds:g} s with the replay: its recording grows about "
            f"{REPLAY_MB_PER_SIMULATED_SECOND:g} MB per simulated second, x {seconds:g} s = "
            f"{needed / 1024:.1f} GB, more than the {available / 1024:.1f} GB available; "
            "add --no-replay or shorten --duration")


def _look_bases(log) -> str:
    """How many decisions had each basis (``hand_eye.look_bases``), or ""
    when none is logged."""
    counts = hand_eye.look_bases(log.values("decision", "values"))
    if not counts:
        return ""
    total = sum(counts.values())
    return (", ".join(f"{basis} {count}" for basis, count in counts.items() if count)
            + f"; no-value fallback {counts['fallback'] / total:.0%} of {total}")


def _print_summary(scenario, summary, wall_time, log):
    ratio = summary["duration"] / wall_time if wall_time > 0 else 0.0
    print(f"strategy:        {scenario.arbiter.strategy} (perception "
          f"{scenario.perception.mode}, policy {scenario.policy.name}, "
          f"sensitivity {scenario.task.grasp_sensitivity * 100:g} cm, "
          f"seed {scenario.random_seed})")
    print(f"objects placed:  {summary['objects_placed']} "
          f"(spawned {summary['objects_spawned']}, dropped "
          f"{summary['objects_dropped']}, spawns skipped "
          f"{summary['spawns_skipped']})")
    for side in SIDES:
        print(f"{side + ' arm:':<16} {summary['options_run'][side]} options,"
              f" {summary['options_failed'][side]} failed")
    print(f"grasps failed:   {summary['grasps_failed']}")
    targets = summary["fixation_targets"]
    where = ", ".join(f"{name} {count}" for name, count in targets.items())
    print(f"fixations:       {summary['fixations']} ({where})")
    print(f"decision time:   median {summary['median_decision_time'] * 1e3:.1f}"
          f" ms, mean {summary['mean_decision_time'] * 1e3:.1f} ms")
    bases = _look_bases(log)
    if bases:
        print(f"look basis:      {bases}")
    print(f"wall time:       {wall_time:.1f} s for {summary['duration']:.0f}"
          f" simulated s ({ratio:.0f}x real time)")


def _run(args, scenario):
    from tqdm import tqdm

    from gazedrake.trial import RunTrial, WriteDiagramSvg
    from gazedrake.workspace_reach import CheckWorkspaceReach

    CheckWorkspaceReach(scenario)
    meshcat = None
    if not args.no_replay or args.meshcat:
        from pydrake.geometry import Meshcat, MeshcatParams
        if not args.meshcat:   # Drake logs the URL when Meshcat starts
            logging.getLogger("drake").setLevel(logging.WARNING)
        meshcat = Meshcat(MeshcatParams(host="localhost"))
        if args.meshcat:
            print(f"meshcat: {meshcat.web_url()}")
    bar = tqdm(total=scenario.task.seconds_per_trial, unit="sim s",
               disable=None)
    start = time.perf_counter()
    result = RunTrial(scenario, meshcat=meshcat, live=args.meshcat,
                      progress=lambda t: bar.update(t - bar.n))
    wall_time = time.perf_counter() - start
    bar.close()
    _print_summary(scenario, result.summary, wall_time, result.log)
    log_path = args.output / "trial_log.jsonl"
    result.log.write(log_path, summary=result.summary,
                             scenario=ScenarioToYaml(scenario))
    print(f"wrote {log_path}")
    if meshcat is not None and not args.no_replay:
        from gazedrake.replay import CompactReplayHtml
        write_whole(args.output / "replay.html",
                    CompactReplayHtml(meshcat.StaticHtml()))
        print(f"wrote {args.output / 'replay.html'}")
    if WriteDiagramSvg(result.station, args.output / "diagram.svg"):
        print(f"wrote {args.output / 'diagram.svg'}")
    else:
        print("diagram.svg skipped: graphviz 'dot' is not installed")
    if args.meshcat:
        input("Meshcat is live; press Enter to quit.")


def main(argv=None, *, prog: str) -> int:
    """The command line under the name ``prog`` (its usage and its error
    lines say it); every way it ends has its exit code (see the module
    docstring)."""
    return run_main(lambda arguments: _main(arguments, prog), argv, prog)


def _main(argv, prog) -> int:
    args = _arguments(argv, prog)
    try:
        scenario = _scenario(args)
        _check_arguments(args, scenario)
        _check_output(args.output)
        if args.check:
            from gazedrake.trial import CheckScenarioRuns
            CheckScenarioRuns(scenario)
            print("scenario and arguments are valid; the diagram builds and "
                  "takes its first update")
            return 0
        with _locked(args.output):
            _run(args, scenario)
    except ScenarioError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    return 0


@contextlib.contextmanager
def _locked(folder):
    """Holds the output folder's lock (``FolderLock``, as a study does); a
    folder in use is a ``ScenarioError`` (exit code 2), before the trial
    runs."""
    lock = FolderLock(folder)
    try:
        lock.__enter__()
    except FolderLocked as error:
        raise ScenarioError(f"--output {error}: another trial or study is writing there; wait "
                            "for it to end or choose another --output") from error
    try:
        yield
    finally:
        lock.__exit__(None, None, None)
