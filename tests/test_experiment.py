"""Studies of many trials: statistics, Markdown, parallel runs, resume."""

import dataclasses as dc

import numpy as np
import pytest
from scipy import stats

from gazedrake import experiment as ex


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
                         "decision_time_p95": 0.002 * (seed + 1)})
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
    assert text.count("reward vs random") == 2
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
    scenario = ex.build_scenario(fov[0])
    assert scenario.camera.focal.y == 40.0
    assert scenario.random_seed == 10
    assert scenario.task.grasp_sensitivity == fov[0].sensitivity
    noise = ex.build_scenario(grid.noise([0.5])[0])
    assert noise.perception.observation_noise == 0.5
    fixed = ex.build_scenario(grid.decision_time(["0.5"])[0])
    assert (fixed.arbiter.decision_time, fixed.arbiter.fixed_decision_time
            ) == ("fixed", 0.5)


TINY = ex.ConditionGrid(strategies=("reward",), sensitivities=(0.02,),
                        trials=2, duration=5.0,
                        overrides=("arbiter: {decision_time: zero}",))
BAD = dc.replace(TINY.paper(oracle=False)[0], condition="bad",
                 overrides=("perception: {mode: bogus}",))
SUMMARY_FIELDS = ("objects_placed", "objects_spawned", "objects_dropped",
                  "options_run_right", "options_run_left",
                  "options_failed_right", "options_failed_left",
                  "fixations", "grasps_failed", "mean_decision_time",
                  "decision_time_median", "decision_time_p95")


@pytest.fixture(scope="module")
def two_studies(tmp_path_factory):
    """The same tiny study twice, into two CSV files."""
    folder = tmp_path_factory.mktemp("study")
    specs = TINY.paper(oracle=False) + [BAD]
    runs = [ex.run_trials(specs, workers=1, progress=False,
                          csv_path=folder / f"run{i}.csv")
            for i in range(2)]
    return specs, runs, folder


def test_run_trials_gives_rows_with_spec_and_summary_fields(two_studies):
    specs, (rows, _), _ = two_studies
    assert [r["seed"] for r in rows] == [s.seed for s in specs]
    for row in rows[:2]:
        assert row["status"] == "ok", row["error"]
        for field in ex.SPEC_FIELDS + SUMMARY_FIELDS:
            assert row[field] is not None, field
        assert row["fixations"] > 0 and row["decision_time_p95"] == 0.0


def test_same_seeds_give_same_results(two_studies):
    _, (first, second), folder = two_studies
    for a, b in zip(first[:2], second[:2]):
        assert (a["objects_placed"], a["fixations"], a["options_run_left"]
                ) == (b["objects_placed"], b["fixations"],
                      b["options_run_left"])
    saved = ex.read_rows(folder / "run0.csv")
    assert sorted(r["fixations"] or 0 for r in saved) == sorted(
        r.get("fixations") or 0 for r in first)


def test_failing_spec_is_an_error_row(two_studies):
    _, (rows, _), _ = two_studies
    assert rows[-1]["status"] == "error"
    assert "perception.mode" in rows[-1]["error"]


def test_resume_skips_specs_already_in_the_csv(two_studies, monkeypatch):
    specs, (rows, _), folder = two_studies

    def fail(*args, **kwargs):
        raise AssertionError("a finished spec ran again")
    monkeypatch.setattr(ex, "_run_pool", fail)
    again = ex.run_trials(specs, workers=1, progress=False,
                          csv_path=folder / "run0.csv")
    assert [r["spec_id"] for r in again] == [r["spec_id"] for r in rows]
    assert [r.get("objects_placed") for r in again] == [
        r.get("objects_placed") for r in rows]
    assert len(ex.read_rows(folder / "run0.csv")) == len(specs)


def test_retry_failed_runs_only_the_failed_specs(two_studies, monkeypatch,
                                                 tmp_path):
    specs, _, folder = two_studies
    path = tmp_path / "copy.csv"
    path.write_text((folder / "run1.csv").read_text())
    ran = []

    def fake_pool(todo, base_yaml, *args):
        results, sink, bar = args[-4], args[-3], args[-2]
        for key, spec in list(todo.items()):
            ran.append(spec)
            row = ex.run_one(dc.replace(spec, overrides=()), base_yaml)
            ex._finish(key, {**row, "spec_id": key}, todo, results, sink,
                       bar)
    monkeypatch.setattr(ex, "_run_pool", fake_pool)
    rows = ex.run_trials(specs, workers=1, progress=False, csv_path=path,
                         retry_failed=True)
    assert ran == [BAD]
    assert rows[-1]["status"] == "ok"
    assert [r["status"] for r in ex.read_rows(path)] == ["ok"] * 3


def test_script_writes_results_summary_and_figure(tmp_path, capsys):
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "scripts" / \
        "run_experiment.py"
    module_spec = importlib.util.spec_from_file_location("run_experiment",
                                                         path)
    script = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(script)
    assert script.main([
        "--study", "decision_time", "--values", "zero", "--strategies",
        "random", "round_robin", "--trials", "2", "--duration", "3",
        "--workers", "1", "--output", str(tmp_path), "--no-progress",
        "--no-logs"]) == 0
    for name in ("results.csv", "summary.md", "decision_time_sweep.png",
                 "base_scenario.yaml"):
        assert (tmp_path / name).stat().st_size > 0, name
    out = capsys.readouterr().out
    assert "| decision_time | zero | 1 | round_robin |" in out
