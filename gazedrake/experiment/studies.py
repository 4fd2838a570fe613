"""The small result files of the three studies of issue 9 (the Fig. 5
comparison, the map of where reward-based gaze helps, and hand-eye timing)
and of the goals study of issue 19 (arms that choose among goals).

Each ``write_*`` function takes a study's rows (and, for hand-eye, its
event logs) and writes into a results folder (``results/<study>/``, which
is committed): ``summary.md``, the figures (PNG) and a per-trial (or
per-reach) CSV. Big files (event logs) stay in the run's output folder
under ``out/``.
"""

import csv
import math
from pathlib import Path

import numpy as np

from gazedrake.experiment import hand_eye
from gazedrake.experiment.figures import plot_map, plot_paper
from gazedrake.experiment.goal_choices import goal_choices_by_condition, markdown_goal_choices
from gazedrake.experiment.report import (
    _p_text,
    _table,
    markdown_paired_tests,
    markdown_report,
    markdown_tests,
)
from gazedrake.experiment.results_file import CHECK_FIELD, COLUMNS
from gazedrake.experiment.specs import charged_nothing, goal_level_parts, parse_map_level, run_level
from gazedrake.experiment.stalls import markdown_stalls, stalls_by_condition
from gazedrake.experiment.statistics import (
    COPIED_FROM,
    condition_order,
    condition_stats,
    family_tests,
    level_order,
    map_cells,
    ok_rows,
)
from gazedrake.output_files import whole_file, write_whole


def fov_y_degrees(camera) -> float:
    """The vertical field of view of a CameraConfig (degrees)."""
    return math.degrees(2.0 * math.atan(camera.height / 2.0
                                        / camera.focal_y()))


def write_trial_csv(rows, path: Path) -> None:
    """The per-trial rows (every column of the results file but its row
    check) as a plain CSV."""
    columns = [c for c in COLUMNS if c != CHECK_FIELD]
    with whole_file(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _levels(rows):
    return sorted({r["level"] for r in rows}, key=level_order)


def with_uncharged_copies(rows) -> list[dict]:
    """The rows of a fig5 study, plus, for every trial a condition ran once
    for all the levels that charge it nothing (``specs.run_level``), a
    copy at each other such level of the study that has no row of its own
    for it, marked ``COPIED_FROM`` the level it ran at."""
    levels = _levels(rows)
    have = {(r["condition"], r["sensitivity"], r["seed"], r["level"])
            for r in rows}
    copies = [{**r, "level": level, COPIED_FROM: r["level"]}
              for r in rows for level in levels
              if level != r["level"] and charged_nothing(r["strategy"], level)
              and run_level(r["strategy"], level, levels) == r["level"]
              and (r["condition"], r["sensitivity"], r["seed"], level)
              not in have]
    return rows + copies


def shared_trials_text(rows) -> str:
    """Which conditions of ``with_uncharged_copies(rows)`` are reported
    from trials run at another level ("" if none)."""
    shared = {}
    for r in rows:
        if COPIED_FROM in r:
            shared.setdefault((r[COPIED_FROM], r["level"]), set()).add(
                r["condition"])
    return " ".join(
        f"{', '.join(condition_order(conditions))}: charged no decision "
        f"time under either {ran} or {level}, so their trials are the same "
        f"under both; they ran once, under {ran}, and are reported under "
        "both." for (ran, level), conditions in sorted(shared.items()))


def write_fig5(rows, folder: Path, title: str, trial_csv: bool = True, focal=None) -> list[Path]:
    """summary.md (the study's tables, per decision-time condition, with
    every condition charged nothing reported under every level that
    charges it nothing), one Fig. 5-style figure per decision-time
    condition, results.csv (the trials that ran). ``focal``: the family of
    its tests (None: ``statistics.FOCAL_COMPARISONS``)."""
    folder.mkdir(parents=True, exist_ok=True)
    reported = with_uncharged_copies(rows)
    tests = family_tests(reported, focal=focal)
    figures = []
    for level in _levels(reported):
        subset = [r for r in reported if r["level"] == level]
        stats = condition_stats(subset)
        if not any(e["n"] for e in stats):
            continue
        figure = folder / f"objects_placed_decision_time_{level}.png"
        plot_paper(stats, [t for t in tests if t["level"] == level], figure,
                   f"{title}, decision time: {level}")
        figures.append(figure)
    report = markdown_report(reported, title=title,
                             notes=shared_trials_text(reported), focal=focal)
    report += "\n" + "\n".join(f"![{p.stem}]({p.name})" for p in figures)
    write_whole(folder / "summary.md", report + "\n")
    if trial_csv:   # not by a report of the file itself (--report-only)
        write_trial_csv(rows, folder / "results.csv")
    return figures


def goal_choice_rows(rows) -> list[dict]:
    """The rows of a goals study with the goal choice moved from the level
    into the condition ("reward, value goals"), the level left naming the
    arms: so that each strategy's value-chosen goals are tested against its
    nearest ones, trial k against trial k."""
    out = []
    for r in rows:
        choice, arms = goal_level_parts(r["level"])
        out.append({**r, "condition": f"{r['condition']}, {choice} goals", "factor": "arms", "level": arms})
    return out


def goal_choice_family(rows) -> dict:
    """Focal comparisons of ``goal_choice_rows``: each strategy with value
    goals against itself with nearest goals."""
    return {f"{s}, value goals": (f"{s}, nearest goals",)
            for s in dict.fromkeys(r["strategy"] for r in rows)}


def markdown_goal_choice(rows) -> str:
    """The section of the goals summary that tests value against nearest
    goals per strategy, with its own Holm family."""
    relabelled = goal_choice_rows(rows)
    tests = family_tests(relabelled, focal=goal_choice_family(rows))
    if not tests:
        return ""
    return "\n".join([
        "## Goals by value against nearest goals, per strategy", "",
        "Each strategy with value-chosen goals against itself with nearest "
        "goals (mean difference: value minus nearest), at both arms and "
        "the right arm alone. Holm p: Holm-corrected over this section's "
        f"family of {len(tests)} comparisons of each kind (one per strategy, "
        "arms and sensitivity; one family per kind of test).", "",
        "Two-tailed unpaired Welch t-tests:", "", markdown_tests(tests), "",
        "Two-tailed paired tests (trial k against trial k, same seed):", "",
        markdown_paired_tests(tests), ""])


def write_goals(rows, folder: Path, title: str, log_dir: Path | None = None,
                trial_csv: bool = True) -> list[Path]:
    """summary.md (the strategies compared under each task of the goals
    study, then value against nearest goals per strategy and, with the
    trial logs in ``log_dir``, how often value changed the goal and the
    stalled arms), one Fig. 5-style figure per task, results.csv."""
    folder.mkdir(parents=True, exist_ok=True)
    tests = family_tests(rows)
    figures = []
    for level in _levels(rows):
        stats = condition_stats([r for r in rows if r["level"] == level])
        if not any(e["n"] for e in stats):
            continue
        figure = folder / ("objects_placed_" + "_".join(level.replace(",", "").split()) + ".png")
        plot_paper(stats, [t for t in tests if t["level"] == level], figure, f"{title}:\n{level}")
        figures.append(figure)
    parts = [markdown_report(rows, title=title), markdown_goal_choice(rows)]
    changes = goal_choices_by_condition(rows, log_dir) if log_dir is not None else {}
    if changes:
        parts.append(markdown_goal_choices(changes) + "\n")
    stalled = stalls_by_condition(rows, log_dir) if log_dir is not None else {}
    if stalled:
        parts.append(markdown_stalls(stalled) + "\n")
    parts.append("\n".join(f"![{p.stem}]({p.name})" for p in figures))
    report = "\n".join(parts)
    write_whole(folder / "summary.md", report + "\n")
    if trial_csv:   # not by a report of the file itself (--report-only)
        write_trial_csv(rows, folder / "results.csv")
    return figures


def markdown_map(cells) -> str:
    """The map's table: one line per (noise, fov, sensitivity, baseline)
    cell, with both intervals and the raw and Holm p of both tests."""
    return _table(
        ["noise", "fov (deg)", "sensitivity (cm)", "baseline",
         "n (reward/baseline)", "reward", "baseline mean", "difference",
         "95% CI (Welch)", "p (Welch)", "Holm p (Welch)", "95% CI (paired)",
         "p (paired t)", "Holm p (paired t)"],
        [[f"{parse_map_level(c['level'])[1]:g}",
          f"{parse_map_level(c['level'])[0]:g}",
          f"{c['sensitivity'] * 100:g}", c["baseline"],
          f"{c['n_reference']}/{c['n_baseline']}",
          f"{c['reference_mean']:.2f}", f"{c['baseline_mean']:.2f}",
          f"{c['difference']:+.2f}",
          f"[{c['ci_low']:+.2f}, {c['ci_high']:+.2f}]",
          _p_text(c["p_welch"]), _p_text(c["p_welch_holm"]),
          f"[{c['paired_ci_low']:+.2f}, {c['paired_ci_high']:+.2f}]",
          _p_text(c["p_paired"]), _p_text(c["p_paired_holm"])]
         for c in sorted(cells, key=lambda c: (
             parse_map_level(c["level"])[1],
             parse_map_level(c["level"])[0], c["sensitivity"],
             c["baseline"]))])


def write_map(rows, folder: Path, title: str, log_dir: Path | None = None,
              trial_csv: bool = True) -> Path | None:
    """summary.md (cells table, then the per-condition tables, then, with
    the trial logs in ``log_dir``, the stalled arms per condition),
    map.png (a heatmap per noise level and baseline), results.csv."""
    folder.mkdir(parents=True, exist_ok=True)
    cells = map_cells(rows)
    figure = None
    if cells:
        figure = folder / "map.png"
        plot_map(cells, figure, title)
    parts = [f"# {title}", "",
             "Reward minus each baseline in each cell (objects placed per "
             "trial, means), with the 95% intervals of the difference and "
             "the two-tailed Welch and paired t-tests; Holm p: corrected "
             f"over the map's family of {len(cells)} reward-baseline tests "
             "of each kind (every cell, both baselines).", "",
             markdown_map(cells), ""]
    if figure is not None:
        parts += [f"![map]({figure.name})", ""]
    parts += [markdown_report(rows, title=f"{title}: every condition")
              .replace("# ", "## ", 1)]
    stalled = stalls_by_condition(rows, log_dir) if log_dir is not None else {}
    if stalled:
        parts += ["", markdown_stalls(stalled)]
    write_whole(folder / "summary.md", "\n".join(parts) + "\n")
    if trial_csv:   # not by a report of the file itself (--report-only)
        write_trial_csv(rows, folder / "results.csv")
    return figure


REACH_COLUMNS = ("condition", "strategy", "sensitivity", "level", "seed",
                 "arm", "target", "reach_start", "hand_arrival",
                 "grasp_end", "grasp_held", "arrival", "departure", "dwell",
                 "gaze_on_at_hand_arrival", "gaze_on_at_grasp_end",
                 "last_image_at_hand_arrival", "last_image_at_grasp_end")


def trial_reaches(rows, log_dir: Path,
                  radius_px=hand_eye.FOVEAL_RADIUS_PX):
    """Every reach of every good trial whose log is in ``log_dir``, each
    record with its trial's spec id, condition, sensitivity, level and
    seed; the number of good trials without a log; by spec id, each
    logged trial's ``hand_eye.look_bases``; and what is wrong with each
    log that cannot be read (``hand_eye.DamagedLog``, naming the file),
    which is left out."""
    reaches, missing, bases, damaged = [], 0, {}, []
    for row in ok_rows(rows):
        path = Path(log_dir) / f"{row['spec_id']}.json.gz"
        if not path.exists():
            missing += 1
            continue
        try:
            events = hand_eye.read_trial_events(path)
        except hand_eye.DamagedLog as error:
            damaged.append(str(error))
            continue
        bases[row["spec_id"]] = hand_eye.look_bases(
            e.get("values") or {} for e in events if e["event"] == "decision")
        for reach in hand_eye.reach_timings(events, radius_px,
                                            end_time=row["duration"]):
            reaches.append({**{k: row[k] for k in (
                "spec_id", "condition", "strategy", "sensitivity", "level",
                "seed")}, **reach})
    return reaches, missing, bases, damaged


def _bases_by_condition(reported, level, bases) -> dict:
    """``{"condition, S cm": [look bases of each trial]}`` at one
    decision-time level, for the conditions whose trials log a basis."""
    by_label = {}
    for row in sorted(reported, key=lambda r: (r["sensitivity"], r["seed"])):
        counts = bases.get(row["spec_id"])
        if row["level"] == level and counts:
            label = f"{row['condition']}, {row['sensitivity'] * 100:g} cm"
            by_label.setdefault(label, []).append(counts)
    return by_label


def write_hand_eye(rows, log_dir: Path, folder: Path, title: str,
                   radius_px=hand_eye.FOVEAL_RADIUS_PX) -> list[Path]:
    """summary.md (per decision-time condition and gaze condition, pooled
    over sensitivities, then per sensitivity; a condition charged nothing
    under both is reported under both, ``with_uncharged_copies``), one
    histogram figure per decision-time condition, reaches.csv (one row per
    reach of the trials that ran). The summary also gives, per condition
    and sensitivity, why the value-based strategies chose their looks
    (``hand_eye.markdown_look_bases``)."""
    folder.mkdir(parents=True, exist_ok=True)
    ran, missing, bases, damaged = trial_reaches(rows, log_dir, radius_px)
    reported = with_uncharged_copies(rows)
    copies = {}
    for row in reported:
        if COPIED_FROM in row:
            copies.setdefault(row["spec_id"], []).append(row["level"])
    reaches = ran + [{**r, "level": level} for r in ran
                     for level in copies.get(r["spec_id"], ())]
    parts = [f"# {title}", "",
             f"{len(ran)} reaches from {len(ok_rows(rows)) - missing - len(damaged)} "
             f"trial logs ({missing} good trials had no log"
             + (f"; {len(damaged)} logs are damaged and left out: {'; '.join(damaged)}" if damaged else "")
             + "). " + shared_trials_text(reported), ""]
    figures = []
    for level in _levels(reported):
        at_level = [r for r in reaches if r["level"] == level]
        conditions = condition_order({r["condition"] for r in at_level})
        by_condition = {c: [r for r in at_level if r["condition"] == c]
                        for c in conditions}
        if not at_level:
            continue
        summaries = {c: hand_eye.timing_summary(v)
                     for c, v in by_condition.items()}
        for s in sorted({r["sensitivity"] for r in at_level}):
            for c in conditions:
                subset = [r for r in by_condition[c] if r["sensitivity"] == s]
                if subset:
                    summaries[f"{c}, {s * 100:g} cm"] = \
                        hand_eye.timing_summary(subset)
        figure = folder / f"hand_eye_decision_time_{level}.png"
        hand_eye.plot_hand_eye(by_condition, figure,
                               f"{title}, decision time: {level} "
                               "(sensitivities pooled)")
        figures.append(figure)
        parts += [f"## Decision time: {level}", "",
                  hand_eye.markdown_hand_eye(summaries, radius_px), "",
                  f"![{figure.stem}]({figure.name})", ""]
        looked = _bases_by_condition(reported, level, bases)
        if looked:
            parts += [hand_eye.markdown_look_bases(looked), ""]
    stalled = stalls_by_condition(rows, log_dir)
    if stalled:
        parts += ["## Stalled arms", "", markdown_stalls(stalled), ""]
    write_whole(folder / "summary.md", "\n".join(parts) + "\n")
    with whole_file(folder / "reaches.csv", "w", newline="") as stream:
        writer = csv.DictWriter(stream, REACH_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows({k: (round(v, 6) if isinstance(v, float)
                              and np.isfinite(v) else v)
                          for k, v in r.items()} for r in ran)
    return figures
