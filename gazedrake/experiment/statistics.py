"""Statistics of a study's rows: per-condition means with confidence
intervals, and tests of a reference strategy against every other
condition.

The paper used two-tailed unpaired t-tests (``welch_tests``, Welch's form,
which does not assume equal variances). Since trial ``k`` of every
condition has the same seed and so the same spawn sequence,
``paired_tests`` also compares trial k with trial k (paired t-test and
Wilcoxon signed-rank test), which removes the variation the conditions
share.

A study makes many such tests, so ``family_tests`` also gives each p its
Holm-corrected value (``holm``) over the study's family: every test of a
focal strategy (``FOCAL_COMPARISONS``) against another condition, at
every level and sensitivity of the study, one family per kind of test
(Welch, paired t, Wilcoxon). Holm controls the chance of any false
rejection in the family at the nominal level, with no assumption on how
the tests depend on each other.
"""

import math
import warnings

import numpy as np
from scipy import stats as scipy_stats

from gazedrake.decision.decision_time import DECISION_TIME_MODES
from gazedrake.experiment.specs import ORACLE_CONDITION, PAPER_STRATEGIES, extra_strategies

GROUP_FIELDS = ("factor", "level", "sensitivity", "condition")
COMPARISON_FIELDS = GROUP_FIELDS[:3]

FOCAL_COMPARISONS = {
    "reward": None,
    "reward_horizon": ("reward", "random", "round_robin"),
    "sprague_ballard": ("reward_horizon", "random", "round_robin"),
}
"""The strategies a study is about, each with the conditions it is tested
against (None: every other condition of its level and sensitivity). A
study's family of tests is every such comparison of a focal strategy its
rows hold, each pair of conditions once (the first listed focal strategy
is the reference); a strategy listed here that a study did not run adds
nothing, so a new focal strategy is one line here."""


COPIED_FROM = "copied_from"
"""The key that marks a row reported at a level it did not run at (a
fig5 condition charged nothing at either level,
``studies.with_uncharged_copies``): the level whose trial it is."""


def ok_rows(rows):
    """The rows of trials that ran."""
    return [r for r in rows if r.get("status", "ok") == "ok"]


def mean_ci(values, confidence: float = 0.95) -> dict:
    """Mean, sample std and the t-distribution confidence interval."""
    x = np.asarray(values, float)
    n = len(x)
    mean = float(np.mean(x)) if n else float("nan")
    std = float(np.std(x, ddof=1)) if n > 1 else float("nan")
    half = (float(scipy_stats.t.ppf(0.5 + confidence / 2, n - 1)
                  * std / math.sqrt(n)) if n > 1 else float("nan"))
    return {"n": n, "mean": mean, "std": std, "ci_half_width": half,
            "ci_low": mean - half, "ci_high": mean + half}


def _groups(rows, fields):
    groups = {}
    for row in rows:
        groups.setdefault(tuple(row.get(f, "") for f in fields),
                          []).append(row)
    return groups


def level_order(level):
    """Sort key of sweep levels: numbers by value, after the decision-time
    modes (in ``DECISION_TIME_MODES``' order: "zero" before "measured"), then
    any other text."""
    try:
        return (0, float(level), "")
    except (TypeError, ValueError):
        order = {mode: i - len(DECISION_TIME_MODES)
                 for i, mode in enumerate(DECISION_TIME_MODES)}
        return (0, float(order[level]), "") if level in order \
            else (1, 0.0, str(level))


def condition_order(conditions) -> list[str]:
    """The paper's strategies first, then the others, then the oracle."""
    known = list(PAPER_STRATEGIES + extra_strategies()) + [ORACLE_CONDITION]
    return sorted(conditions, key=lambda c: (known.index(c) if c in known
                                             else len(known), c))


def _sorted(entries):
    conditions = condition_order({e["condition"] for e in entries})
    return sorted(entries, key=lambda e: (
        e["factor"], level_order(e["level"]), e["sensitivity"],
        conditions.index(e["condition"])))


def condition_stats(rows, value: str = "objects_placed",
                    confidence: float = 0.95) -> list[dict]:
    """Per (factor, level, sensitivity, condition): the statistics of
    ``value``, plus the mean fixations, failed grasps, decisions, spawns,
    drops and skipped spawns, the median over trials of each trial's
    median and p95 decision time, and the number of error rows."""
    errors = _groups([r for r in rows if r.get("status") == "error"],
                     GROUP_FIELDS)
    out = []
    for key, group in _groups(ok_rows(rows), GROUP_FIELDS).items():
        entry = dict(zip(GROUP_FIELDS, key))
        entry.update(mean_ci([r[value] for r in group], confidence))
        for name in ("fixations", "grasps_failed", "decisions",
                     "objects_spawned", "objects_dropped", "spawns_skipped"):
            entry[f"mean_{name}"] = _nan_mean([r.get(name) for r in group])
        for name in ("decision_time_median", "decision_time_p95"):
            entry[name] = _nan_median([r.get(name) for r in group])
        entry["errors"] = len(errors.pop(key, []))
        out.append(entry)
    for key, group in errors.items():   # conditions with no good trial
        out.append({**dict(zip(GROUP_FIELDS, key)), **mean_ci([]),
                    "errors": len(group)})
    return _sorted(out)


def _floats(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def _nan_mean(values) -> float:
    x = _floats(values)
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


def _nan_median(values) -> float:
    x = _floats(values)
    return float(np.nanmedian(x)) if np.isfinite(x).any() else float("nan")


def _comparisons(rows, reference):
    """(group key, reference rows, other condition, its rows) for every
    condition compared with ``reference`` in its (factor, level,
    sensitivity)."""
    for key, group in _groups(ok_rows(rows), COMPARISON_FIELDS).items():
        by_condition = _groups(group, ("condition",))
        if (reference,) not in by_condition:
            continue
        for (condition,), others in by_condition.items():
            if condition != reference:
                yield key, by_condition[(reference,)], condition, others


def welch_tests(rows, reference: str = "reward",
                value: str = "objects_placed") -> list[dict]:
    """Two-tailed unpaired Welch t-tests of ``reference`` against every
    other condition, within each (factor, level, sensitivity)."""
    out = []
    for key, ours, condition, theirs in _comparisons(rows, reference):
        a = np.array([r[value] for r in ours], float)
        b = np.array([r[value] for r in theirs], float)
        t = p = float("nan")
        if len(a) > 1 and len(b) > 1:
            with warnings.catch_warnings():   # constant samples
                warnings.simplefilter("ignore", RuntimeWarning)
                test = scipy_stats.ttest_ind(a, b, equal_var=False)
            t, p = float(test.statistic), float(test.pvalue)
        difference = float(a.mean() - b.mean())
        half = welch_ci_half_width(a, b)
        out.append({**dict(zip(COMPARISON_FIELDS, key)),
                    "reference": reference, "condition": condition,
                    "n_reference": len(a), "n_other": len(b),
                    "mean_difference": difference,
                    "ci_low": difference - half, "ci_high": difference + half,
                    "t": t, "p": p})
    return _sorted(out)


def welch_ci_half_width(a, b, confidence: float = 0.95) -> float:
    """Half width of the Welch interval of mean(a) - mean(b)
    (Welch-Satterthwaite degrees of freedom); 0 when both samples are
    constant, NaN with fewer than two values in either."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    if va + vb == 0:
        return 0.0
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    return float(scipy_stats.t.ppf(0.5 + confidence / 2, df)
                 * math.sqrt(va + vb))


def paired_tests(rows, reference: str = "reward",
                 value: str = "objects_placed") -> list[dict]:
    """Two-tailed paired tests of ``reference`` against every other
    condition, within each (factor, level, sensitivity), over the seeds
    both ran: the paired t-test (``t``, ``p_t``) and the Wilcoxon
    signed-rank test (``w``, ``p_wilcoxon``; undefined when every
    difference is zero)."""
    out = []
    for key, ours, condition, theirs in _comparisons(rows, reference):
        a = {r["seed"]: r[value] for r in ours}
        b = {r["seed"]: r[value] for r in theirs}
        seeds = sorted(set(a) & set(b))
        d = np.array([a[s] - b[s] for s in seeds], float)
        t = p_t = w = p_w = float("nan")
        if len(d) > 1:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                test = scipy_stats.ttest_1samp(d, 0.0)
                t, p_t = float(test.statistic), float(test.pvalue)
                if np.any(d != 0):
                    test = scipy_stats.wilcoxon(d)
                    w, p_w = float(test.statistic), float(test.pvalue)
        interval = mean_ci(d)
        out.append({**dict(zip(COMPARISON_FIELDS, key)),
                    "reference": reference, "condition": condition,
                    "n_pairs": len(d), "mean_difference": interval["mean"],
                    "ci_low": interval["ci_low"],
                    "ci_high": interval["ci_high"],
                    "t": t, "p_t": p_t, "w": w, "p_wilcoxon": p_w})
    return _sorted(out)


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjusted p-values, in the order given: with the m
    p of the family sorted, p_(1) <= ... <= p_(m), the i-th becomes
    max over j <= i of min(1, (m - j + 1) p_(j)) (monotone in p, capped at
    1). A NaN p (a planned test that could not be made, such as two
    conditions that placed nothing in any trial) stays NaN but counts in
    m: the family is every test planned, fixed before the run, not the
    ones whose p came out defined."""
    p = np.asarray(p_values, float)
    adjusted = np.full(p.shape, np.nan)
    finite = np.flatnonzero(np.isfinite(p))
    order = finite[np.argsort(p[finite], kind="stable")]
    scaled = (p.size - np.arange(len(order))) * p[order]
    adjusted[order] = np.minimum(1.0, np.maximum.accumulate(scaled))
    return adjusted


def family_comparisons(conditions, focal=None) -> list[tuple[str, str]]:
    """(focal strategy, other condition) of every comparison of the
    family among ``conditions`` (``FOCAL_COMPARISONS`` by default), each
    pair of conditions once."""
    focal = FOCAL_COMPARISONS if focal is None else focal
    pairs, seen = [], set()
    for reference, versus in focal.items():
        if reference not in conditions:
            continue
        for other in condition_order(conditions):
            pair = frozenset((reference, other))
            if other == reference or pair in seen or (
                    versus is not None and other not in versus):
                continue
            seen.add(pair)
            pairs.append((reference, other))
    return pairs


HOLM_COLUMNS = {"p": "p_holm", "p_t": "p_t_holm",
                "p_wilcoxon": "p_wilcoxon_holm"}
"""Raw p column -> the column of its Holm-corrected value."""


def family_tests(rows, value: str = "objects_placed", focal=None
                 ) -> list[dict]:
    """Every comparison of the study's family (``family_comparisons``) at
    every (factor, level, sensitivity): the Welch test (``p``, its interval
    ``ci_low``/``ci_high``), the paired tests (``paired_difference``,
    ``paired_ci_low``/``high``, ``n_pairs``, ``t_paired``, ``p_t``,
    ``p_wilcoxon``), and each p's Holm-corrected value over the family of
    its kind (``HOLM_COLUMNS``)."""
    good = ok_rows(rows)
    pairs = family_comparisons({r["condition"] for r in good}, focal)
    out = []
    for reference in dict.fromkeys(r for r, _ in pairs):
        others = {o for r, o in pairs if r == reference}
        paired = {_test_key(t): t for t in paired_tests(good, reference,
                                                        value)}
        for test in welch_tests(good, reference, value):
            if test["condition"] not in others:
                continue
            twin = paired[_test_key(test)]
            out.append({**test, "n_pairs": twin["n_pairs"],
                        "paired_difference": twin["mean_difference"],
                        "paired_ci_low": twin["ci_low"],
                        "paired_ci_high": twin["ci_high"],
                        "t_paired": twin["t"], "p_t": twin["p_t"],
                        "w": twin["w"], "p_wilcoxon": twin["p_wilcoxon"]})
    for raw, corrected in HOLM_COLUMNS.items():
        for test, p in zip(out, holm([t[raw] for t in out])):
            test[corrected] = float(p)
    references = list(dict.fromkeys(r for r, _ in pairs))
    conditions = condition_order({t["condition"] for t in out})
    return sorted(out, key=lambda t: (
        references.index(t["reference"]), t["factor"],
        level_order(t["level"]), t["sensitivity"],
        conditions.index(t["condition"])))


def _test_key(test):
    return tuple(test[f] for f in COMPARISON_FIELDS) + (test["condition"],)


def map_cells(rows, reference: str = "reward",
              baselines=("random", "round_robin"),
              value: str = "objects_placed") -> list[dict]:
    """One record per (level, sensitivity, baseline) of a map study:
    ``reference``'s mean minus the baseline's, both n, the Welch 95%
    interval of the difference and the paired one, and the two-tailed
    Welch and paired-t p with their Holm-corrected values over the study's
    family (``family_tests``: every reference-baseline test of the map).
    Every baseline is compared in every cell, never only the better one.
    Cells where the reference or the baseline has no trial are left out."""
    means = {(e["level"], e["sensitivity"], e["condition"]): e["mean"]
             for e in condition_stats(rows, value) if e["n"]}
    out = []
    for test in family_tests(rows, value, {reference: tuple(baselines)}):
        key = (test["level"], test["sensitivity"])
        out.append({
            "level": test["level"], "sensitivity": test["sensitivity"],
            "baseline": test["condition"],
            "reference_mean": means[key + (reference,)],
            "baseline_mean": means[key + (test["condition"],)],
            "difference": test["mean_difference"],
            "n_reference": test["n_reference"], "n_baseline": test["n_other"],
            "ci_low": test["ci_low"], "ci_high": test["ci_high"],
            "n_pairs": test["n_pairs"],
            "paired_ci_low": test["paired_ci_low"],
            "paired_ci_high": test["paired_ci_high"],
            "p_welch": test["p"], "p_welch_holm": test["p_holm"],
            "p_paired": test["p_t"], "p_paired_holm": test["p_t_holm"]})
    return sorted(out, key=lambda c: (level_order(c["level"]),
                                      c["sensitivity"],
                                      list(baselines).index(c["baseline"])))
