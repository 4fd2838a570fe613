"""Speed and cost figures of gazedrake against its targets.

Usage: python scripts/benchmark.py [--only AREA ...]
                                   [--output benchmarks/latest.json]

Areas (each a module in gazedrake/benchmarks with a ``run()`` that returns
its figures); the slow ones are marked with their time on this 2-core
machine when it is not loaded by other jobs:

    trial        a 300 s paper trial per set-up, wall and CPU, with split
    profile      cProfile of a 300 s trial per detector, grouped (~1 min)
    long_trial   3600 s trial: RSS growth, time against 300 s (~3 min)
    render       one label render by object-pool size
    gaze         the reward-based gaze decision
    environment  Gymnasium environment steps per second, random valid
                 actions, projection detector (~30 s)
    perception   particle-filter memory and observation-model calls
    particles    particle count against accuracy and cost
    study        the paper's study with run_experiment.py (~10 min)
    startup      simulate.py --check against pydrake's own import
    learning     learn_observation_model.py, 150,000 points (~3 min)
    calibration  predicted against observed grasp success (also writes
                 benchmarks/calibration.md and .png; ~3 min)
    whole_studies  the whole Fig. 5 grid and the 1,080-trial map (~1.5 h;
                 only with --only)

Without --only every area runs but whole_studies. The figures of the areas run are written
into the output file, replacing those areas and keeping the others (each
area records when and on what machine it ran); the file's ``targets``
table then compares every figure present with its target.
"""

import importlib
import json
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from gazedrake.command_line import EXIT_CODES_TEXT, EXIT_USAGE, OneLineParser, output_path, run_main
from gazedrake.output_files import write_whole

AREAS = ("trial", "profile", "long_trial", "render", "gaze", "environment", "perception",
         "particles", "study", "startup", "learning", "calibration", "whole_studies")
DEFAULT_AREAS = AREAS[:-1]
"""What a run without --only measures: all but the hour-long studies."""

TARGETS = (
    # (name, area, figure, comparison, target, unit)
    ("rendered trial real-time factor", "trial", "paper_real_time_factor",
     ">=", 60.0, "x"),
    ("projection trial real-time factor", "trial",
     "paper_projection_real_time_factor", ">=", 150.0, "x"),
    ("the paper's study (120 trials) on 2 cores", "study", "wall_s", "<=", 600.0, "s"),
    ("simulate.py --check beyond pydrake's import", "startup", "check_beyond_import_s", "<=", 1.0, "s"),
    ("Fig. 5 grid, every strategy and the oracle, on 2 cores", "whole_studies", "fig5_wall_s", "<=", 600.0, "s"),
    ("the 1,080-trial map on 2 cores", "whole_studies", "map_wall_s", "<=", 900.0, "s"),
    ("reward decision median, 10 entities", "gaze",
     "reward_decide_10_entities_median_ms", "<=", 1.0, "ms"),
    ("reward_horizon decision median, 10 entities", "gaze",
     "reward_horizon_decide_10_entities_median_ms", "<=", 2.0, "ms"),
    ("particle-filter update per sighting, 10 entities", "perception",
     "observe_per_entity_us", "<=", 100.0, "us"),
    ("3600 s trial RSS growth after the first minute", "long_trial",
     "rss_growth_mb", "<", 20.0, "MB"),
    ("3600 s trial wall time / 300 s trial's", "long_trial", "wall_ratio",
     "<=", 12.0, "x"),
    ("observation model, 150,000 points, projection", "learning",
     "projection_wall_s", "<", 120.0, "s"),
    ("observation model, 150,000 points, rendered", "learning",
     "rendered_wall_s", "<", 120.0, "s"),
)


def machine() -> dict:
    """What the figures ran on."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "drake": metadata.version("drake"),
        "numpy": np.__version__,
        "load_average_1min": os.getloadavg()[0],
    }


def targets(figures: dict) -> list:
    """Every target whose figure is present: value, target and whether it
    is met."""
    compare = {">=": float.__ge__, "<": float.__lt__, "<=": float.__le__}
    rows = []
    for name, area, key, op, target, unit in TARGETS:
        value = figures.get(area, {}).get("figures", {}).get(key)
        if value is not None:
            rows.append({"target": name, "value": value,
                         "wanted": f"{op} {target} {unit}",
                         "met": compare[op](float(value), target),
                         "measured": figures[area]["date"]})
    return rows


def _run_area(area: str) -> dict:
    module = importlib.import_module(f"gazedrake.benchmarks.{area}")
    print(f"[{area}]", flush=True)
    start = time.strftime("%Y-%m-%d %H:%M")
    result = {"date": start, "machine": machine(), "figures": module.run()}
    result["machine"]["load_average_1min_after"] = os.getloadavg()[0]
    for key, value in result["figures"].items():
        shown = f"{value:.4g}" if isinstance(value, float) else value
        print(f"  {key:<44} {shown}", flush=True)
    return result


def _earlier_figures(path: Path) -> dict:
    """The areas already in the output file (none if it does not exist);
    one line and exit code 2 for a file that is not this script's JSON,
    before any area runs (it would be lost, or the run would fail at its
    end)."""
    if not path.exists():
        return {}
    try:
        areas = json.loads(path.read_text(encoding="utf-8")).get("areas", {})
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as error:
        raise BadOutput(f"--output {path} is not JSON of benchmark figures ({' '.join(str(error).split())[:80]}):"
                        " move it away or choose another --output") from error
    if not isinstance(areas, dict):
        raise BadOutput(f"--output {path}: its areas are not a mapping; move it away or choose another --output")
    return areas


class BadOutput(ValueError):
    """An output file that this script cannot add its figures to."""


def main(argv=None) -> int:
    """The command line; every way it ends has its exit code (``--help``)."""
    return run_main(_main, argv, "benchmark.py")


def _main(argv) -> int:
    parser = OneLineParser(prog="benchmark.py", description=__doc__.splitlines()[0], epilog=EXIT_CODES_TEXT)
    parser.add_argument("--only", choices=AREAS, action="append",
                        help="run only this area (repeatable)")
    parser.add_argument("--output", type=output_path,
                        default=Path("benchmarks/latest.json"))
    args = parser.parse_args(argv)
    try:
        figures = _earlier_figures(args.output)
    except BadOutput as error:
        print(f"benchmark.py: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    for area in args.only or DEFAULT_AREAS:
        figures[area] = _run_area(area)
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_whole(args.output, json.dumps(
            {"targets": targets(figures), "areas": figures}, indent=1))
    print("targets:")
    for row in targets(figures):
        print(f"  {'met ' if row['met'] else 'MISS'} {row['target']:<50} "
              f"{row['value']:.4g} (wanted {row['wanted']})")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
