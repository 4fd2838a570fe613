"""Studies of many trials: specs, statistics, Markdown, the results file
and the Fig. 5 plot (the runner is tested in test_experiment_runner.py)."""


import numpy as np
import pytest
from scipy import stats

from gazedrake import experiment as ex
from gazedrake.decision.strategies import strategy_names
from gazedrake.experiment import results_file, statistics
from gazedrake.experiment.figures import paper_figure


def _rows(values_by_condition, sensitivity=0.01, factor="", level=""):
    rows = []
    for condition, values in values_by_condition.items():
        for seed, value in enumerate(values):
            rows.append({"condition": condition, "strategy": condition,
                         "sensitivity": sensitivity, "seed": seed,
                         "factor": factor, "level": level, "status": "ok",
                         "objects_placed": value, "fixations": 100 + seed,
                         "grasps_failed": seed, "decisions": 100,
                         "objects_spawned": value + 2,
                         "objects_dropped": 0,
                         "decision_time_median": 0.001 * (seed + 1),
                         "decision_time_p95": 0.002 * (seed + 1),
                         "spawns_skipped": seed % 2})
    return rows


SYNTHETIC = {"reward": [9, 11, 10, 12, 8], "random": [5, 7, 6, 6, 4, 8],
             "round_robin": [7, 7, 8, 6, 9]}


def test_mean_ci_matches_scipy():
    data = np.array(SYNTHETIC["random"], float)
    result = ex.mean_ci(data)
    low, high = stats.t.interval(0.95, len(data) - 1, loc=data.mean(),
                                 scale=stats.sem(data))
    assert result["n"] == 6 and result["mean"] == pytest.approx(6.0)
    assert result["std"] == pytest.approx(data.std(ddof=1))
    assert result["ci_low"] == pytest.approx(low)
    assert result["ci_high"] == pytest.approx(high)


def test_condition_stats_and_welch_tests_against_scipy():
    rows = _rows(SYNTHETIC) + _rows({"reward": [3, 4, 5],
                                     "random": [1, 2, 2]}, sensitivity=0.02)
    rows.append({**rows[0], "status": "error", "objects_placed": None})
    by = {(e["sensitivity"], e["condition"]): e
          for e in ex.condition_stats(rows)}
    assert by[(0.01, "reward")]["n"] == 5 and by[(0.01, "reward")][
        "errors"] == 1
    assert by[(0.01, "reward")]["mean"] == pytest.approx(10.0)
    assert by[(0.01, "reward")]["decision_time_median"] == pytest.approx(
        0.003)
    tests = {(t["sensitivity"], t["condition"]): t
             for t in ex.welch_tests(rows)}
    assert set(tests) == {(0.01, "random"), (0.01, "round_robin"),
                          (0.02, "random")}
    for (sensitivity, condition), test in tests.items():
        a = [r["objects_placed"] for r in rows if r["status"] == "ok"
             and r["sensitivity"] == sensitivity
             and r["condition"] == "reward"]
        b = [r["objects_placed"] for r in rows if r["status"] == "ok"
             and r["sensitivity"] == sensitivity
             and r["condition"] == condition]
        expected = stats.ttest_ind(a, b, equal_var=False)
        assert test["t"] == pytest.approx(expected.statistic)
        assert test["p"] == pytest.approx(expected.pvalue)


def test_markdown_names_every_condition_and_test():
    rows = _rows(SYNTHETIC) + _rows(SYNTHETIC, sensitivity=0.02)
    text = ex.markdown_report(rows)
    for condition in SYNTHETIC:
        assert f"| {condition} |" in text
    assert text.count("reward vs random") == 4   # Welch and paired tables
    assert "| 1 | reward |" in text and "| 2 | reward |" in text
    sweep = ex.markdown_report(_rows(SYNTHETIC, factor="fov_y_deg",
                                     level="40.0"))
    assert "| fov_y_deg | 40.0 |" in sweep


def test_grids_build_the_paper_comparison_and_sweeps():
    grid = ex.ConditionGrid(trials=3, base_seed=10)
    paper = grid.paper()
    assert len(paper) == (3 + 1) * 2 * 3
    assert {s.seed for s in paper} == {10, 11, 12}
    assert len({s.key() for s in paper}) == len(paper)
    oracle = [s for s in paper if s.condition == ex.ORACLE_CONDITION]
    assert oracle and all("oracle" in s.overrides[0] for s in oracle)
    fov = grid.field_of_view([40.0])
    scenario = ex.build_scenario(fov[0], check_files=False)
    assert scenario.camera.focal.y == 40.0
    assert scenario.random_seed == 10
    assert scenario.task.grasp_sensitivity == fov[0].sensitivity
    assert scenario.perception.model_file == \
        "models/observation_model_rendered_fov40_noise1.npz"
    noise = ex.build_scenario(grid.noise([0.5])[0], check_files=False)
    assert noise.perception.observation_noise == 0.5
    fixed = ex.build_scenario(grid.decision_time(["0.5"])[0])
    assert (fixed.arbiter.decision_time, fixed.arbiter.fixed_decision_time
            ) == ("fixed", 0.5)


def test_paired_tests_match_scipy_on_trials_with_the_same_seed():
    rows = _rows({"reward": [9, 11, 10, 12, 8, 7],
                  "random": [5, 7, 6, 6, 4]})
    (test,) = ex.paired_tests(rows)
    a, b = [9, 11, 10, 12, 8], [5, 7, 6, 6, 4]   # seeds 0-4 in both
    assert test["n_pairs"] == 5 and test["condition"] == "random"
    expected = stats.ttest_rel(a, b)
    assert test["t"] == pytest.approx(expected.statistic)
    assert test["p_t"] == pytest.approx(expected.pvalue)
    assert test["p_wilcoxon"] == pytest.approx(stats.wilcoxon(a, b).pvalue)


def test_paired_wilcoxon_is_undefined_when_no_pair_differs():
    (test,) = ex.paired_tests(_rows({"reward": [3, 4, 5],
                                     "random": [3, 4, 5]}))
    assert test["mean_difference"] == 0.0
    assert np.isnan(test["p_wilcoxon"])


def test_summary_names_seeds_failed_grasps_skipped_spawns_and_decisions():
    text = ex.markdown_report(_rows(SYNTHETIC))
    assert "Seeds 0-5" in text
    # grasps_failed is the seed, spawns_skipped the seed's parity
    assert f"Failed grasps: {sum(range(5)) * 2 + sum(range(6))} in all" \
        in text
    assert ("Skipped spawns (both spawn regions full, or the object pool "
            "exhausted): 7 in all") in text
    assert "median 3.00 ms" in text
    assert "paired tests" in text and "p (Wilcoxon)" in text


@pytest.mark.parametrize("override, field", [
    ("perception: {mode: bogus}", "perception.mode"),
    ("perception: {no_such_field: 1}", "perception.no_such_field"),
    ("task: {grasp_sensitivity: -1.0}", "task.grasp_sensitivity"),
])
def test_a_bad_override_names_its_field(override, field):
    spec = ex.TrialSpec("reward", "reward", 0.01, 0, (override,))
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        ex.build_scenario(spec)


# --- the results file ------------------------------------------------------

def _result_row(seed, placed=3):
    return {**_rows({"reward": [placed]})[0], "seed": seed,
            "spec_id": f"id{seed}", "overrides": "[]", "error": "",
            "duration": 5.0}


def test_results_file_round_trips_rows(tmp_path):
    path = tmp_path / "results.csv"
    sink = results_file.ResultsFile(path)
    for seed in range(3):
        sink.write(_result_row(seed, placed=seed + 4))
    sink.close()
    rows = ex.read_rows(path)
    assert [(r["spec_id"], r["objects_placed"]) for r in rows] == [
        ("id0", 4), ("id1", 5), ("id2", 6)]
    assert rows[0]["sensitivity"] == 0.01 and rows[0]["mean_decision_time"] \
        is None


@pytest.mark.parametrize("damage", ["cut mid-row", "cut after a comma",
                                    "changed cell", "no final newline"])
def test_a_torn_row_is_not_done_and_the_next_append_keeps_the_file_readable(
        tmp_path, damage):
    path = tmp_path / "results.csv"
    sink = results_file.ResultsFile(path)
    sink.write(_result_row(0))
    sink.write(_result_row(1))
    sink.close()
    text = path.read_text()
    last = text.rstrip("\n").rfind("\n") + 1
    damaged = {
        "cut mid-row": text[:last + (len(text) - last) // 2],
        "cut after a comma": text[:text.rfind(",") + 1],
        "changed cell": text[:last] + text[last:].replace("reward",
                                                          "random", 1),
        "no final newline": text.rstrip("\n"),
    }[damage]
    path.write_text(damaged)
    expected = ["id0"] if damage != "no final newline" else ["id0", "id1"]
    assert [r["spec_id"] for r in ex.read_rows(path)] == expected
    sink = results_file.ResultsFile(path)
    sink.write(_result_row(2))
    sink.close()
    assert [r["spec_id"] for r in ex.read_rows(path)] == expected + ["id2"]
    import csv
    with path.open(newline="") as stream:
        records = list(csv.reader(stream))
    assert all(len(r) == len(ex.COLUMNS) for r in records)


def test_rows_of_a_file_without_the_check_column_are_read(tmp_path):
    """Results written before rows carried a check stay usable."""
    path = tmp_path / "results.csv"
    old_columns = [c for c in ex.COLUMNS if c not in (
        results_file.CHECK_FIELD, "spawns_skipped")]
    row = _result_row(0)
    path.write_text(",".join(old_columns) + "\n" + ",".join(
        "" if row.get(c) is None else str(row[c]) for c in old_columns)
        + "\n")
    assert [r["spec_id"] for r in ex.read_rows(path)] == ["id0"]
    results_file.ResultsFile(path).close()   # rewritten in today's columns
    assert path.read_text().splitlines()[0] == ",".join(ex.COLUMNS)
    assert [r["spec_id"] for r in ex.read_rows(path)] == ["id0"]


# --- the Fig. 5 plot ---------------------------------------------------------

def test_fig5_legend_fits_inside_the_figure_and_the_axes_width():
    conditions = {name: [3, 4, 5] for name in strategy_names()}
    rows = (_rows(conditions) + _rows(conditions, sensitivity=0.02)
            + _rows({ex.ORACLE_CONDITION: [6, 7, 8]}))
    fig = paper_figure(ex.condition_stats(rows),
                       statistics.family_tests(rows), "title")
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    axes = fig.axes[0].get_window_extent(renderer)
    figure = fig.bbox
    assert len(fig.legends[0].get_texts()) == len(conditions) + 1
    assert legend.width <= axes.width
    assert figure.x0 <= legend.x0 and legend.x1 <= figure.x1
    assert figure.y0 <= legend.y0 and legend.y1 <= axes.y0


# --- multiple tests: Holm over the study's family ----------------------------

def test_holm_matches_a_hand_computed_case():
    # m = 5, the NaN (a planned test that could not be made) counted:
    # 0.005 0.01 0.03 0.04 -> x5 x4 x3 x2 = 0.025 0.04 0.09 0.08, made
    # monotone: 0.025 0.04 0.09 0.09; the same as with a fifth p of 0.4
    # (0.4 x 1, below the running maximum of 0.09, so 0.4 itself).
    assert statistics.holm([0.01, 0.04, 0.03, 0.005, np.nan]) == \
        pytest.approx([0.04, 0.09, 0.09, 0.025, np.nan], nan_ok=True)
    assert statistics.holm([0.01, 0.04, 0.03, 0.005, 0.4]) == \
        pytest.approx([0.04, 0.09, 0.09, 0.025, 0.4])
    assert statistics.holm([0.3, 0.5]) == pytest.approx([0.6, 0.6])
    assert statistics.holm([0.6, 0.9]) == pytest.approx([1.0, 1.0])
    assert len(statistics.holm([])) == 0


def _family_rows():
    values = {"reward": [9, 11, 10, 12, 8], "random": [5, 7, 6, 6, 4],
              "round_robin": [7, 7, 8, 6, 9], "static": [0, 0, 1, 0, 0],
              "reward_horizon": [10, 11, 9, 12, 10]}
    return [r for level in ("zero", "paper") for sensitivity in (0.01, 0.02)
            for r in _rows(values, sensitivity, "decision_time", level)]


def test_the_family_is_every_focal_comparison_at_every_level_once():
    tests = statistics.family_tests(_family_rows())
    pairs = {(t["reference"], t["condition"]) for t in tests}
    assert pairs == {("reward", "random"), ("reward", "round_robin"),
                     ("reward", "static"), ("reward", "reward_horizon"),
                     ("reward_horizon", "random"),
                     ("reward_horizon", "round_robin")}
    assert len(tests) == 6 * 2 * 2      # every level and sensitivity
    for raw, corrected in statistics.HOLM_COLUMNS.items():
        assert [t[corrected] for t in tests] == pytest.approx(
            statistics.holm([t[raw] for t in tests]), nan_ok=True)
    assert all(t["p_holm"] >= t["p"] for t in tests)
    reward_random = next(t for t in tests if t["condition"] == "random"
                         and t["reference"] == "reward")
    (welch,) = [t for t in ex.welch_tests(_family_rows())
                if t["condition"] == "random" and t["level"] ==
                reward_random["level"] and t["sensitivity"] ==
                reward_random["sensitivity"]]
    assert reward_random["p"] == welch["p"]
    text = ex.markdown_report(_family_rows())
    assert "reward_horizon vs round_robin" in text
    assert "family of 24 comparisons" in text


def test_a_focal_strategy_added_to_the_list_gets_its_own_tests(
        monkeypatch):
    monkeypatch.setitem(statistics.FOCAL_COMPARISONS, "static",
                        ("random",))
    pairs = {(t["reference"], t["condition"])
             for t in statistics.family_tests(_family_rows())}
    assert ("static", "random") in pairs and ("reward", "static") in pairs
    assert ("static", "reward") not in pairs


def test_intervals_of_the_difference_match_scipy():
    rows = _rows(SYNTHETIC)
    (test,) = [t for t in statistics.family_tests(rows)
               if t["condition"] == "random"]
    a, b = np.array(SYNTHETIC["reward"], float), np.array(
        SYNTHETIC["random"], float)
    interval = stats.ttest_ind(a, b, equal_var=False).confidence_interval()
    assert (test["ci_low"], test["ci_high"]) == pytest.approx(
        (interval.low, interval.high))
    paired = stats.ttest_rel(a, b[:5]).confidence_interval()
    assert (test["paired_ci_low"], test["paired_ci_high"]) == \
        pytest.approx((paired.low, paired.high))
