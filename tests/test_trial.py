"""Whole trials: determinism, the main script and its errors, the
committed block diagram."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import deterministic_scenario
from pydrake.systems.analysis import Simulator

from gazedrake.diagram import MakeGazeStation
from gazedrake.event_clock import EventClock
from gazedrake.trial import RunTrial, TrialSummary

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def two_runs():
    scenario = deterministic_scenario(seconds_per_trial=40.0)
    return [RunTrial(scenario) for _ in range(2)]


def test_same_seed_gives_identical_trial_log(two_runs):
    first, second = two_runs
    assert first.log.events == second.log.events
    assert first.summary == second.summary


def _logged_events(output: Path) -> list:
    """The events of a ``simulate.py`` trial log (no header, no summary)."""
    lines = (output / "trial_log.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    return [record for record in records if record.get("event") not in ("header", "summary")]


def test_two_processes_of_one_seed_log_the_same_trial(tmp_path):
    """The same seed on the same installation, in two fresh processes (so
    kernels compiled or loaded anew in each): the same events, every float
    to the bit."""
    runs = []
    for name in ("first", "second"):
        output = tmp_path / name
        subprocess.run([sys.executable, "scripts/simulate.py", "--duration", "30", "--seed", "4", "--no-replay",
                        "--output", str(output), "--set",
                        "{perception: {detector: projection}, arbiter: {decision_time: zero}}"],
                       cwd=ROOT, check=True, capture_output=True, timeout=600)
        runs.append(_logged_events(output))
    assert len(runs[0]) > 100
    assert runs[0] == runs[1]


def test_a_qmdp_trial_places_objects_and_logs_each_placement(two_runs):
    """The default scenario: the Q-MDP option policy with reward-based
    gaze over the particle-filter memory."""
    summary = two_runs[0].summary
    assert summary["objects_placed"] >= 2
    assert summary["fixations"] > 10
    log = two_runs[0].log
    assert log.count("release", outcome="placed") == summary[
        "objects_placed"]


def test_two_contexts_of_one_diagram_count_apart():
    """The summary's counts live in each context's state: a context run
    for 10 s beside one run for 20 s counts what a 10 s trial counts."""
    station = MakeGazeStation(deterministic_scenario(seconds_per_trial=20.0))
    longer, shorter = Simulator(station.diagram), Simulator(station.diagram)
    for simulator, until in ((longer, 20.0), (shorter, 10.0)):
        simulator.Initialize()
        EventClock(simulator).AdvanceTo(until)
    counted = TrialSummary(station, shorter.get_context(), 10.0)
    alone = RunTrial(deterministic_scenario(seconds_per_trial=10.0)).summary
    keys = ("objects_spawned", "objects_placed", "spawns_skipped",
            "options_run", "options_failed", "fixations", "fixation_targets",
            "grasps_failed")
    assert {k: counted[k] for k in keys} == {k: alone[k] for k in keys}
    assert TrialSummary(station, longer.get_context(), 20.0)["fixations"] \
        > counted["fixations"]


def test_state_counters_agree_with_the_log():
    """The counts kept in the systems' states are the events in the log
    (test_world checks the failed-grasp and skipped-spawn counters on
    their own)."""
    result = RunTrial(deterministic_scenario(seconds_per_trial=60.0))
    summary, log = result.summary, result.log
    assert summary["grasps_failed"] == log.count("grasp", success=False)
    assert summary["spawns_skipped"] == log.count("spawn_skipped")
    assert summary["fixations"] == log.count("fixation")
    entities = log.values("decision", "entity")
    assert sum(summary["fixation_targets"].values()) == len(entities)
    assert summary["fixation_targets"].get("search point", 0) == sum(
        e < 0 for e in entities)


def test_another_seed_gives_another_trial(two_runs):
    scenario = deterministic_scenario(seconds_per_trial=40.0)
    scenario.random_seed = 1
    other = RunTrial(scenario)
    assert other.log.events != two_runs[0].log.events


def test_camera_is_read_once_per_fixation(two_runs):
    log = two_runs[0].log
    fixations = [e["fixation"] for e in log.of_kind("fixation")]
    assert len(fixations) == len(set(fixations))
    assert len(fixations) >= len(log.of_kind("fixation_start")) - 1


def _simulate(*arguments, cwd):
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "simulate.py"), *arguments],
        capture_output=True, text=True, cwd=cwd, timeout=300,
        env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_main_script_writes_replay_log_and_diagram(tmp_path):
    result = _simulate("--duration", "12", "--output", str(tmp_path),
                       "--set", "arbiter: {decision_time: zero}",
                       cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "objects placed" in result.stdout
    assert "http://" not in result.stdout + result.stderr  # no --meshcat
    html = (tmp_path / "replay.html").read_text()
    assert "<html" in html.lower() and len(html) > 100_000
    lines = (tmp_path / "trial_log.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["event"] == "header"
    assert json.loads(lines[-1])["event"] == "summary"
    assert all("event" in json.loads(line) for line in lines[1:-1])


def test_committed_svg_names_every_system():
    station = MakeGazeStation(deterministic_scenario())
    svg = (ROOT / "diagrams" / "gaze_station.svg").read_text()
    names = [station.diagram.GetSystems()[i].get_name()
             for i in range(len(station.diagram.GetSystems()))]
    missing = [n for n in names if n not in svg]
    assert not missing, ("diagrams/gaze_station.svg is stale; run "
                         f"scripts/render_diagram.py (missing {missing})")
