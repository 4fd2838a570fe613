"""The studies: the fig5 and map grids (counts, paired seeds,
per-noise model files), the hand-eye analysis on a synthetic log with
known answers, the map figure from a synthetic table, and the script's
fig5 -> hand_eye path on short trials."""

import gzip
import json
import math

import numpy as np
import pytest
from conftest import REPOSITORY, load_script

from gazedrake import scenario as scenario_module
from gazedrake.decision import decision_time
from gazedrake.decision.strategies import fig5_strategies, strategy_entry, strategy_names
from gazedrake.experiment import hand_eye, specs, studies
from gazedrake.experiment.figures import map_figure
from gazedrake.experiment.statistics import family_tests, map_cells
from gazedrake.perception.model.observation_model import read_learnt_setting


def _seeds_by_group(grid_specs):
    groups = {}
    for s in grid_specs:
        groups.setdefault((s.level, s.sensitivity, s.condition),
                          []).append(s.seed)
    return groups


def test_fig5_grid_has_every_strategy_oracle_sensitivity_and_decision_time():
    grid = specs.ConditionGrid(trials=3, base_seed=10, duration=5.0)
    built = grid.fig5(["zero", "measured"])
    conditions = fig5_strategies() + (specs.ORACLE_CONDITION,)
    assert len(built) == len(conditions) * 2 * 2 * 3
    groups = _seeds_by_group(built)
    assert len(groups) == len(conditions) * 2 * 2
    assert all(seeds == [10, 11, 12] for seeds in groups.values())
    assert {s.level for s in built} == {"zero", "measured"}
    assert all(s.overrides[-1] == f"arbiter: {{decision_time: {s.level}}}"
               for s in built)
    assert "arm_targets" not in {s.condition for s in built}
    scenario = specs.build_scenario(
        next(s for s in built if s.condition == specs.ORACLE_CONDITION
             and s.level == "zero"))
    assert scenario.perception.mode == "oracle"
    assert scenario.arbiter.decision_time == "zero"


def test_fig5_runs_strategies_and_charge_modes_the_scenario_offers():
    assert set(fig5_strategies()) <= set(strategy_names())
    assert {"reward", "reward_horizon", "sprague_ballard", "random", "round_robin", "static"} <= set(fig5_strategies())
    assert "arm_targets" not in fig5_strategies()
    assert decision_time.PAPER in scenario_module.DECISION_TIME_MODES
    assert specs.fig5_decision_times() == ("zero", "paper")
    built = specs.ConditionGrid(trials=1).fig5()
    assert {s.condition for s in built} >= {"static", "reward"}
    assert {s.level for s in built} == {"zero", "paper"}


def test_map_grid_covers_every_cell_with_paired_seeds_and_per_cell_models():
    grid = specs.ConditionGrid(sensitivities=(0.005, 0.01, 0.02), trials=2)
    fovs, noises = (30.0, 38.6, 50.0), (0.5, 1.0, 2.0)
    built = grid.map(fovs, noises)
    assert len(built) == 3 * 3 * 3 * 3 * 2
    groups = _seeds_by_group(built)
    assert len(groups) == 27 * 3 and all(v == [0, 1]
                                         for v in groups.values())
    by_cell = {(specs.parse_map_level(s.level), s.sensitivity)
               for s in built}
    assert len(by_cell) == 27
    for spec in built:
        fov, noise = specs.parse_map_level(spec.level)
        model = specs.observation_model_path("projection", fov, noise)
        default_cell = (fov, noise) == (38.6, specs.DEFAULT_MODEL_NOISE)
        assert (model is None) == default_cell
        assert (model is None) or model in spec.overrides[-1]
    assert specs.observation_model_path("projection", 38.6, 0.5) == \
        "models/observation_model_projection_noise0.5.npz"
    assert specs.observation_model_path("projection", 30.0, 1.0) == \
        "models/observation_model_projection_fov30_noise1.npz"
    spec = next(s for s in grid.map(fovs, noises, "rendered")
                if s.level == specs.map_level(30.0, 0.5))
    scenario = specs.build_scenario(spec, check_files=False)
    assert studies.fov_y_degrees(scenario.camera) == pytest.approx(30.0)
    assert scenario.perception.detector == "rendered"
    assert scenario.perception.observation_noise == 0.5
    assert scenario_module.observation_model_file(scenario.perception) == \
        "models/observation_model_rendered_fov30_noise0.5.npz"
    assert all(specs.build_scenario(s, check_files=False).arbiter.decision_time == "zero" for s in built)
    default = specs.build_scenario(next(
        s for s in built if s.level == specs.map_level(38.6, 1.0)))
    assert scenario_module.observation_model_file(default.perception) == \
        scenario_module.PerceptionConfig().projection_model_file


def test_map_fields_of_view_follow_the_base_scenario():
    assert specs.map_fovs(50.0) == (30.0, 40.0, 50.0, 60.0)
    assert specs.map_fovs(30.0) == (18.0, 24.0, 30.0, 36.0)
    assert specs.map_fovs(38.6) == (23.2, 30.9, 38.6, 46.3)


def test_the_learn_command_makes_a_model_file(tmp_path):
    import subprocess
    import sys
    output = tmp_path / "model.npz"
    setting = specs.model_setting("projection", 30.9, 0.5)
    command = scenario_module.learn_model_command(setting, str(output), 1)
    run = subprocess.run([sys.executable, *command, "--points", "300"],
                         cwd=REPOSITORY, capture_output=True, text=True,
                         env={"PYTHONPATH": str(REPOSITORY),
                              "PATH": "/usr/bin:/bin"}, timeout=300)
    assert run.returncode == 0, run.stderr
    assert output.with_suffix(".png").exists()
    assert read_learnt_setting(output) == setting


# --- hand-eye timing on a synthetic log ------------------------------------

GRASP_SITE = [0.25, -0.10, 0.02]
SEARCH_SITE = [0.25, 0.12, 0.02]
ELSEWHERE = [0.27, 0.0, 0.02]
CENTRE = hand_eye.PRINCIPAL_POINT_PX


def _synthetic_events():
    """Reach 1: gaze foveates the target before the hand and stays past
    the grasp's end. Reach 2: the only look is aimed at the target's spawn
    position but its image holds the target 11 px off the centre (not
    foveated). Reach 3 (the object re-placed, no grasp after): one
    foveating fixation of zero dwell (the next command comes as it
    settles), before the hand arrives."""
    e = []
    count = [0]

    def fixation(t, point, settle, seen=None):
        count[0] += 1
        e.append({"time": t, "event": "fixation_start",
                  "fixation": count[0], "point": point,
                  "settle_time": settle})
        seen = seen or {}
        e.append({"time": settle, "event": "fixation",
                  "fixation": count[0], "point": point, "seen": list(seen),
                  "pixels": [500] * len(seen),
                  "centroids": [list(c) for c in seen.values()]})

    def option(arm, name, target, t0, t1, success=True):
        e.append({"time": t0, "event": "option_start", "arm": arm,
                  "option": name, "target": target})
        e.append({"time": t1, "event": "option_end", "arm": arm,
                  "option": name, "target": target, "success": success})

    def near(du, dv=0.0):
        return (CENTRE[0] + du, CENTRE[1] + dv)

    e.append({"time": 0.0, "event": "spawn", "entity": 2,
              "position": GRASP_SITE})
    e.append({"time": 0.0, "event": "spawn", "entity": 3,
              "position": SEARCH_SITE})
    fixation(0.0, ELSEWHERE, 0.75, {2: (50.0, 100.0)})
    option("right", "moveToObject", 2, 0.5, 3.0)        # reach 1
    fixation(1.0, GRASP_SITE, 1.5, {2: near(1.0, 1.0)})  # gaze arrives 1.5
    fixation(2.0, GRASP_SITE, 2.3, {2: near(-1.0, -1.0)})   # same visit
    option("right", "graspObject", 2, 3.0, 6.0)
    fixation(6.5, ELSEWHERE, 7.0, {2: (100.0, 119.0)})   # gaze leaves 6.5
    option("left", "moveToObject", 3, 7.0, 9.5)          # reach 2
    fixation(8.0, SEARCH_SITE, 8.5, {3: near(11.0)})     # not foveated
    option("left", "graspObject", 3, 9.5, 12.0, success=False)
    fixation(12.5, ELSEWHERE, 13.0)
    e.append({"time": 20.0, "event": "release", "entity": 2,
              "outcome": "on_table", "palm": [0.22, -0.15, 0.08]})
    option("right", "moveToObject", 2, 21.0, 23.0)       # reach 3
    fixation(22.0, [0.22, -0.15, 0.02], 22.5, {2: near(0.0, 5.0)})
    fixation(22.5, ELSEWHERE, 23.25)                     # zero dwell
    option("right", "moveToTable", -1, 23.0, 25.0)       # no grasp
    return sorted(e, key=lambda x: x["time"])


def test_hand_eye_timing_of_a_synthetic_log_has_the_known_answers():
    reaches = hand_eye.reach_timings(_synthetic_events(), end_time=30.0)
    assert [r["target"] for r in reaches] == [2, 3, 2]
    first, unseen, no_grasp = reaches
    assert first["hand_arrival"] == 3.0 and first["grasp_end"] == 6.0
    assert first["arrival"] == pytest.approx(1.5 - 3.0)
    assert first["departure"] == pytest.approx(6.5 - 6.0)
    assert first["dwell"] == pytest.approx(6.0 - 1.5)
    assert first["gaze_on_at_hand_arrival"] and first["gaze_on_at_grasp_end"]
    assert first["last_image_at_hand_arrival"] and first["grasp_held"]
    assert first["last_image_at_grasp_end"]
    # a look aimed at the spawn position that did not foveate the target
    assert math.isnan(unseen["arrival"]) and math.isnan(unseen["departure"])
    assert not unseen["grasp_held"] and unseen["dwell"] == 0.0
    assert not unseen["last_image_at_hand_arrival"]
    assert no_grasp["arrival"] == pytest.approx(22.5 - 23.0)
    assert no_grasp["dwell"] == 0.0
    assert not no_grasp["gaze_on_at_hand_arrival"]   # gaze has moved on
    assert no_grasp["last_image_at_hand_arrival"]    # but saw it last
    assert math.isnan(no_grasp["grasp_end"])
    assert math.isnan(no_grasp["departure"])
    assert not no_grasp["gaze_on_at_grasp_end"]
    summary = hand_eye.timing_summary(reaches)
    assert summary["reaches"] == 3
    assert summary["fraction_gaze_visited"] == pytest.approx(2 / 3)
    assert summary["fraction_gaze_led"] == 1.0
    assert summary["fraction_on_at_hand_arrival"] == pytest.approx(1 / 3)
    assert summary["fraction_on_at_grasp_end"] == pytest.approx(1 / 2)
    assert summary["fraction_last_image_at_hand_arrival"] == \
        pytest.approx(2 / 3)
    assert summary["fraction_left_after_grasp"] == 1.0
    assert summary["departure_median"] == pytest.approx(0.5)


def test_look_bases_count_each_strategys_logged_reason():
    horizon = [{"basis": "value"}, {"basis": "search"}, {"basis": "fallback"}, {"basis": "value"}]
    assert hand_eye.look_bases(horizon) == {"value": 2, "search": 1, "fallback": 1}
    reward = [{"fallback": 0.0}, {"fallback": 1.0}, {"fallback": 1.0}]
    assert hand_eye.look_bases(reward) == {"value": 1, "search": 0, "fallback": 2}
    assert hand_eye.look_bases([{"time": 1.0}, {}]) == {}   # a baseline logs no reason


def test_the_look_basis_table_gives_mean_shares_and_the_fallback_range():
    table = hand_eye.markdown_look_bases({"reward, 1 cm": [
        {"value": 3, "search": 0, "fallback": 1}, {"value": 1, "search": 0, "fallback": 3}]})
    assert "| reward, 1 cm | 2 | 4 | 50.0% | 0.0% | 50.0% | 25.0%-75.0% |" in table


def test_a_smaller_foveal_radius_misses_a_fixation_beside_the_centre():
    events = _synthetic_events()
    wide = hand_eye.reach_timings(events, radius_px=12.0)
    tight = hand_eye.reach_timings(events, radius_px=1.0)
    assert np.isfinite(wide[0]["arrival"]) and np.isfinite(wide[1]["arrival"])
    assert math.isnan(tight[0]["arrival"])


def test_a_log_without_pixel_positions_is_refused():
    events = [{k: v for k, v in e.items() if k != "centroids"}
              for e in _synthetic_events()]
    with pytest.raises(ValueError, match="centroids"):
        hand_eye.reach_timings(events)


def test_the_foveal_radius_is_one_degree_of_the_scenarios_camera():
    from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config
    intrinsics = intrinsics_from_camera_config(
        scenario_module.Scenario().camera)
    assert hand_eye.PRINCIPAL_POINT_PX == (intrinsics.cx, intrinsics.cy)
    assert hand_eye.FOVEAL_RADIUS_PX == pytest.approx(
        intrinsics.fy * math.tan(math.radians(1.0)), abs=0.05)


def test_every_log_form_reads_to_the_same_events(tmp_path):
    events = _synthetic_events()
    with gzip.open(tmp_path / "a.json.gz", "wt") as stream:
        json.dump({"spec": {}, "summary": {}, "events": events}, stream)
    (tmp_path / "b.json").write_text(json.dumps({"summary": {},
                                                 "events": events}))
    lines = [{"event": "header", "scenario": ""}, *events,
             {"event": "summary", "objects_placed": 0}]
    (tmp_path / "c.jsonl").write_text(
        "\n".join(json.dumps(e) for e in lines) + "\n")
    for name in ("a.json.gz", "b.json", "c.jsonl"):
        assert hand_eye.read_trial_events(tmp_path / name) == events


# --- the map from a synthetic results table --------------------------------

def _map_rows():
    """Reward is 3 ahead of both baselines at (fov 40, noise 2, 1 cm) and
    equal to them (noisy) everywhere else."""
    rng = np.random.default_rng(0)
    rows = []
    for fov in (30.0, 40.0):
        for noise in (1.0, 2.0):
            for sensitivity in (0.01, 0.02):
                for condition in ("reward", "random", "round_robin"):
                    lead = 3 if (condition == "reward" and fov == 40.0
                                 and noise == 2.0
                                 and sensitivity == 0.01) else 0
                    for seed in range(8):
                        rows.append({
                            "condition": condition, "strategy": condition,
                            "sensitivity": sensitivity, "seed": seed,
                            "factor": specs.MAP_FACTOR,
                            "level": specs.map_level(fov, noise),
                            "status": "ok", "objects_placed":
                            20 + lead + seed % 3 + int(rng.integers(0, 2))})
    return rows


def test_map_cells_compare_reward_with_every_baseline_in_every_cell(
        tmp_path):
    rows = _map_rows()
    cells = map_cells(rows)
    assert len(cells) == 8 * 2            # both baselines in every cell
    assert {c["baseline"] for c in cells} == {"random", "round_robin"}
    for cell in cells:
        mean = {c: np.mean([r["objects_placed"] for r in rows
                            if r["condition"] == c and r["level"]
                            == cell["level"] and r["sensitivity"]
                            == cell["sensitivity"]])
                for c in ("reward", cell["baseline"])}
        assert cell["difference"] == pytest.approx(
            mean["reward"] - mean[cell["baseline"]])
        assert cell["n_reference"] == cell["n_baseline"] == 8
        assert cell["ci_low"] < cell["difference"] < cell["ci_high"]
        assert cell["p_welch_holm"] >= cell["p_welch"]
    led = [c for c in cells if c["p_welch_holm"] < 0.05]
    assert {(c["level"], c["sensitivity"]) for c in led} == {
        (specs.map_level(40.0, 2.0), 0.01)}
    fig = map_figure(cells, "synthetic")
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 2 * 2          # noise levels x baselines
    assert sorted(ax.get_title() for ax in panels)[0] == \
        "reward − random, noise x1"
    assert min(t.get_fontsize() for ax in panels for t in ax.texts) >= 10
    assert fig.get_figwidth() <= 9.0     # shown at ~900 px, fonts as set
    starred = [t.get_text() for ax in panels for t in ax.texts
               if "*" in t.get_text()]
    assert len(starred) == len(led) and all(t.startswith("+")
                                            for t in starred)
    studies.write_map(rows, tmp_path, "synthetic")
    for name in ("map.png", "summary.md", "results.csv"):
        assert (tmp_path / name).stat().st_size > 0
    summary = (tmp_path / "summary.md").read_text()
    assert "| 2 | 40 | 1 | random | 8/8 |" in summary
    assert "| 2 | 40 | 1 | round_robin | 8/8 |" in summary
    assert "family of 16 reward-baseline tests" in summary


def _fig5_rows(levels=("zero", "paper")):
    """Trials as the fig5 grid runs them: reward at every level, the
    baselines (charged nothing) at the first only."""
    return [{**r, "factor": "decision_time", "level": level,
             "duration": 300.0, "spec_id": f"{level}{i}",
             "overrides": f'["arbiter: {{decision_time: {level}}}"]'}
            for level in levels
            for i, r in enumerate(_map_rows())
            if r["level"] == specs.map_level(30.0, 1.0)
            and specs.run_level(r["strategy"], level, levels) == level]


def test_fig5_results_report_uncharged_conditions_under_both_levels(
        tmp_path, monkeypatch):
    from gazedrake.experiment import figures
    drawn = []
    paper_figure = figures.paper_figure
    monkeypatch.setattr(figures, "paper_figure", lambda *a, **k: drawn.append(
        paper_figure(*a, **k)) or drawn[-1])
    rows = _fig5_rows()
    assert {r["condition"] for r in rows if r["level"] == "paper"} == {
        "reward"}
    paths = studies.write_fig5(rows, tmp_path, "synthetic")
    assert sorted(p.name for p in paths) == [
        "objects_placed_decision_time_paper.png",
        "objects_placed_decision_time_zero.png"]
    assert (tmp_path / "results.csv").read_text().count("\n") == \
        len(rows) + 1                      # the trials that ran, once
    summary = (tmp_path / "summary.md").read_text()
    assert "| decision_time | paper | 1 | random | 8 |" in summary
    assert "random, round_robin: charged no decision time" in summary
    assert f"{len(rows)} trials ok" in summary
    for fig in drawn:                      # every condition, no pool line
        ax = fig.axes[0]
        assert len(ax.containers) >= 3
        assert not [line for line in ax.lines
                    if line.get_linestyle() == "--"]


def test_fig5_runs_a_condition_charged_nothing_once():
    built = specs.ConditionGrid(trials=2).fig5(["zero", "paper"])
    at = {(s.condition, s.level) for s in built}
    for strategy in fig5_strategies():
        charged = specs.charged_under_paper(strategy)
        assert ((strategy, "paper") in at) == charged
        assert (strategy, "zero") in at
    assert (specs.ORACLE_CONDITION, "paper") in at     # reward: charged
    assert not specs.charged_under_paper("random") and specs.charged_under_paper("reward")
    # Sprague and Ballard's gaze does not deliberate, but "paper" charges its 0.3 s fixation
    assert not strategy_entry("sprague_ballard").deliberates and ("sprague_ballard", "paper") in at
    measured = specs.ConditionGrid(trials=1).fig5(["zero", "measured"])
    assert ("random", "measured") in {(s.condition, s.level)
                                      for s in measured}


def test_the_learnt_study_runs_fig5s_grid_on_the_policys_detector_without_the_oracle():
    built = specs.ConditionGrid().learnt()
    at = {(s.condition, s.level) for s in built}
    assert at == {(c, "zero") for c in specs.LEARNT_STUDY_STRATEGIES} | {
        ("reward", "paper"), ("reward_horizon", "paper")}     # the others are charged nothing
    assert len(built) == 8 * 2 * 15
    assert all(seeds == list(range(15)) for seeds in _seeds_by_group(built).values())
    scenario = specs.build_scenario(next(s for s in built if s.condition == "learnt"))
    assert scenario.perception.detector == specs.LEARNT_DETECTOR == "projection"
    assert scenario.arbiter.strategy == "learnt" and scenario.arbiter.decision_time == "zero"


def _learnt_rows():
    """The learnt study's trials: the learnt policy as trained 4 behind every
    model-based strategy and baseline at 1 cm, level with them elsewhere;
    its argmax 4 ahead at 2 cm."""
    rng = np.random.default_rng(1)
    built = specs.ConditionGrid(trials=8).learnt()
    return [{"condition": s.condition, "strategy": s.strategy, "sensitivity": s.sensitivity,
             "seed": s.seed, "factor": s.factor, "level": s.level, "status": "ok", "duration": 300.0,
             "spec_id": s.key(), "overrides": json.dumps(list(s.overrides)),
             "objects_placed": 40 + s.seed % 3 + int(rng.integers(0, 2))
             - 4 * (s.condition == "learnt" and s.sensitivity == 0.01)
             + 4 * (s.condition == "learnt_greedy" and s.sensitivity == 0.02)}
            for s in built]


def test_the_learnt_studys_family_is_each_play_of_the_policy_against_each_other_strategy(tmp_path):
    studies.write_fig5(_learnt_rows(), tmp_path, "synthetic", focal=specs.LEARNT_FAMILY)
    summary = (tmp_path / "summary.md").read_text()
    assert "family of 32 comparisons" in summary
    assert "(the focal strategies, learnt, learnt_greedy, against" in summary
    tests = family_tests(studies.with_uncharged_copies(_learnt_rows()), focal=specs.LEARNT_FAMILY)
    assert len(tests) == 32
    others = ("reward", "reward_horizon", "random", "round_robin")
    assert {(t["reference"], t["condition"], t["level"], t["sensitivity"]) for t in tests} == {
        (learnt, other, level, cm) for learnt in ("learnt", "learnt_greedy") for other in others
        for level in ("zero", "paper") for cm in (0.01, 0.02)}
    found = {(t["reference"], t["sensitivity"]) for t in tests if t["p_holm"] < 0.05}
    assert found == {("learnt", 0.01), ("learnt_greedy", 0.02)}
    assert all(t["mean_difference"] < -3 for t in tests if (t["reference"], t["sensitivity"]) == ("learnt", 0.01))
    from gazedrake.experiment.figures import paper_figure
    from gazedrake.experiment.statistics import condition_stats
    zero = [r for r in studies.with_uncharged_copies(_learnt_rows()) if r["level"] == "zero"]
    figure = paper_figure(condition_stats(zero), [t for t in tests if t["level"] == "zero"], "synthetic")
    assert "learnt differs from it" in figure.axes[0].get_title()
    stars = [text for text in figure.axes[0].texts if text.get_text() in ("*", "**")]
    assert len(stars) == 4          # above the four others at 1 cm: the first focal strategy's tests only


# --- the script: fig5 then hand_eye on its logs ----------------------------

def _script():
    return load_script("run_experiment")


def test_fig5_then_hand_eye_from_its_logs(tmp_path, capsys, monkeypatch):
    from gazedrake.experiment import figures
    drawn = []
    paper_figure = figures.paper_figure
    monkeypatch.setattr(figures, "paper_figure", lambda *a, **k: drawn.append(
        paper_figure(*a, **k)) or drawn[-1])
    common = ["--strategies", "round_robin", "--no-oracle",
              "--sensitivities", "0.01", "--decision-times", "zero",
              "--trials", "1", "--duration", "12", "--workers", "1",
              "--no-progress", "--output", str(tmp_path / "out")]
    script = _script()
    assert script.main(["--study", "fig5", "--results",
                        str(tmp_path / "fig5")] + common) == 0
    assert (tmp_path / "fig5" / "objects_placed_decision_time_zero.png"
            ).exists()
    assert drawn and not [line for line in drawn[0].axes[0].lines
                          if line.get_linestyle() == "--"]   # no pool line
    assert script.main(["--study", "hand_eye", "--results",
                        str(tmp_path / "hand_eye")] + common) == 0
    summary = (tmp_path / "hand_eye" / "summary.md").read_text()
    assert "from 1 trial logs (0 good trials had no log)" in summary
    assert "| round_robin |" in summary and "Johansson" in summary
    reaches = (tmp_path / "hand_eye" / "reaches.csv").read_text()
    assert reaches.startswith("condition,strategy,sensitivity")
    assert (tmp_path / "out" / "summary.md").exists()   # fig5's, kept


def test_the_learnt_study_runs_from_the_command_and_writes_its_family(tmp_path):
    assert _script().main([
        "--study", "learnt", "--strategies", "learnt", "random", "--sensitivities", "0.01", "--trials", "2",
        "--duration", "6", "--workers", "1", "--no-progress", "--output", str(tmp_path / "out"),
        "--results", str(tmp_path / "learnt")]) == 0
    summary = (tmp_path / "learnt" / "summary.md").read_text()
    assert "family of 1 comparisons" in summary and "(the focal strategies, learnt, against" in summary
    assert "learnt, against" in (tmp_path / "out" / "summary.md").read_text()   # the run's own summary too


def test_a_map_without_its_models_names_them_and_exit_code_2(tmp_path,
                                                             capsys):
    code = _script().main(["--study", "map", "--noises", "0.123",
                           "--output", str(tmp_path), "--trials", "1"])
    assert code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "0.123" in error
    assert "--learn-models" in error


def test_report_only_rewrites_the_result_files_from_results_csv(tmp_path):
    studies.write_fig5(_fig5_rows(), tmp_path, "synthetic")
    csv_before = (tmp_path / "results.csv").read_text()
    (tmp_path / "summary.md").unlink()
    script = _script()
    assert script.main(["--study", "fig5", "--report-only", "--results",
                        str(tmp_path)]) == 0
    summary = (tmp_path / "summary.md").read_text()
    assert "| decision_time | paper | 1 | random | 8 |" in summary
    assert (tmp_path / "results.csv").read_text() == csv_before
    with pytest.raises(SystemExit) as stop:
        script.main(["--study", "hand_eye", "--report-only"])
    assert stop.value.code == 2
