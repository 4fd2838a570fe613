"""Runs a study of many trials in parallel and summarises it.

Usage:
    python scripts/run_experiment.py --study paper|noise|fov|decision_time|all
        [--trials N] [--duration S] [--workers W] [--output DIR] [--seed N]
        [--extra-strategies NAME ...] [--no-oracle] [--sensitivities M ...]
        [--strategies NAME ...] [--values V ...] [--scenario FILE]
        [--set YAML] [--retry-failed] [--no-logs]

Studies:
    paper          the paper's comparison (section III, Fig. 5): reward,
                   random and round_robin (plus --extra-strategies), plus
                   ground-truth perception ("oracle") as an upper bound, at
                   1 and 2 cm grasp sensitivity, --trials trials of 300 s.
    noise          perception.observation_noise sweep.
    fov            camera vertical field of view sweep (degrees).
    decision_time  arbiter decision time: zero, measured, fixed seconds.
    all            each of the above, into DIR/<study>.

Writes into the output folder (default out/experiments/<study>):
results.csv (one row per trial, appended as trials finish; re-running the
same command resumes), summary.md (per-condition table and Welch t-tests of
reward against every other condition), a figure (paper: objects placed per
strategy grouped by sensitivity, as Fig. 5; sweeps: objects placed against
the swept value), logs/ (each trial's event log, gzipped JSON) and
base_scenario.yaml. Prints the Markdown table at the end.
"""

import argparse
import os
import sys
import time
from pathlib import Path

from gazedrake import experiment as ex
from gazedrake.scenario import (DEFAULT_SCENARIO_FILE, STRATEGY_NAMES,
                                LoadScenario, ScenarioError, ScenarioToYaml)

STUDIES = ("paper", "noise", "fov", "decision_time")
SWEEP_FACTORS = {"noise": "observation noise scale",
                 "fov": "vertical field of view (degrees)",
                 "decision_time": "decision time (s per decision)"}


def _arguments(argv):
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", choices=STUDIES + ("all",),
                        default="paper")
    parser.add_argument("--trials", type=int, default=15,
                        help="trials per condition (default 15, as the "
                        "paper)")
    parser.add_argument("--duration", type=float, default=300.0,
                        help="simulated seconds per trial (default 300)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(),
                        help="worker processes (default: all cores)")
    parser.add_argument("--output", type=Path,
                        help="output folder (default out/experiments/"
                        "<study>)")
    parser.add_argument("--seed", type=int, default=0,
                        help="base seed: trial i has seed SEED + i")
    parser.add_argument("--extra-strategies", nargs="*", default=[],
                        choices=STRATEGY_NAMES, metavar="NAME",
                        help="more strategies for the paper study, e.g. "
                        "uncertainty reward_uncertainty full_information")
    parser.add_argument("--no-oracle", action="store_true",
                        help="paper study without the oracle condition")
    parser.add_argument("--strategies", nargs="+", choices=STRATEGY_NAMES,
                        metavar="NAME",
                        help="strategies of a sweep (default reward random "
                        "round_robin)")
    parser.add_argument("--sensitivities", nargs="+", type=float,
                        metavar="M", help="grasp sensitivities in m "
                        "(default: 0.01 0.02 for paper, 0.01 for sweeps)")
    parser.add_argument("--values", nargs="+", metavar="V",
                        help="levels of a sweep (default: noise "
                        f"{' '.join(map(str, ex.DEFAULT_NOISE_VALUES))}; "
                        f"fov {' '.join(map(str, ex.DEFAULT_FOV_VALUES))}; "
                        "decision_time "
                        f"{' '.join(ex.DEFAULT_DECISION_TIMES)})")
    parser.add_argument("--scenario", type=Path,
                        default=DEFAULT_SCENARIO_FILE,
                        help="base scenario YAML (default: the paper's)")
    parser.add_argument("--set", dest="overrides",
                        help="YAML applied on top of the base scenario")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the trials that failed last time")
    parser.add_argument("--no-logs", action="store_true",
                        help="do not keep each trial's event log")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error("--trials must be at least 1")
    if args.duration <= 0:
        parser.error("--duration must be positive")
    if args.workers is None or args.workers < 1:
        args.workers = 1
    return args


def _specs(study, args):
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
    if study == "noise":
        return grid.noise([float(v) for v in args.values]
                          if args.values else ex.DEFAULT_NOISE_VALUES)
    if study == "fov":
        return grid.field_of_view([float(v) for v in args.values]
                                  if args.values else ex.DEFAULT_FOV_VALUES)
    return grid.decision_time(args.values or ex.DEFAULT_DECISION_TIMES)


# --- figures -------------------------------------------------------------

def _colours(conditions):
    import matplotlib.pyplot as plt

    palette = plt.get_cmap("tab10").colors
    fixed = {"reward": palette[0], "random": palette[1],
             "round_robin": palette[2], "uncertainty": palette[4],
             "reward_uncertainty": palette[5],
             "full_information": palette[6], "oracle": (0.45, 0.45, 0.45),
             "arm_targets": palette[8]}
    return {c: fixed.get(c, palette[(i + 3) % 10])
            for i, c in enumerate(conditions)}


def plot_paper(stats, tests, path: Path, title: str, ceiling=None):
    """Fig. 5 style: mean objects placed per condition, grouped by
    sensitivity, with 95% CI error bars; stars mark Welch p < 0.05 of
    reward against that condition; a dashed line marks ``ceiling`` (the
    object pool, task.max_objects: no trial can place more)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    sensitivities = sorted({e["sensitivity"] for e in stats})
    conditions = [c for c in ex._condition_order({e["condition"]
                                                  for e in stats})]
    colours = _colours(conditions)
    by = {(e["sensitivity"], e["condition"]): e for e in stats}
    p = {(t["sensitivity"], t["condition"]): t["p"] for t in tests}
    width = 0.8 / len(conditions)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 + 1.1 * len(conditions)
                                        * len(sensitivities) * 0.5), 4.5))
    top = 0.0
    for j, condition in enumerate(conditions):
        xs, means, halves = [], [], []
        for i, s in enumerate(sensitivities):
            e = by.get((s, condition))
            if e is None or not e["n"]:
                continue
            xs.append(i + (j - (len(conditions) - 1) / 2) * width)
            means.append(e["mean"])
            halves.append(e["ci_half_width"] if np.isfinite(
                e["ci_half_width"]) else 0.0)
        label = "oracle (ground-truth perception)" \
            if condition == ex.ORACLE_CONDITION else condition
        ax.bar(xs, means, width * 0.92, yerr=halves, capsize=3,
               color=colours[condition], label=label,
               edgecolor="black", linewidth=0.5,
               hatch="//" if condition == ex.ORACLE_CONDITION else None)
        for x, m, h, s in zip(xs, means, halves,
                              [s for s in sensitivities
                               if (s, condition) in by]):
            top = max(top, m + h)
            pv = p.get((s, condition))
            if pv is not None and np.isfinite(pv) and pv < 0.05:
                ax.text(x, m + h + 0.15, "**" if pv < 0.01 else "*",
                        ha="center", va="bottom", fontsize=9)
    if ceiling is not None:
        ax.axhline(ceiling, color="0.3", linestyle="--", linewidth=1.0,
                   label=f"object pool (task.max_objects = {ceiling})")
        top = max(top, ceiling)
    ax.set_xticks(range(len(sensitivities)))
    ax.set_xticklabels([f"grasp sensitivity {s * 100:g} cm"
                        for s in sensitivities])
    ax.set_ylabel("objects correctly placed per trial\n(mean, 95% CI)")
    ax.set_ylim(0, top * 1.08 + 0.5)
    ax.set_title(f"{title}\n* / ** above a bar: reward differs from it "
                 "(two-tailed Welch t-test, p < 0.05 / 0.01)", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    ax.legend(fontsize=8, loc="upper center", ncol=4, framealpha=0.9,
              bbox_to_anchor=(0.5, -0.09))
    fig.tight_layout()
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)


def plot_sweep(stats, path: Path, xlabel: str, title: str):
    """Objects placed against the swept level, one line per condition and
    one panel per sensitivity (95% CI error bars)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sensitivities = sorted({e["sensitivity"] for e in stats})
    levels = sorted({e["level"] for e in stats}, key=ex._level_order)
    try:
        positions = {level: float(level) for level in levels}
        ticks = None
    except ValueError:
        positions = {level: float(i) for i, level in enumerate(levels)}
        ticks = levels
    conditions = ex._condition_order({e["condition"] for e in stats})
    colours = _colours(conditions)
    fig, axes = plt.subplots(1, len(sensitivities), squeeze=False,
                             sharey=True,
                             figsize=(5.0 * len(sensitivities), 4.0))
    for ax, s in zip(axes[0], sensitivities):
        for condition in conditions:
            points = sorted(((positions[e["level"]], e["mean"],
                              e["ci_half_width"]) for e in stats
                             if e["sensitivity"] == s
                             and e["condition"] == condition and e["n"]))
            if not points:
                continue
            x, y, h = zip(*points)
            ax.errorbar(x, y, yerr=[v if v == v else 0.0 for v in h],
                        marker="o", capsize=3, label=condition,
                        color=colours[condition])
        if ticks is not None:
            ax.set_xticks(range(len(ticks)))
            ax.set_xticklabels(ticks)
        ax.set_xlabel(xlabel)
        ax.set_title(f"grasp sensitivity {s * 100:g} cm", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("objects correctly placed per trial\n"
                          "(mean, 95% CI)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


# --- main ----------------------------------------------------------------

def run_study(study, args, base_yaml, output: Path) -> str:
    output.mkdir(parents=True, exist_ok=True)
    (output / "base_scenario.yaml").write_text(base_yaml)
    specs = _specs(study, args)
    print(f"{study}: {len(specs)} trials of {args.duration:g} s on "
          f"{args.workers} workers -> {output}", flush=True)
    start = time.perf_counter()
    rows = ex.run_trials(specs, base_yaml, workers=args.workers,
                         progress=not args.no_progress,
                         csv_path=output / "results.csv",
                         log_dir=None if args.no_logs else output / "logs",
                         retry_failed=args.retry_failed)
    wall = time.perf_counter() - start
    stats = ex.condition_stats(rows)
    tests = ex.welch_tests(rows)
    trials = max(e["n"] for e in stats) if stats else 0
    title = (f"{study}: {trials} trials of {args.duration:g} s per "
             "condition")
    report = ex.markdown_report(rows, title=title)
    report += (f"\nWall time of this run: {wall:.0f} s on {args.workers} "
               f"workers ({len(specs)} trials in the study; trials already "
               "in results.csv were not run again).\n")
    (output / "summary.md").write_text(report)
    if stats:
        if study == "paper":
            figure = output / "objects_placed.png"
            plot_paper(stats, tests, figure,
                       f"Objects correctly placed ({trials} trials of "
                       f"{args.duration:g} s per bar)",
                       ceiling=LoadScenario(data=base_yaml).task.max_objects)
        else:
            figure = output / f"{study}_sweep.png"
            plot_sweep(stats, figure, SWEEP_FACTORS[study],
                       f"Objects placed vs {SWEEP_FACTORS[study]} "
                       f"({trials} trials of {args.duration:g} s per point)")
        print(f"wrote {figure}")
    print(f"wrote {output / 'results.csv'} and {output / 'summary.md'}")
    print(f"wall time {wall:.0f} s")
    return report


def main(argv=None):
    args = _arguments(argv)
    try:
        base_yaml = ScenarioToYaml(LoadScenario(filename=args.scenario,
                                                data=args.overrides))
    except ScenarioError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    studies = STUDIES if args.study == "all" else (args.study,)
    reports = []
    for study in studies:
        if args.output is None:
            output = Path("out/experiments") / study
        elif args.study == "all":
            output = args.output / study
        else:
            output = args.output
        reports.append(run_study(study, args, base_yaml, output))
    print()
    print("\n\n".join(reports))
    return 0


if __name__ == "__main__":
    sys.exit(main())
