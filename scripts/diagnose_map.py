"""Diagnoses the map's field-of-view columns (``gazedrake.experiment.map_diagnosis``).

    python scripts/diagnose_map.py run --fovs 30.9 38.6 --models default
        [--strategies reward round_robin] [--sensitivities 0.02]
        [--seeds 0 1 2 3 4] [--noise 1] [--workers 2] [--output DIR]
    python scripts/diagnose_map.py analyse [--output DIR]
        [--results results/map_diagnosis]

``run`` runs 300 s trials with the projection detector and zero decision
time (so a trial repeats bit for bit) and keeps each one's event log in
DIR/logs (default out/map_diagnosis). ``--models default`` gives every
field of view the scenario's own observation model (learnt at 38.6
degrees), as the map before matched models did: it bypasses, on purpose,
the scenario check that refuses a model of another field of view.
``--models matched`` uses the model learnt at each field of view and noise
(``scenario.observation_model_path``), checked as in any trial.

``analyse`` reads every log in DIR/logs and writes summary.md into
--results: per (models, field of view, strategy, sensitivity) the objects
placed, options and idle seconds per arm, failed grasps, the share and
targets of reward's fallback looks, the sightings' misfit under the model
used; where the eyes went (looks at objects, distinct fixation points,
sightings that repeat a pose); what the gaze did during the container
loops (``stalls.container_loop_looks``); then what each search point
shows at each field of view and how the default model differs from each
matched one.
"""

import argparse
import collections
import gzip
import json
import sys
import types
from pathlib import Path

import numpy as np

from gazedrake.agent import search_points
from gazedrake.experiment import map_diagnosis as diagnosis
from gazedrake.experiment.stalls import container_loop_looks
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.process_pool import spawned_pool
from gazedrake.scenario import (
    DEFAULT_SCENARIO_FILE,
    LoadScenario,
    RepositoryPath,
    ScenarioError,
    ValidateScenario,
    learnt_setting,
    observation_model_path,
)
from gazedrake.task_model import SIDES
from gazedrake.world.scene_models import OBJECT_RADIUS

DURATION = 300.0


def trial_scenario(fov, noise, strategy, sensitivity, seed, models):
    """The Scenario of one diagnosis trial (see the module doc)."""
    scenario = LoadScenario(filename=DEFAULT_SCENARIO_FILE, check_files=False, data=(
        f"camera: {{focal: !FovDegrees {{y: {float(fov)!r}}}}}\n"
        f"perception: {{detector: projection, observation_noise: {float(noise)!r}}}\n"
        "arbiter: {decision_time: zero}"))
    scenario.random_seed, scenario.arbiter.strategy = int(seed), strategy
    scenario.task.grasp_sensitivity, scenario.task.seconds_per_trial = float(sensitivity), DURATION
    if models == "matched":
        scenario.perception.projection_model_file = observation_model_path(learnt_setting(scenario))
        ValidateScenario(scenario)
    return scenario


def _label(models, fov, noise, strategy, sensitivity, seed) -> str:
    return f"{models}_fov{fov:g}_noise{noise:g}_{strategy}_{sensitivity * 100:g}cm_seed{seed}"


def _run_one(task):
    from gazedrake.trial import RunTrial
    labels, path = task
    result = RunTrial(trial_scenario(**{k: labels[k] for k in
                                        ("fov", "noise", "strategy", "sensitivity", "seed", "models")}))
    data = {"labels": labels, "summary": result.summary, "events": result.log.events}
    Path(path).write_bytes(gzip.compress(json.dumps(data).encode()))
    return path


def run(args) -> int:
    logs = args.output / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    tasks = []
    for fov in args.fovs:
        for strategy in args.strategies:
            for sensitivity in args.sensitivities:
                for seed in args.seeds:
                    labels = dict(models=args.models, fov=fov, noise=args.noise, strategy=strategy,
                                  sensitivity=sensitivity, seed=seed)
                    try:
                        trial_scenario(**labels)
                    except ScenarioError as error:
                        print(f"diagnose_map.py: error: {error}", file=sys.stderr)
                        return 2
                    path = logs / f"{_label(**labels)}.json.gz"
                    if not path.exists():
                        tasks.append((labels, str(path)))
    print(f"{len(tasks)} trials to run", flush=True)
    with spawned_pool(args.workers) as pool:
        for path in pool.imap_unordered(_run_one, tasks):
            print(path, flush=True)
    return 0


def _height(scenario) -> float:
    return scenario.table.top_height + OBJECT_RADIUS


def _search_points(scenario) -> np.ndarray:
    """The trials' search points (``agent.search_points``), which read
    only the object height from the scene."""
    return search_points(scenario, types.SimpleNamespace(object_height=lambda: _height(scenario)))


def _model(models: dict, file: str):
    """The model of ``file`` (cached in ``models``), None if not learnt."""
    if file not in models:
        path = RepositoryPath(file)
        models[file] = ObservationModel.load(path) if path.exists() else None
    return models[file]


def _trial_rows(logs: Path) -> list[dict]:
    """One row per log: its labels and measures; the sightings' misfit
    under the model the trial used and under the matched one."""
    rows, models = [], {}
    for path in sorted(logs.glob("*.json.gz")):
        log = diagnosis.read_trial_log(path)
        labels = log["labels"]
        scenario = trial_scenario(**{**labels, "models": "default"})
        matched_file = observation_model_path(learnt_setting(scenario))
        used_file = matched_file if labels["models"] == "matched" else scenario.perception.projection_model_file
        events, matched = log["events"], _model(models, matched_file)
        rows.append({**labels, "placed": log["summary"]["objects_placed"],
                     "grasps_failed": log["summary"]["grasps_failed"],
                     "activity": diagnosis.arm_activity(events, DURATION),
                     "delays": diagnosis.discovery_delays(events, DURATION),
                     "shares": diagnosis.decision_shares(events, _search_points(scenario)),
                     "repeats": diagnosis.repeated_sightings(events),
                     "container_loops": container_loop_looks(events),
                     "misfit": diagnosis.sighting_misfit(events, _model(models, used_file)),
                     "misfit_matched": None if matched is None else diagnosis.sighting_misfit(events, matched)})
    return rows


def _mean(rows, get) -> float:
    return float(np.mean([get(r) for r in rows]))


def _by_condition(rows) -> dict:
    """(models, noise, sensitivity, fov, strategy) -> the rows of its seeds."""
    groups = collections.defaultdict(list)
    for row in rows:
        groups[(row["models"], row["noise"], row["sensitivity"], row["fov"], row["strategy"])].append(row)
    return groups


def _condition_table(rows) -> list[str]:
    groups = _by_condition(rows)
    lines = ["| models | noise | sensitivity (cm) | fov (deg) | strategy | seeds | placed | options R / L | "
             "idle s R / L | failed grasps | new object unseen: median / mean s, share > 10 s | fallback share | "
             "fallback targets (share of fallbacks) | sightings | mean d2 (fit: 2) | beyond 95% (fit: 0.05) | "
             "mean d2, matched model |",
             "|" + "---|" * 17]
    for (models, noise, sensitivity, fov, strategy), group in sorted(groups.items()):
        seeds = sorted(r["seed"] for r in group)
        decisions = sum(r["shares"]["decisions"] for r in group)
        fallbacks = sum(r["shares"]["fallbacks"] for r in group)
        targets = collections.Counter()
        for r in group:
            targets.update(r["shares"]["fallback_targets"])
        target_text = ", ".join(f"{name} {count / max(fallbacks, 1):.0%}" for name, count in targets.most_common())
        n_sightings = sum(r["misfit"]["sightings"] for r in group)
        weights = [r["misfit"]["sightings"] for r in group]

        def weighted(key, which="misfit", group=group, weights=weights):
            if any(r[which] is None for r in group):
                return float("nan")
            return float(np.average([r[which][key] for r in group], weights=weights))

        delays = np.concatenate([r["delays"] for r in group])

        lines.append(
            f"| {models} | {noise:g} | {sensitivity * 100:g} | {fov:g} | {strategy} | {seeds[0]}-{seeds[-1]} | "
            f"{_mean(group, lambda r: r['placed']):.1f} | "
            + " / ".join(f"{_mean(group, lambda r, s=s: r['activity'][s]['options']):.1f}" for s in SIDES) + " | "
            + " / ".join(f"{_mean(group, lambda r, s=s: r['activity'][s]['idle_s']):.0f}" for s in SIDES) + " | "
            f"{_mean(group, lambda r: r['grasps_failed']):.1f} | "
            f"{np.median(delays):.1f} / {np.mean(delays):.1f}, {np.mean(delays > 10.0):.0%} | "
            f"{fallbacks / max(decisions, 1):.0%} of {decisions / len(group):.0f} | {target_text or '-'} | "
            f"{n_sightings} | {weighted('mean_d2'):.2f} | {weighted('beyond_95'):.3f} | "
            f"{weighted('mean_d2', 'misfit_matched'):.2f} |")
    return lines


def _gaze_table(rows) -> list[str]:
    """Where the eyes went, per condition: looks at objects, distinct
    fixation points, object sightings that repeat a pose."""
    groups = _by_condition(rows)
    lines = ["| models | noise | sensitivity (cm) | fov (deg) | strategy | decisions | looks at an object | "
             "distinct points | object sightings | from a point already used for that object |",
             "|" + "---|" * 10]
    for (models, noise, sensitivity, fov, strategy), group in sorted(groups.items()):
        decisions = sum(r["shares"]["decisions"] for r in group)
        sightings = sum(r["repeats"]["sightings"] for r in group)
        lines.append(
            f"| {models} | {noise:g} | {sensitivity * 100:g} | {fov:g} | {strategy} | {decisions / len(group):.0f} | "
            f"{sum(r['shares']['object_looks'] for r in group) / max(decisions, 1):.1%} | "
            f"{_mean(group, lambda r: r['shares']['distinct_points']):.0f} | {sightings / len(group):.0f} | "
            f"{sum(r['repeats']['repeats'] for r in group) / max(sightings, 1):.0%} |")
    return lines


def _container_table(rows) -> list[str]:
    """Per condition: the container loops (``stalls.container_loop_looks``)
    and what the gaze did during them."""
    lines = ["| models | noise | sensitivity (cm) | fov (deg) | strategy | trials with a loop | loops | "
             "seconds in loops | looks then | at the looping container | its blob in the image | "
             "estimates of it |", "|" + "---|" * 12]
    for (models, noise, sensitivity, fov, strategy), group in sorted(_by_condition(rows).items()):
        loops = [r["container_loops"] for r in group]
        total = {key: sum(loop[key] for loop in loops) for key in loops[0]}
        lines.append(f"| {models} | {noise:g} | {sensitivity * 100:g} | {fov:g} | {strategy} | "
                     f"{sum(loop['loops'] > 0 for loop in loops)} of {len(loops)} | {total['loops']} | "
                     f"{total['seconds']:.0f} | {total['looks']} | {total['at_container']} | "
                     f"{total['blob_seen']} | {total['estimates']} |")
    return lines


def _paired_table(rows) -> list[str]:
    """Reward minus round robin, seed by seed, per cell."""
    by_key = {(r["models"], r["noise"], r["sensitivity"], r["fov"], r["strategy"], r["seed"]): r for r in rows}
    cells = sorted({k[:4] for k in by_key})
    lines = ["| models | noise | sensitivity (cm) | fov (deg) | reward - round_robin per seed | mean | "
             "paired t p |", "|" + "---|" * 7]
    from scipy import stats
    for cell in cells:
        seeds = sorted(k[5] for k in by_key if k[:4] == cell and k[4] == "reward"
                       and (*cell, "round_robin", k[5]) in by_key)
        if not seeds:
            continue
        diffs = [by_key[(*cell, "reward", s)]["placed"] - by_key[(*cell, "round_robin", s)]["placed"] for s in seeds]
        p = stats.ttest_1samp(diffs, 0.0).pvalue if len(diffs) > 1 and np.std(diffs) > 0 else float("nan")
        lines.append(f"| {cell[0]} | {cell[1]:g} | {cell[2] * 100:g} | {cell[3]:g} | "
                     f"{', '.join(f'{d:+d}' for d in diffs)} | {np.mean(diffs):+.1f} | {p:.2g} |")
    return lines


def _coverage_table(fovs) -> list[str]:
    lines = ["| fov (deg) | search point | right spawn region seen whole | left spawn region seen whole | "
             "right container whole | left container whole | right / left spawn cells it marks searched |",
             "|" + "---|" * 7]
    for fov in fovs:
        scenario = trial_scenario(fov, 1.0, "reward", 0.02, 0, "default")
        coverage = diagnosis.search_point_coverage(scenario, _search_points(scenario), _height(scenario))
        for name, row in coverage.items():
            lines.append(f"| {fov:g} | {name} | {row['right spawn']:.0%} | {row['left spawn']:.0%} | "
                         f"{'yes' if row['right container'] else 'no'} | {'yes' if row['left container'] else 'no'} | "
                         f"{row['right cells marked']:.0%} / {row['left cells marked']:.0%} |")
    return lines


def _model_table(fovs, noises) -> list[str]:
    lines = ["| fov (deg) | noise | matched model | std ratio default / matched: median (10-90%) | "
             "mean shift (mm) |", "|" + "---|" * 5]
    for noise in noises:
        default_file = trial_scenario(38.6, noise, "reward", 0.02, 0, "matched").perception.projection_model_file
        for fov in fovs:
            matched_file = observation_model_path(learnt_setting(trial_scenario(fov, noise, "reward", 0.02, 0,
                                                                                "default")))
            if not RepositoryPath(matched_file).exists() or not RepositoryPath(default_file).exists():
                lines.append(f"| {fov:g} | {noise:g} | {matched_file} (not learnt) | - | - |")
                continue
            d = diagnosis.model_difference(ObservationModel.load(RepositoryPath(default_file)),
                                           ObservationModel.load(RepositoryPath(matched_file)))
            lines.append(f"| {fov:g} | {noise:g} | {matched_file} | {d['std_ratio_median']:.2f} "
                         f"({d['std_ratio_p10']:.2f}-{d['std_ratio_p90']:.2f}) | {d['mean_shift_mm']:.2f} |")
    return lines


def _commands(rows) -> list[str]:
    """The ``run`` commands that made the logs, one per (models, noise,
    field of view), from the logs' own labels."""
    runs = collections.defaultdict(lambda: (set(), set(), set()))
    for row in rows:
        strategies, sensitivities, seeds = runs[(row["models"], row["noise"], row["fov"])]
        strategies.add(row["strategy"])
        sensitivities.add(row["sensitivity"])
        seeds.add(row["seed"])
    return [f"python scripts/diagnose_map.py run --models {models} --noise {noise:g} --fovs {fov:g} "
            f"--strategies {' '.join(sorted(strategies))} --sensitivities {' '.join(f'{x:g}' for x in sorted(sens))} "
            f"--seeds {' '.join(str(x) for x in sorted(seeds))}"
            for (models, noise, fov), (strategies, sens, seeds) in sorted(runs.items())]


def analyse(args) -> int:
    rows = _trial_rows(args.output / "logs")
    fovs = sorted({r["fov"] for r in rows}) or args.fovs
    noises = sorted({r["noise"] for r in rows}) or [args.noise]
    text = ["# The map's field-of-view columns: diagnosis", "",
            f"{len(rows)} trials of {DURATION:g} s (projection detector, zero decision time), made by the "
            "commands below; models: `default` = the scenario's own model (learnt at 38.6 deg) at every field of view, "
            "`matched` = the model learnt at the trial's field of view and noise.", "",
            "```bash", *_commands(rows), "python scripts/diagnose_map.py analyse", "```", "",
            "## Per condition (means over seeds)", "", *_condition_table(rows), "",
            "## Where the eyes went (per trial; shares over all trials)", "", *_gaze_table(rows), "",
            "## Reward against round robin, seed by seed", "", *_paired_table(rows), "",
            "## Container loops: what the gaze did while an arm looped (sums over seeds)", "",
            *_container_table(rows), "",
            "## What each search point's view shows (projection geometry, a lone object or container)", "",
            *_coverage_table(sorted(set(fovs) | set(args.coverage_fovs))), "",
            "## The default model against each matched one (weighted by the matched model's counts)", "",
            *_model_table(sorted(set(fovs) | set(args.coverage_fovs)), noises), ""]
    args.results.mkdir(parents=True, exist_ok=True)
    (args.results / "summary.md").write_text("\n".join(text))
    print("\n".join(text))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("command", choices=("run", "analyse"))
    parser.add_argument("--fovs", nargs="+", type=float, default=[30.9, 38.6])
    parser.add_argument("--coverage-fovs", nargs="+", type=float, default=[23.2, 30.9, 38.6, 46.3],
                        help="analyse: fields of view of the coverage and model tables")
    parser.add_argument("--models", choices=("default", "matched"), default="default")
    parser.add_argument("--strategies", nargs="+", default=["reward", "round_robin"])
    parser.add_argument("--sensitivities", nargs="+", type=float, default=[0.02])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--noise", type=float, default=1.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, default=Path("out/map_diagnosis"))
    parser.add_argument("--results", type=Path, default=Path("results/map_diagnosis"))
    args = parser.parse_args(argv)
    return run(args) if args.command == "run" else analyse(args)


if __name__ == "__main__":
    sys.exit(main())
