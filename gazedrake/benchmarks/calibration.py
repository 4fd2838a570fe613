"""Are the beliefs honest? Predicted against observed grasp success.

Before every graspObject the arm logs the success its Q-MDP policy predicts
(``predicted_success``: the belief's probability that a palm aimed at its
mean, with the arm's reach error, ends within the sensitivity of the
object); the magnet then decides with the truth. Over a study of trials
this module bins the predictions and compares each bin's mean prediction
with the fraction of grasps that held, with its Wilson 95% interval (a
reliability table and plot), and compares the predicted with the observed
failure rate per sensitivity.

Two runs. The **strategy run** is reward gaze with the Q-MDP arms as they
are: they grasp only when the belief makes it worth it, so nearly all
grasps are predicted above 0.95 and the low-confidence region goes
untested. The **calibration run** is a calibration device, not a strategy:
the same trials with ``policy.calibration_grasps: true``
(``control.calibration_policy``), whose arms grasp whenever the hand is
over an object, whatever the belief predicts, so that the low bins fill.

Targets (issue 7): within 5 percentage points in every bin with 50 or more
grasps, and predicted against observed failure rate within a factor of 1.5
at 0.5, 1 and 2 cm.

    python scripts/benchmark.py --only calibration

writes ``benchmarks/calibration.md`` (the tables) and
``benchmarks/calibration.png`` (the plot) beside the JSON figures.
"""

import dataclasses as dc
from pathlib import Path

import numpy as np

from gazedrake.process_pool import spawned_pool
from gazedrake.scenario import LoadScenario, Scenario, ScenarioToYaml

SENSITIVITIES = (0.005, 0.01, 0.02)
TRIALS_PER_SENSITIVITY = 4
SECONDS_PER_TRIAL = 300.0
STRATEGY = "reward"
BIN_EDGES = np.array([0.0, 0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98,
                      1.0 + 1e-9])
MIN_BIN_GRASPS = 50
OUTPUT_DIR = Path("benchmarks")
RUNS = {"strategy": False, "calibration": True}
"""Run name -> ``policy.calibration_grasps`` (see the module docstring)."""
WILSON_Z = 1.959963984540054
"""The standard normal quantile of a two-sided 95% interval."""


@dc.dataclass(frozen=True)
class Grasp:
    sensitivity: float
    predicted: float
    held: bool


def grasps_of(events, sensitivity) -> list:
    """(prediction, outcome) of every graspObject in a trial's events:
    each arm's option_start with a prediction, paired with that arm's next
    option_end."""
    pending, grasps = {}, []
    for event in events:
        if event["event"] == "option_start" and event["option"] == \
                "graspObject" and "predicted_success" in event:
            pending[event["arm"]] = event["predicted_success"]
        elif event["event"] == "option_end" and event["option"] == \
                "graspObject" and event["arm"] in pending:
            grasps.append(Grasp(sensitivity, pending.pop(event["arm"]),
                                bool(event["success"])))
    return grasps


def _trial(args) -> list:
    from gazedrake.trial import RunTrial
    scenario_yaml, sensitivity = args
    result = RunTrial(LoadScenario(data=scenario_yaml))
    return grasps_of(result.log.events, sensitivity)


def scenarios(trials=TRIALS_PER_SENSITIVITY, seconds=SECONDS_PER_TRIAL,
              strategy=STRATEGY, calibration_grasps=False):
    """(scenario YAML, sensitivity) of every trial of the study; seeds
    1000 + k, deterministic decision time; ``calibration_grasps`` sets the
    calibration device (module docstring)."""
    for sensitivity in SENSITIVITIES:
        for k in range(trials):
            scenario = Scenario(random_seed=1000 + k)
            scenario.task.grasp_sensitivity = sensitivity
            scenario.task.seconds_per_trial = seconds
            scenario.arbiter.strategy = strategy
            scenario.arbiter.decision_time = "zero"
            scenario.policy.calibration_grasps = bool(calibration_grasps)
            yield ScenarioToYaml(scenario), sensitivity


def wilson_interval(successes: int, n: int, z: float = WILSON_Z
                    ) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95% at the
    default ``z``); unlike the normal one it stays inside [0, 1] and is
    not empty when every grasp held or every one failed. (nan, nan) for
    n = 0."""
    if n == 0:
        return float("nan"), float("nan")
    p = successes / n
    scale = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / scale
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / scale
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def reliability(grasps) -> list[dict]:
    """Per prediction bin: grasps, mean prediction, observed success and
    its Wilson 95% interval (``observed_low``, ``observed_high``)."""
    predicted = np.array([g.predicted for g in grasps])
    held = np.array([g.held for g in grasps], float)
    which = np.digitize(predicted, BIN_EDGES) - 1
    rows = []
    for k in range(len(BIN_EDGES) - 1):
        mask = which == k
        if mask.any():
            low, high = wilson_interval(int(held[mask].sum()),
                                        int(mask.sum()))
            rows.append({"bin": f"{BIN_EDGES[k]:.2f}-{min(BIN_EDGES[k + 1], 1):.2f}",
                         "grasps": int(mask.sum()),
                         "predicted": float(predicted[mask].mean()),
                         "observed": float(held[mask].mean()),
                         "observed_low": low, "observed_high": high})
    return rows


def failure_rates(grasps) -> list[dict]:
    """Per sensitivity: grasps, predicted and observed failure rate."""
    rows = []
    for sensitivity in SENSITIVITIES:
        mine = [g for g in grasps if g.sensitivity == sensitivity]
        if mine:
            rows.append({
                "sensitivity": sensitivity, "grasps": len(mine),
                "predicted_failure": float(np.mean([1 - g.predicted
                                                    for g in mine])),
                "observed_failure": float(np.mean([not g.held
                                                   for g in mine]))})
    return rows


def _bin_table(bins) -> list[str]:
    lines = ["| predicted bin | grasps | mean predicted | observed | "
             "Wilson 95% CI | difference (pp) | prediction inside CI |",
             "|---|---|---|---|---|---|---|"]
    for row in bins:
        inside = row["observed_low"] <= row["predicted"] <= \
            row["observed_high"]
        lines.append(f"| {row['bin']} | {row['grasps']} | "
                     f"{row['predicted']:.3f} | {row['observed']:.3f} | "
                     f"[{row['observed_low']:.3f}, "
                     f"{row['observed_high']:.3f}] | "
                     f"{100 * (row['observed'] - row['predicted']):+.1f} | "
                     f"{'yes' if inside else 'no'} |")
    return lines


def _rate_table(rates) -> list[str]:
    lines = ["| sensitivity (cm) | grasps | predicted failure | "
             "observed failure | ratio |", "|---|---|---|---|---|"]
    for row in rates:
        ratio = row["observed_failure"] / max(row["predicted_failure"],
                                              1e-9)
        lines.append(f"| {100 * row['sensitivity']:g} | {row['grasps']} | "
                     f"{row['predicted_failure']:.3f} | "
                     f"{row['observed_failure']:.3f} | {ratio:.2f} |")
    return lines


RUN_TITLES = {
    "strategy": "Strategy run: the Q-MDP arms grasp when their belief makes "
                "it worth it",
    "calibration": "Calibration run (a calibration device, not a strategy): "
                   "the arms grasp whenever the hand is over an object, "
                   "whatever the belief predicts "
                   "(`policy.calibration_grasps: true`)"}


def _table(results, trials, seconds) -> str:
    """The Markdown of ``{run: (bins, rates)}``."""
    lines = [f"# Belief calibration: {trials} x {seconds:g} s trials of "
             f"`{STRATEGY}` per sensitivity and run, seeds 1000+, decision "
             "time zero", "",
             "Observed: the fraction of grasps that held, with its Wilson "
             "95% interval.", ""]
    for run, (bins, rates) in results.items():
        lines += [f"## {RUN_TITLES[run]}", "", *_bin_table(bins), "",
                  *_rate_table(rates), ""]
    return "\n".join(lines)


def _plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 6), layout="constrained")
    ax.plot([0, 1], [0, 1], color="grey", lw=1, label="calibrated")
    for (run, (bins, _)), colour, shift in zip(
            results.items(), ("C0", "C3"), (-0.004, 0.004)):
        predicted = np.array([r["predicted"] for r in bins]) + shift
        observed = np.array([r["observed"] for r in bins])
        error = [observed - [r["observed_low"] for r in bins],
                 [r["observed_high"] for r in bins] - observed]
        ax.errorbar(predicted, observed, yerr=error, fmt="o", capsize=3,
                    color=colour, label=f"{run} run (Wilson 95% CI)")
        for r, x in zip(bins, predicted):
            ax.annotate(str(r["grasps"]), (x, r["observed"]), color=colour,
                        textcoords="offset points", xytext=(5, -10),
                        fontsize=8)
    ax.set(xlim=(0, 1.02), ylim=(0, 1.02), aspect="equal",
           xlabel="predicted grasp success (belief), bin mean",
           ylabel="observed grasp success",
           title="Reliability of beliefs (numbers: grasps per bin)")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _grasps(trials, seconds, workers, calibration_grasps) -> list:
    jobs = list(scenarios(trials, seconds,
                          calibration_grasps=calibration_grasps))
    if workers > 1:
        with spawned_pool(workers) as pool:
            per_trial = pool.map(_trial, jobs)
    else:
        per_trial = [_trial(job) for job in jobs]
    return [g for trial in per_trial for g in trial]


def _figures(run, bins, rates) -> dict:
    prefix = "" if run == "strategy" else f"{run}_"
    big = [r for r in bins if r["grasps"] >= MIN_BIN_GRASPS]
    figures = {
        f"{prefix}grasps": sum(r["grasps"] for r in bins),
        f"{prefix}max_bin_difference_pp": float(max(
            (100 * abs(r["observed"] - r["predicted"]) for r in big),
            default=np.nan)),
        f"{prefix}bins_prediction_outside_ci": sum(
            not r["observed_low"] <= r["predicted"] <= r["observed_high"]
            for r in bins)}
    for row in rates:
        cm = f"{prefix}{100 * row['sensitivity']:g}cm"
        figures[f"{cm}_grasps"] = row["grasps"]
        figures[f"{cm}_predicted_failure"] = row["predicted_failure"]
        figures[f"{cm}_observed_failure"] = row["observed_failure"]
    return figures


def run(trials=TRIALS_PER_SENSITIVITY, seconds=SECONDS_PER_TRIAL, workers=2,
        output_dir=OUTPUT_DIR) -> dict:
    """Runs both runs (``RUNS``), writes the tables and plot, returns the
    figures (the calibration run's prefixed ``calibration_``)."""
    results, figures = {}, {}
    for name, calibration_grasps in RUNS.items():
        grasps = _grasps(trials, seconds, workers, calibration_grasps)
        results[name] = reliability(grasps), failure_rates(grasps)
        figures.update(_figures(name, *results[name]))
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / "calibration.md").write_text(
        _table(results, trials, seconds))
    _plot(results, output_dir / "calibration.png")
    return figures
