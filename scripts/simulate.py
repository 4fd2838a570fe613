"""Runs one trial of the gaze-allocation task and writes its records.

Usage:
    python scripts/simulate.py [--scenario FILE] [--duration S] [--seed N]
                               [--strategy NAME] [--output DIR] [--meshcat]
                               [--set YAML] [--no-replay]

Writes into the output folder: replay.html (a self-contained Meshcat replay
of the robot, objects, containers and gaze), trial_log.json (every event)
and diagram.svg (the block diagram). Prints a short summary.
"""

import argparse
import sys
import time
from pathlib import Path

from tqdm import tqdm

from gazedrake.scenario import (DEFAULT_SCENARIO_FILE, STRATEGY_NAMES,
                                LoadScenario, ScenarioError, ScenarioToYaml)
from gazedrake.trial import RunTrial, WriteDiagramSvg


def _arguments(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path,
                        default=DEFAULT_SCENARIO_FILE,
                        help="scenario YAML (default: the paper's set-up)")
    parser.add_argument("--duration", type=float,
                        help="simulated seconds (default: the scenario's)")
    parser.add_argument("--seed", type=int, help="random seed")
    parser.add_argument("--strategy", choices=STRATEGY_NAMES,
                        help="gaze strategy (default: the scenario's, "
                        "reward)")
    parser.add_argument("--output", type=Path, default=Path("out/trial"),
                        help="output folder (default: out/trial)")
    parser.add_argument("--set", dest="overrides", default=None,
                        help="YAML applied on top of the scenario, e.g. "
                        "'task: {grasp_sensitivity: 0.02}'")
    parser.add_argument("--meshcat", action="store_true",
                        help="keep the live Meshcat view open at the end")
    parser.add_argument("--no-replay", action="store_true",
                        help="skip the Meshcat replay (faster)")
    return parser.parse_args(argv)


def _scenario(args):
    scenario = LoadScenario(filename=args.scenario, data=args.overrides)
    if args.seed is not None:
        scenario.random_seed = args.seed
    if args.strategy is not None:
        scenario.arbiter.strategy = args.strategy
    if args.duration is not None:
        if args.duration < 0:
            raise ScenarioError(f"--duration must be non-negative, got "
                                f"{args.duration}")
        scenario.task.seconds_per_trial = args.duration
    return scenario


def _print_summary(scenario, summary, wall_time):
    ratio = summary["duration"] / wall_time if wall_time > 0 else 0.0
    print(f"strategy:        {scenario.arbiter.strategy} (perception "
          f"{scenario.perception.mode}, policy {scenario.policy.name}, "
          f"sensitivity {scenario.task.grasp_sensitivity * 100:g} cm)")
    print(f"objects placed:  {summary['objects_placed']} "
          f"(spawned {summary['objects_spawned']}, dropped "
          f"{summary['objects_dropped']})")
    for side in ("right", "left"):
        print(f"{side + ' arm:':<16} {summary['options_run'][side]} options,"
              f" {summary['options_failed'][side]} failed")
    print(f"fixations:       {summary['fixations']}")
    print(f"wall time:       {wall_time:.1f} s for {summary['duration']:.0f}"
          f" simulated s ({ratio:.0f}x real time)")


def main(argv=None):
    args = _arguments(argv)
    try:
        scenario = _scenario(args)
    except ScenarioError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.output.mkdir(parents=True, exist_ok=True)
    meshcat = None
    if not args.no_replay or args.meshcat:
        from pydrake.geometry import Meshcat, MeshcatParams
        meshcat = Meshcat(MeshcatParams(host="localhost"))
        print(f"meshcat: {meshcat.web_url()}")
    bar = tqdm(total=scenario.task.seconds_per_trial, unit="sim s",
               disable=None)
    start = time.perf_counter()
    result = RunTrial(scenario, meshcat=meshcat,
                      progress=lambda t: bar.update(t - bar.n))
    wall_time = time.perf_counter() - start
    bar.close()
    _print_summary(scenario, result.summary, wall_time)
    log_path = args.output / "trial_log.json"
    result.station.log.write(log_path, {
        **result.summary, "scenario": ScenarioToYaml(scenario)})
    print(f"wrote {log_path}")
    if meshcat is not None:
        (args.output / "replay.html").write_text(meshcat.StaticHtml())
        print(f"wrote {args.output / 'replay.html'}")
    if WriteDiagramSvg(result.station, args.output / "diagram.svg"):
        print(f"wrote {args.output / 'diagram.svg'}")
    else:
        print("diagram.svg skipped: graphviz 'dot' is not installed")
    if args.meshcat:
        input("Meshcat is live; press Enter to quit.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
