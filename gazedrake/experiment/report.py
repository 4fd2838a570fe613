"""The Markdown summary of a study: what ran, the per-condition table, the
tests of each focal strategy against the other conditions (raw p and the
Holm-corrected p over the study's family, ``statistics.family_tests``),
and the errors."""

import numpy as np

from gazedrake.experiment.statistics import COPIED_FROM, condition_stats, family_tests, ok_rows
from gazedrake.output_files import write_whole


def _number(value, digits=2):
    return "n/a" if value is None or not np.isfinite(value) \
        else f"{value:.{digits}f}"


def _p_text(p):
    if p is None or not np.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def _ms(seconds):
    return None if seconds is None else seconds * 1000.0


def _table(head, lines_of_cells) -> str:
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in lines_of_cells]
    return "\n".join(lines)


def _group_cells(entry, sweep):
    return ([entry["factor"], entry["level"]] if sweep else []) + [
        f"{entry['sensitivity'] * 100:g}"]


def markdown_table(stats) -> str:
    """The per-condition table (objects placed: mean ± 95% CI half width,
    std, CI; then fixations, failed grasps, skipped spawns, decision
    times, errors)."""
    sweep = any(e["factor"] for e in stats)
    head = (["factor", "level"] if sweep else []) + [
        "sensitivity (cm)", "condition", "n", "placed mean ± 95% CI",
        "std", "95% CI", "fixations", "failed grasps", "skipped spawns",
        "decision time median (ms)", "decision time p95 (ms)", "errors"]
    return _table(head, [_group_cells(e, sweep) + [
        e["condition"], str(e["n"]),
        f"{_number(e['mean'])} ± {_number(e['ci_half_width'])}",
        _number(e["std"]),
        f"[{_number(e['ci_low'])}, {_number(e['ci_high'])}]",
        _number(e.get("mean_fixations"), 1),
        _number(e.get("mean_grasps_failed"), 1),
        _number(e.get("mean_spawns_skipped"), 1),
        _number(_ms(e.get("decision_time_median")), 2),
        _number(_ms(e.get("decision_time_p95")), 2),
        str(e.get("errors", 0))] for e in stats])


def _interval(low, high):
    return f"[{_number(low)}, {_number(high)}]"


def markdown_tests(tests) -> str:
    """The Welch t-test table of ``family_tests``: raw and Holm p."""
    sweep = any(e["factor"] for e in tests)
    head = (["factor", "level"] if sweep else []) + [
        "sensitivity (cm)", "comparison", "n", "mean difference", "95% CI",
        "t", "p (two-tailed Welch)", "Holm p"]
    return _table(head, [_group_cells(e, sweep) + [
        f"{e['reference']} vs {e['condition']}",
        f"{e['n_reference']}/{e['n_other']}",
        _number(e["mean_difference"]), _interval(e["ci_low"], e["ci_high"]),
        _number(e["t"]), _p_text(e["p"]), _p_text(e["p_holm"])]
        for e in tests])


def markdown_paired_tests(tests) -> str:
    """The paired-test table of ``family_tests`` (trial k against trial k:
    same seed): raw and Holm p of the paired t and Wilcoxon tests."""
    sweep = any(e["factor"] for e in tests)
    head = (["factor", "level"] if sweep else []) + [
        "sensitivity (cm)", "comparison", "pairs", "mean difference",
        "95% CI", "t", "p (paired t)", "Holm p", "p (Wilcoxon)", "Holm p"]
    return _table(head, [_group_cells(e, sweep) + [
        f"{e['reference']} vs {e['condition']}", str(e["n_pairs"]),
        _number(e["paired_difference"]),
        _interval(e["paired_ci_low"], e["paired_ci_high"]),
        _number(e["t_paired"]), _p_text(e["p_t"]), _p_text(e["p_t_holm"]),
        _p_text(e["p_wilcoxon"]), _p_text(e["p_wilcoxon_holm"])]
        for e in tests])


def family_text(tests) -> str:
    """What the Holm correction of ``tests`` ran over."""
    references = ", ".join(dict.fromkeys(t["reference"] for t in tests))
    return (f"Holm p: Holm-corrected over the study's family of "
            f"{len(tests)} comparisons of each kind (the focal "
            f"strategies, {references}, against every condition each is "
            "compared with, at every level and sensitivity of this study; "
            "one family per kind of test).")


def study_facts(rows) -> list[str]:
    """What a reader needs to know of the trials as a whole: how many ran
    and failed, the seeds, and the totals of failed grasps and skipped
    spawns and the median decision time, where the rows carry them. Rows
    reported at a level they did not run at (``COPIED_FROM``) are not
    counted again."""
    rows = [r for r in rows if COPIED_FROM not in r]
    good = ok_rows(rows)
    facts = [f"{len(good)} trials ok, {len(rows) - len(good)} failed."]
    seeds = sorted({r["seed"] for r in rows if r.get("seed") is not None})
    if seeds:
        facts.append(f"Seeds {seeds[0]}-{seeds[-1]} (trial k of every "
                     "condition has the same seed)." if len(seeds) > 1
                     else f"Seed {seeds[0]}.")
    for column, label in (("grasps_failed", "Failed grasps"),
                          ("spawns_skipped", "Skipped spawns (both spawn "
                           "regions full, or the object pool exhausted)")):
        values = [r[column] for r in good if r.get(column) is not None]
        if values:
            facts.append(f"{label}: {sum(values)} in all, at most "
                         f"{max(values)} in one trial.")
    medians = [r["decision_time_median"] for r in good
               if r.get("decision_time_median") is not None
               and np.isfinite(r["decision_time_median"])]
    if medians:
        facts.append("Decision time: median over trials of each trial's "
                     f"median {np.median(medians) * 1000:.2f} ms.")
    return facts


def markdown_report(rows, title: str = "Objects placed",
                    value: str = "objects_placed", notes: str = "", focal=None) -> str:
    """The Markdown summary of a study (see the module docstring);
    ``notes`` follow the study's facts; ``focal`` the family of its tests
    (``family_tests``; None: ``FOCAL_COMPARISONS``)."""
    tests = family_tests(rows, value, focal)
    parts = [f"# {title}", "", " ".join(study_facts(rows) + [notes]).strip(),
             "",
             markdown_table(condition_stats(rows, value)), ""]
    if tests:
        parts += ["## Two-tailed unpaired Welch t-tests of the focal "
                  "strategies against each other condition", "",
                  family_text(tests), "", markdown_tests(tests), "",
                  "## Two-tailed paired tests of the focal strategies "
                  "against each other condition (trial k against trial k, "
                  "same seed)", "", markdown_paired_tests(tests), ""]
    failed = [r for r in rows if r.get("status") == "error"]
    if failed:
        parts += ["## Errors", ""] + [
            f"- {r['condition']} {r['sensitivity']:g} seed {r['seed']}"
            f"{' ' + r['level'] if r.get('level') else ''}: {r['error']}"
            for r in failed] + [""]
    return "\n".join(parts)


def write_markdown(rows, path, **kwargs) -> str:
    """Writes ``markdown_report(rows, **kwargs)`` to ``path``; returns it."""
    text = markdown_report(rows, **kwargs)
    write_whole(path, text)
    return text
