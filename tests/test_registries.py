"""The registries do the rest: a gaze strategy (also one with a
parameter) and a study registered at run time, and nothing else touched,
are accepted by the Scenario, run a trial, and run as a one-cell study
through the same command as every study."""

import dataclasses as dc

import pytest
from conftest import load_script

from gazedrake.decision.gaze_strategies import GazeChoice
from gazedrake.decision.strategies import (
    StrategyEntry,
    register_strategy,
    registered_strategy,
    strategy_entry,
    strategy_names,
)
from gazedrake.experiment import study_registry as registry
from gazedrake.experiment.specs import ConditionGrid
from gazedrake.scenario import Scenario, ScenarioError, ValidateScenario
from gazedrake.trial import RunTrial

SHORT_TRIAL = {"perception": {"detector": "projection"}, "arbiter": {"decision_time": "zero"}}


class FirstCandidateStrategy:
    """Always the first candidate: the belief of lowest id, or the first
    search point."""

    deliberates = False

    def decide(self, problem) -> GazeChoice:
        return GazeChoice(problem.candidates[0], int(problem.candidate_ids[0]),
                          {"strategy": "first_candidate", "candidate": 0})


FIRST_CANDIDATE = StrategyEntry("first_candidate", FirstCandidateStrategy, "test: always the first candidate")


@pytest.fixture
def first_candidate():
    with registered_strategy(FIRST_CANDIDATE) as entry:
        yield entry
    assert "first_candidate" not in strategy_names()


def _short_scenario(strategy: str, seconds: float = 6.0) -> Scenario:
    scenario = Scenario()
    scenario.arbiter.strategy = strategy
    scenario.perception.detector = "projection"
    scenario.arbiter.decision_time = "zero"
    scenario.task.seconds_per_trial = seconds
    return ValidateScenario(scenario)


def test_an_unregistered_strategy_is_refused_naming_the_registered_ones():
    with pytest.raises(ScenarioError, match="arbiter.strategy must be one of reward, "):
        _short_scenario("first_candidate")
    with pytest.raises(ValueError, match="unknown gaze strategy 'first_candidate'; registered: reward"):
        strategy_entry("first_candidate")


def test_a_name_is_registered_once_and_its_class_says_whether_it_deliberates(first_candidate):
    with pytest.raises(ValueError, match="already registered"):
        register_strategy(first_candidate)

    class Undeclared:
        def decide(self, problem):
            raise AssertionError
    with pytest.raises(ValueError, match="must say whether it deliberates"):
        register_strategy(StrategyEntry("undeclared", Undeclared, "no deliberates"))


def test_a_registered_strategy_runs_a_trial(first_candidate):
    result = RunTrial(_short_scenario("first_candidate"))
    decisions = [e for e in result.log.events if e["event"] == "decision"]
    assert decisions, "the arbiter made no decision"
    assert all(d["values"]["strategy"] == "first_candidate" and d["values"]["candidate"] == 0 for d in decisions)


class NthCandidateStrategy:
    """A strategy with a knob: always candidate ``index`` (the last when
    there are fewer)."""

    deliberates = False

    def __init__(self, *, index: int):
        self._index = index

    def decide(self, problem) -> GazeChoice:
        k = min(self._index, len(problem.candidate_ids) - 1)
        return GazeChoice(problem.candidates[k], int(problem.candidate_ids[k]),
                          {"strategy": "nth_candidate", "candidate": k})


def test_a_strategy_with_a_parameter_is_its_class_and_its_entry():
    """The knob is set in the registry entry (``StrategyEntry.parameters``),
    which builds the class with it: nothing else is touched."""
    entry = StrategyEntry("nth_candidate", NthCandidateStrategy, "test: candidate 2 always",
                          parameters={"index": 2})
    with registered_strategy(entry):
        assert strategy_entry("nth_candidate").build()._index == 2
        result = RunTrial(_short_scenario("nth_candidate"))
    decisions = [e for e in result.log.events if e["event"] == "decision"]
    assert decisions, "the arbiter made no decision"
    assert all(d["values"]["strategy"] == "nth_candidate" for d in decisions)
    assert {d["values"]["candidate"] for d in decisions} >= {2}


def _one_cell(request, _fov):
    return dc.replace(ConditionGrid(strategies=("first_candidate",), sensitivities=(0.01,), trials=1,
                                    duration=request.duration),
                      overrides=("perception: {detector: projection}",)).paper(oracle=False)


def test_a_registered_study_of_a_registered_strategy_runs_from_the_command_line(first_candidate, tmp_path, capsys):
    registry.register_study(registry.Study("first_candidate_cell", _one_cell))
    try:
        code = load_script("run_experiment").main([
            "--study", "first_candidate_cell", "--duration", "6", "--scheduler", "inline", "--no-progress",
            "--output", str(tmp_path)])
    finally:
        registry.unregister_study("first_candidate_cell")
    assert code == 0
    out = capsys.readouterr().out
    assert "first_candidate_cell: 1 trials of 6 s on this process" in out
    assert "| first_candidate |" in out
    summary = (tmp_path / "summary.md").read_text()
    assert "1 trials ok, 0 failed" in summary and "| 1 | first_candidate | 1 |" in summary
    assert "first_candidate_cell" not in registry.study_names()


def test_every_registered_study_builds_its_grid():
    """Each study's trials from its defaults (one trial per condition), and
    "all" is the studies marked for it."""
    for name in registry.study_names()[:-1]:
        study = registry.study(name)
        specs = study.specs(registry.StudyRequest(trials=1), lambda: 38.6)
        assert specs and all(s.seed == 0 for s in specs), name
    assert {s.name for s in registry.chosen_studies("all")} == {"paper", "noise", "fov", "decision_time"}
    users = registry.flag_users()
    assert users["report_only"] == ("fig5", "map", "goals", "learnt")
    assert users["values"] == ("noise", "fov", "decision_time", "all")
    assert set(users["no_oracle"]) == {"fig5", "hand_eye", "paper", "all"}
