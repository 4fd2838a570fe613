"""What a study runs: trial specs, condition grids, and each trial's
Scenario.

Trial ``i`` of every condition uses seed ``base_seed + i``, so the
conditions see the same spawn sequences (common random numbers).
"""

import dataclasses as dc
import hashlib
import json

from gazedrake import scenario as scenario_module
from gazedrake.decision import decision_time
from gazedrake.decision.strategies import fig5_strategies, strategy_entry, strategy_names
from gazedrake.perception.detection.registry import detector_kind, detector_names

PAPER_STRATEGIES = ("reward", "random", "round_robin")
PAPER_SENSITIVITIES = (0.01, 0.02)
ORACLE_CONDITION = "oracle"
DEFAULT_NOISE_VALUES = (0.0, 0.5, 1.0, 2.0, 4.0)
DEFAULT_FOV_VALUES = (30.0, 40.0, 50.0, 60.0, 70.0)
DEFAULT_DECISION_TIMES = (decision_time.ZERO, decision_time.MEASURED, "0.25", "0.5", "1.0")
"""Decision-time levels: "zero", "measured", or seconds charged per
decision ("fixed" mode) for every strategy alike."""

MAP_DETECTOR = "projection"
"""The map's detector unless told otherwise: the fast one, as the map's
hundreds of cells need."""


def extra_strategies() -> tuple[str, ...]:
    """Every registered strategy but the paper's three."""
    return tuple(s for s in strategy_names() if s not in PAPER_STRATEGIES)


@dc.dataclass(frozen=True)
class TrialSpec:
    """One trial of a study: what runs and how it is labelled."""

    condition: str
    """The label that statistics group by (a strategy, or "oracle")."""

    strategy: str
    sensitivity: float
    """task.grasp_sensitivity (m)."""

    seed: int
    overrides: tuple[str, ...] = ()
    """YAML mappings applied in order on top of the base scenario (after
    the strategy, sensitivity, seed and duration are set)."""

    duration: float = 300.0
    """task.seconds_per_trial (s)."""

    factor: str = ""
    """The swept parameter ("" for the paper's comparison)."""

    level: str = ""
    """The swept parameter's value, as text."""

    def key(self, base_scenario_yaml: str = "") -> str:
        """A stable id of this spec run on this base scenario (resume)."""
        text = json.dumps([dc.asdict(self), base_scenario_yaml],
                          sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


SPEC_FIELDS = tuple(f.name for f in dc.fields(TrialSpec))


@dc.dataclass(frozen=True)
class ConditionGrid:
    """Builds the specs of a study: strategies x sensitivities x trials
    (x the levels of a swept parameter)."""

    strategies: tuple[str, ...] = PAPER_STRATEGIES
    sensitivities: tuple[float, ...] = PAPER_SENSITIVITIES
    trials: int = 15
    base_seed: int = 0
    duration: float = 300.0
    overrides: tuple[str, ...] = ()
    """Extra YAML applied to every trial of the grid (before any sweep)."""

    def _specs(self, condition, strategy, extra=(), factor="", level=""):
        return [TrialSpec(condition, strategy, float(sensitivity),
                          self.base_seed + i, self.overrides + tuple(extra),
                          float(self.duration), factor, level)
                for sensitivity in self.sensitivities
                for i in range(self.trials)]

    def paper(self, oracle: bool = True) -> list[TrialSpec]:
        """The paper's comparison, plus (``oracle``) ground-truth
        perception with the reward strategy as an upper bound."""
        specs = [s for strategy in self.strategies
                 for s in self._specs(strategy, strategy)]
        if oracle:
            specs += self._specs(ORACLE_CONDITION, "reward",
                                 ["perception: {mode: oracle}"])
        return specs

    def sweep(self, factor: str, levels, override) -> list[TrialSpec]:
        """Every strategy at every level; ``override(level)`` gives the YAML
        for one level."""
        return [s for level in levels for strategy in self.strategies
                for s in self._specs(strategy, strategy, [override(level)],
                                     factor, level_text(level))]

    def noise(self, values=DEFAULT_NOISE_VALUES) -> list[TrialSpec]:
        """perception.observation_noise sweep, each level with the models
        learnt at its noise (``matched_models``)."""
        return self.sweep("observation_noise", values, lambda v: (
            f"perception: {{observation_noise: {float(v)!r}, "
            f"{matched_models(scenario_module.CAMERA_FOV_Y_DEG, v)}}}"))

    def field_of_view(self, values=DEFAULT_FOV_VALUES) -> list[TrialSpec]:
        """camera.focal.y sweep (vertical field of view, degrees), each
        level with the models learnt at its field of view."""
        return self.sweep("fov_y_deg", values, lambda v: (
            f"camera: {{focal: !FovDegrees {{y: {float(v)!r}}}}}\n"
            f"perception: {{{matched_models(v, DEFAULT_MODEL_NOISE)}}}"))

    def decision_time(self, levels=DEFAULT_DECISION_TIMES
                      ) -> list[TrialSpec]:
        """arbiter.decision_time sweep: "zero", "measured", or a number of
        seconds charged per decision (mode "fixed")."""
        return self.sweep("decision_time", levels, _decision_time_override)


    def fig5(self, decision_times=None, strategies=None,
             oracle: bool = True) -> list[TrialSpec]:
        """The paper's Fig. 5 study: every gaze strategy of
        ``fig5_strategies()`` (or ``strategies``) and the oracle at every
        sensitivity, under every decision-time condition (default
        ``fig5_decision_times()``). The grid's own ``strategies`` are not
        used. A condition charged nothing under several of the conditions
        (``charged_nothing``) has the same trials under each, so it runs
        once, under the first; the result files report it under all
        (``studies.with_uncharged_copies``)."""
        grid = dc.replace(self, strategies=tuple(strategies
                                                 or fig5_strategies()))
        levels = tuple(decision_times or fig5_decision_times())
        return [dc.replace(spec, factor="decision_time",
                           level=level_text(level),
                           overrides=spec.overrides
                           + (_decision_time_override(level),))
                for level in levels for spec in grid.paper(oracle)
                if run_level(spec.strategy, level, levels) == level]

    def map(self, fovs, noises, detector: str = MAP_DETECTOR
            ) -> list[TrialSpec]:
        """Where reward-based gaze helps: every strategy at every (vertical
        field of view, observation noise, sensitivity) cell, with the
        ``detector``, per cell the observation model learnt at its field of
        view and noise (``observation_model_path``), and zero decision time,
        so that a cell's trials are the same on the same installation
        whatever else the machine runs (a measured decision time is wall
        time)."""
        timing = _decision_time_override(decision_time.ZERO)
        return [s for noise in noises for fov in fovs
                for strategy in self.strategies
                for s in self._specs(
                    strategy, strategy,
                    [timing, _map_override(fov, noise, detector,
                                           observation_model_path(detector, fov, noise))],
                    MAP_FACTOR, map_level(fov, noise))]


    def goals(self, strategies=None) -> list[TrialSpec]:
        """Arms that choose among goals (issue 19): every strategy of
        ``GOALS_STRATEGIES`` (or ``strategies``) at every sensitivity,
        under each task of ``GOALS_TASKS`` (goal choice nearest or value,
        both arms or the single-arm task), at the scenario's deterministic
        per-strategy decision time (``fig5_decision_times()[1]``: the
        paper's 0.5 s for the deliberating strategies, Sprague and
        Ballard's fixation duration for theirs). The grid's own
        ``strategies`` are not used."""
        timing = _decision_time_override(fig5_decision_times()[1])
        return [s for level, task in GOALS_TASKS.items()
                for strategy in strategies or GOALS_STRATEGIES
                for s in self._specs(strategy, strategy, [timing, task], GOALS_FACTOR, level)]

    def learnt(self, strategies=None) -> list[TrialSpec]:
        """The learnt gaze policy against the model-based strategies and the
        paper's baselines (``LEARNT_STUDY_STRATEGIES``, or ``strategies``):
        Fig. 5's grid without the oracle, under both decision-time
        conditions, with the detector the policy was trained on
        (``LEARNT_DETECTOR``). The grid's own ``strategies`` are not used."""
        grid = dc.replace(self, overrides=self.overrides + (f"perception: {{detector: {LEARNT_DETECTOR}}}",))
        return grid.fig5(strategies=strategies or LEARNT_STUDY_STRATEGIES, oracle=False)


LEARNT_STUDY_STRATEGIES = ("learnt", "learnt_greedy", "reward", "reward_horizon", "random", "round_robin")
"""The learnt study's strategies: the learnt policy as trained and by its
argmax, the paper's rule and its horizon extension, the paper's
baselines."""

LEARNT_DETECTOR = "projection"
"""The detector the learnt policy was trained with, and so the learnt
study's."""

LEARNT_FAMILY = {learnt: LEARNT_STUDY_STRATEGIES[2:] for learnt in LEARNT_STUDY_STRATEGIES[:2]}
"""The learnt study's declared family of primary tests: each way of
playing the learnt policy against each model-based strategy and
baseline of the study, at 1 and 2 cm, under both decision-time conditions
(32 two-tailed Welch tests, Holm over them)."""


GOALS_STRATEGIES = ("reward", "reward_horizon", "sprague_ballard", "random", "round_robin")
"""The gaze strategies of the goals study: the paper's rule, its horizon
extension, Sprague and Ballard's, and the paper's baselines."""

GOALS_FACTOR = "goal choice x arms"
GOALS_TASKS = {
    "nearest goals, both arms": "policy: {goal_choice: nearest}",
    "value goals, both arms": "policy: {goal_choice: value}",
    "nearest goals, right arm alone": "policy: {goal_choice: nearest}\ntask: {working_arms: [right]}",
    "value goals, right arm alone": "policy: {goal_choice: value}\ntask: {working_arms: [right]}",
}
"""Level of the goals study -> the YAML of its task: goals chosen by the
nearest estimate (the paper's task) or by value, with both arms or the
right arm alone (the left at rest: one motor system with several goals,
the case Sprague and Ballard's model was made for)."""


def goal_level_parts(level: str) -> tuple[str, str]:
    """(goal choice, arms) of a goals-study level, e.g. ("value", "both arms")."""
    choice, arms = level.split(", ", 1)
    return choice.split()[0], arms


MAP_FACTOR = "fov_y_deg x observation_noise"
DEFAULT_MAP_NOISES = (0.5, 1.0, 2.0)
DEFAULT_MAP_SENSITIVITIES = (0.005, 0.01, 0.02)
MAP_FOV_FACTORS = (0.6, 0.8, 1.0, 1.2)
"""The map's fields of view, as multiples of the base scenario's."""
DEFAULT_MODEL_NOISE = 1.0
"""The observation noise the scenario's own model files were learnt at
(``learn_observation_model.py``'s default)."""


def charged_under_paper(strategy: str) -> bool:
    """Whether the "paper" mode charges ``strategy`` a decision time: the
    paper's 0.5 s if it deliberates, its own fixed fixation duration if its
    entry names one (Sprague and Ballard's; ``arbiter.paper_charge``)."""
    entry = strategy_entry(strategy)
    return entry.deliberates or bool(entry.fixation_time_field)


def charged_nothing(strategy: str, level) -> bool:
    """Whether a decision-time level charges ``strategy`` no time at all:
    "zero", and the paper's charge for a strategy ``charged_under_paper``
    does not charge (the arbiter charges it 0 s). Every such level gives
    the strategy the same trials, bit for bit."""
    text = level_text(level)
    return text == decision_time.ZERO or (text == decision_time.PAPER
                              and not charged_under_paper(strategy))


def run_level(strategy: str, level, levels):
    """The level of ``levels`` whose trials ``strategy`` runs for
    ``level``: the first that charges it nothing if ``level`` charges it
    nothing, else ``level`` itself."""
    if not charged_nothing(strategy, level):
        return level
    return next(other for other in levels if charged_nothing(strategy, other))


def fig5_decision_times() -> tuple[str, str]:
    """Zero decision time, and the paper's charge."""
    return (decision_time.ZERO, decision_time.PAPER)


def map_fovs(base_fov_deg: float) -> tuple[float, ...]:
    """The map's vertical fields of view (degrees, to 0.1): MAP_FOV_FACTORS
    of the base scenario's, so factor 1 is the base scenario's own."""
    return tuple(sorted({float(round(base_fov_deg * f, 1))
                         for f in MAP_FOV_FACTORS}))


def map_level(fov, noise) -> str:
    """The level text of one map cell, e.g. "fov=30.0,noise=0.5"."""
    return f"fov={float(fov)!r},noise={float(noise)!r}"


def parse_map_level(text: str) -> tuple[float, float]:
    """(fov, noise) of a ``map_level`` text."""
    values = dict(item.split("=") for item in text.split(","))
    return float(values["fov"]), float(values["noise"])


def model_file_field(detector: str) -> str:
    """The perception field that holds the detector's model file."""
    return detector_kind(detector).model_field


def model_setting(detector: str, fov, noise):
    """The LearntSetting of a study cell: ``detector``, vertical field of
    view ``fov`` (degrees) and observation ``noise``, with the default
    camera's resolution."""
    default = scenario_module.Scenario().camera
    return scenario_module.LearntSetting(detector, float(fov), default.width,
                                         default.height, float(noise))


def observation_model_path(detector: str, fov, noise) -> str | None:
    """Where the model learnt with ``detector`` at field of view ``fov``
    and ``noise`` lives (relative to the repository root,
    ``scenario.observation_model_path``); None where that is the
    scenario's own default file, so that cell needs no override."""
    path = scenario_module.observation_model_path(
        model_setting(detector, fov, noise))
    default = scenario_module.PerceptionConfig(detector=detector)
    return None if path == scenario_module.observation_model_file(default) else path


def matched_models(fov, noise) -> str:
    """YAML fields (inside ``perception: {...}``) naming, for every
    detector, the model learnt at ``fov`` and ``noise``: a sweep then
    matches whichever detector the base scenario uses. The fields come in
    the order of their names, so the text (and with it the study's trial
    keys) does not depend on the order of the registry."""
    fields = sorted(f"{model_file_field(d)}: "
                    f"{scenario_module.observation_model_path(model_setting(d, fov, noise))}"
                    for d in detector_names())
    return ", ".join(fields)


def _map_override(fov, noise, detector, model_file) -> str:
    perception = (f"detector: {detector}, observation_noise: "
                  f"{float(noise)!r}")
    if model_file:
        perception += f", {model_file_field(detector)}: {model_file}"
    return (f"camera: {{focal: !FovDegrees {{y: {float(fov)!r}}}}}\n"
            f"perception: {{{perception}}}")


def level_text(level) -> str:
    """A sweep level as the text the results and tables carry."""
    return repr(float(level)) if isinstance(level, (int, float)) \
        else str(level)


def _decision_time_override(level) -> str:
    """A mode by name ("zero", "measured", or one the scenario adds), or
    seconds charged per decision (mode "fixed")."""
    try:
        seconds = float(level)
    except (TypeError, ValueError):
        return f"arbiter: {{decision_time: {level}}}"
    return (f"arbiter: {{decision_time: fixed, fixed_decision_time: "
            f"{seconds!r}}}")


def build_scenario(spec: TrialSpec, base_scenario_yaml: str = "", *,
                   check_files: bool = True):
    """The Scenario of one spec: the base YAML, then the spec's strategy,
    sensitivity, seed and duration, then its overrides in order. Raises
    ``ScenarioError`` naming the field on a bad override. ``check_files``
    False: the learnt files are not checked (to find the models a study
    lacks)."""
    from gazedrake.scenario import LoadScenario, ValidateScenario
    scenario = LoadScenario(data=base_scenario_yaml or None,
                            check_files=check_files)
    scenario.random_seed = int(spec.seed)
    scenario.arbiter.strategy = spec.strategy
    scenario.task.grasp_sensitivity = float(spec.sensitivity)
    scenario.task.seconds_per_trial = float(spec.duration)
    ValidateScenario(scenario, check_files=check_files)
    for text in spec.overrides:
        scenario = _apply_override(scenario, text, check_files)
    return scenario


def _apply_override(scenario, text: str, check_files: bool = True):
    """``text`` merged into ``scenario`` (one parse) and validated. Only
    when Drake refuses it is the text read again, by ``LoadScenario``, for
    a message that names the field."""
    from pydrake.common.yaml import yaml_load_typed

    from gazedrake.scenario import LoadScenario, Scenario, ScenarioError, ValidateScenario
    try:
        merged = yaml_load_typed(schema=Scenario, data=text,
                                 defaults=scenario)
    except (RuntimeError, TypeError, ValueError) as error:
        LoadScenario(data=text)   # raises the message naming the field
        raise ScenarioError(f"override {text!r}: {error}") from error
    try:
        return ValidateScenario(merged, check_files=check_files)
    except ScenarioError as error:
        raise ScenarioError(f"override {text!r}: {error}") from error
