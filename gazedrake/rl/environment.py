"""``GazeAllocationEnv``: gaze as a Gymnasium environment, registered on
import as ``ENV_ID`` ("gazedrake/GazeAllocation-v0").

One step is one decision of the gaze arbiter: the action is the candidate
to fixate (an entity slot or a search point; ``decision.gaze_observation``
lays out the actions and the observation), the observation what the
arbiter may see, never the world's truth, the reward the objects correctly
placed between this decision and the next (the task's own measure, read
from the World's count; nothing is added, so that the return is the
trial's objects placed, the figure every gaze strategy is compared by).
A step's length on the simulator clock varies (``info["elapsed"]``), so a
learner that discounts per second can. The episode is one trial of the
scenario: ``reset(seed=s)`` builds the diagram of the trial with
``random_seed`` s and runs it to its first decision; the episode ends
(``terminated``) when the trial's duration is reached. Time is in the
observation, so its end is a state of the task, not a cut-off: nothing
is ever ``truncated``. The mask of the valid actions is ``info
["action_mask"]`` and ``action_masks()`` (sb3-contrib's ``MaskablePPO``
reads the latter); a masked action raises ``ValueError`` naming it.

Beside the Gymnasium API: ``decision_problem`` and ``action_for`` let any
gaze strategy choose an action (a baseline played through the
environment), and ``trial_scenario``, ``trial_summary`` and ``trial_log``
give the episode's trial as ``RunTrial`` gives one. A policy on the
observations runs as a gaze strategy in trials through
``decision.policy_strategy``.

**Inverting control.** The Drake simulation calls the strategy from
inside the arbiter's update, deep in ``EventClock.AdvanceTo``. The
arbiter's strategy here is ``rl.handoff.ExternalStrategy``: with no
answer it raises ``DecisionRequested``, which unwinds the clock's round
(nothing of an unfinished round is applied), and ``step`` answers and
advances the clock again, which re-runs the instant's rounds from the
same state and reaches the same question, now answered. The trial is the
one a strategy that answered the same would run, bit for bit
(tests/test_gym_env.py compares a driven episode with the strategy's own
trial). The alternative, a simulator thread that blocks in ``decide``
until ``step`` hands it the action, needs two queues or a condition, an
abort exception to unwind the thread on ``reset`` and ``close``, the
thread's own exceptions carried back, and a join; here there is no
thread, no lock and nothing to abort (a reset or ``close`` drops the
diagram and deletes its log's file), for
the price of re-running one round of cheap no-change updates per
decision. A Simulator monitor cannot stop there: the decision is taken
in the event clock's rounds, not in a Simulator step.

Options (keyword arguments, checked on construction; a bad one raises
``ValueError`` naming it): ``duration`` (simulated seconds, default 300),
``decision_time`` ("zero", default, "paper" or "fixed"; the external
strategy does not deliberate, so "paper" charges it nothing, as the
baselines; "fixed" charges the scenario's ``arbiter.fixed_decision_time``;
"measured" is refused: it would charge the caller's wall-clock time
between steps to the robot's clock and no seed would give one episode),
``detector`` (a registered detector, default "projection"),
``grasp_sensitivity`` (m; default the scenario's), ``scenario_file``
(default ``scenarios/paper.yaml``), ``overrides`` (YAML texts on top of
it, as ``simulate.py --set``) and ``object_slots`` (object slots of the
action space, default ``DEFAULT_OBJECT_SLOTS``). The options win over the
scenario file, and the arbiter's strategy is always the external one.
"""

import dataclasses as dc
import numbers

import gymnasium
import numpy as np
import yaml
from gymnasium import spaces

from gazedrake.agent import search_points
from gazedrake.decision import decision_time
from gazedrake.decision.gaze_observation import DEFAULT_OBJECT_SLOTS, EntitySlots, SpaceLayout
from gazedrake.decision.gaze_strategies import GazeChoice, GazeProblem
from gazedrake.decision.strategies import registered_strategy
from gazedrake.event_clock import EventClock
from gazedrake.perception.detection.registry import detector_names
from gazedrake.rl.handoff import EXTERNAL_ENTRY, DecisionRequested
from gazedrake.scenario import DEFAULT_SCENARIO_FILE, MAX_TRIAL_SECONDS, LoadScenario, Scenario
from gazedrake.trial import StartTrial, TrialSummary
from gazedrake.trial_log import TrialLog
from gazedrake.world.scene import scene_layout

ENV_ID = "gazedrake/GazeAllocation-v0"

DECISION_TIMES = (decision_time.ZERO, decision_time.PAPER, decision_time.FIXED)
"""The decision-time modes an episode may run: those that make it a pure
function of its seed."""

SEED_LIMIT = 2**63
"""Seeds are in [0, SEED_LIMIT), the Scenario's ``random_seed`` range."""


class GazeActions(spaces.Discrete):
    """The actions, ``SpaceLayout.actions`` of them. ``sample()`` with no
    mask draws among the actions valid at every decision (the search
    points), so that an unmasked sample is never refused; pass
    ``mask=info["action_mask"]`` for the current decision's."""

    def __init__(self, layout: SpaceLayout, seed=None):
        super().__init__(layout.actions, seed=seed)
        self.always_valid = layout.search_actions().astype(np.int8)

    def sample(self, mask=None, probability=None):
        if mask is None and probability is None:
            mask = self.always_valid
        return super().sample(mask=mask, probability=probability)


def episode_scenario(*, duration, decision_time, detector, grasp_sensitivity, scenario_file,
                     overrides) -> Scenario:
    """The scenario of every episode (its seed set at ``reset``): the file,
    the overrides on top, the options on top of those (``_option_settings``),
    loaded and checked by ``LoadScenario``; ``ValueError`` (a
    ``ScenarioError`` for a scenario field) naming what is wrong."""
    texts = [overrides] if isinstance(overrides, str) else list(overrides)
    if not all(isinstance(text, str) for text in texts):
        raise ValueError(f"overrides must be YAML text or a sequence of YAML texts, got {overrides!r}")
    settings = _option_settings(duration=duration, decision_time=decision_time, detector=detector,
                                grasp_sensitivity=grasp_sensitivity)
    with registered_strategy(EXTERNAL_ENTRY):
        return LoadScenario(filename=scenario_file, data=[*texts, yaml.safe_dump(settings)])


def _option_settings(*, duration, decision_time, detector, grasp_sensitivity) -> dict:
    """The scenario fields the options set, as YAML data, each option's type
    and choice checked (the scenario's check takes the ranges)."""
    if decision_time not in DECISION_TIMES:
        why = (": it would charge the caller's time between steps, and no seed would give one episode"
               if decision_time == "measured" else "")
        raise ValueError(f"decision_time must be one of {', '.join(DECISION_TIMES)}, got {decision_time!r}{why}")
    if detector not in detector_names():
        raise ValueError(f"detector must be one of {', '.join(detector_names())}, got {detector!r}")
    if not _is_number(duration) or not 0 < duration <= MAX_TRIAL_SECONDS:
        raise ValueError(f"duration must be a number of seconds in (0, {MAX_TRIAL_SECONDS:g}], got {duration!r}")
    task = {"seconds_per_trial": float(duration)}
    if grasp_sensitivity is not None:
        if not _is_number(grasp_sensitivity):
            raise ValueError(f"grasp_sensitivity must be a number of metres or None, got {grasp_sensitivity!r}")
        task["grasp_sensitivity"] = float(grasp_sensitivity)
    return {"task": task, "arbiter": {"strategy": EXTERNAL_ENTRY.name, "decision_time": decision_time},
            "perception": {"detector": detector}}


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and np.isfinite(value)


class _Episode:
    """One trial, run from decision to decision."""

    def __init__(self, scenario: Scenario, layout: SpaceLayout):
        with registered_strategy(EXTERNAL_ENTRY):
            self.station, simulator = StartTrial(scenario)
        self.scenario = scenario
        self._clock = EventClock(simulator)
        self._context = simulator.get_context()
        self._duration = scenario.task.seconds_per_trial
        self.slots = EntitySlots(layout)
        self.problem: GazeProblem | None = None
        """The decision awaiting an action; None once the trial has ended."""
        self.slot_of = {}
        self._answer = None
        self.advance()

    def advance(self) -> None:
        """Runs the trial to its next decision, or to its end."""
        try:
            self._clock.AdvanceTo(self._duration)
        except DecisionRequested as request:
            self.problem, self._answer = request.problem, request.answer
            self.slot_of = self.slots.update(self.problem.entity_ids)
        else:
            self.problem, self._answer, self.slot_of = None, None, {}

    def answer(self, candidate: int) -> None:
        """Answers the pending decision with ``candidate`` and runs on."""
        self._answer(candidate)
        self.advance()

    def time(self) -> float:
        return self._context.get_time()

    def objects_placed(self) -> int:
        world = self.station.world
        return int(world.world_state(world.GetMyContextFromRoot(self._context)).placed_count)

    def summary(self) -> dict:
        """The trial's counts so far, as ``RunTrial`` reports a trial's."""
        return TrialSummary(self.station, self._context, self.time())

    def log(self) -> TrialLog:
        return self.station.log(self._context)

    def close(self) -> None:
        """Deletes the trial log's file; the episode is done with."""
        self.log().close()


class GazeAllocationEnv(gymnasium.Env):
    """Where the humanoid looks next, decision by decision (see the module
    docstring for the spaces, the reward and the options)."""

    metadata = {"render_modes": []}

    def __init__(self, *, duration=300.0, decision_time=decision_time.ZERO, detector="projection",
                 grasp_sensitivity=None, scenario_file=DEFAULT_SCENARIO_FILE, overrides=(),
                 object_slots=DEFAULT_OBJECT_SLOTS):
        if isinstance(object_slots, bool) or not isinstance(object_slots, numbers.Integral) or object_slots < 1:
            raise ValueError(f"object_slots must be a whole number of at least 1, got {object_slots!r}")
        self._scenario = episode_scenario(
            duration=duration, decision_time=decision_time, detector=detector,
            grasp_sensitivity=grasp_sensitivity, scenario_file=scenario_file, overrides=overrides)
        points = search_points(self._scenario, scene_layout(self._scenario))
        self._layout = SpaceLayout(int(object_slots), len(points), float(duration))
        self.action_space = GazeActions(self._layout)
        self.observation_space = spaces.Dict({
            key: spaces.Box(low, high, dtype=np.float32) for key, (low, high) in self._layout.bounds().items()})
        self._episode: _Episode | None = None
        self._observation = None
        self._placed = 0

    @property
    def layout(self) -> SpaceLayout:
        """The shapes of the actions and observations (``gaze_observation``):
        what a policy saved for numpy inference records."""
        return self._layout

    @property
    def decision_problem(self) -> GazeProblem | None:
        """The ``GazeProblem`` of the decision awaiting an action (None before
        ``reset`` and after the episode's end): what any gaze strategy would
        be posed, e.g. to take its choice as a baseline (``action_for``)."""
        return self._episode.problem if self._episode else None

    def action_for(self, choice: GazeChoice) -> int:
        """The action that fixates what ``choice`` (a strategy's answer to
        ``decision_problem``) fixates."""
        return self._layout.action_of_choice(choice, self._episode.slot_of)

    @property
    def trial_scenario(self) -> Scenario:
        """The scenario of the episode's trial: the options' and its seed's,
        its strategy the environment's agent ("external")."""
        return self._started_episode().scenario

    def trial_summary(self) -> dict:
        """The episode's trial so far, counted as ``RunTrial`` counts a
        trial (``trial.TrialSummary``): at the end, the trial's summary."""
        return self._started_episode().summary()

    def trial_log(self) -> TrialLog:
        """The episode's trial log so far (``trial_log.TrialLog``): its
        decisions, fixations, options and placements."""
        return self._started_episode().log()

    def action_masks(self) -> np.ndarray:
        """(actions,) bool: the actions valid at the decision awaiting one
        (none after the episode's end): sb3-contrib's ``MaskablePPO`` reads it."""
        return self._mask().astype(bool)

    def reset(self, *, seed=None, options=None):
        """Starts the trial of ``seed`` (drawn from ``np_random`` when None)
        and runs it to its first decision."""
        if seed is not None and (not isinstance(seed, numbers.Integral) or not 0 <= seed < SEED_LIMIT):
            raise ValueError(f"seed must be a whole number in [0, 2**63), got {seed!r}")
        if options:
            raise ValueError(f"reset takes no options (the environment's are set when it is made), got {options!r}")
        super().reset(seed=seed)
        trial_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_LIMIT))
        self.close()   # the last episode's diagram goes before the next is built
        self._episode = _Episode(dc.replace(self._scenario, random_seed=trial_seed), self._layout)
        if self._episode.problem is None:
            raise RuntimeError(f"the trial of seed {trial_seed} ended before its first gaze decision")
        self._placed = 0
        self._observation = self._observe()
        return self._copy_observation(), self._info(elapsed=0.0)

    def step(self, action):
        """Fixates what ``action`` names; runs to the next decision or the end."""
        episode = self._pending_episode()
        action = self._layout.checked_action(action, self._mask())
        start = episode.time()
        episode.answer(self._layout.candidate_of_action(action, episode.problem, episode.slot_of))
        placed = episode.objects_placed()
        reward, self._placed = float(placed - self._placed), placed
        if episode.problem is not None:
            self._observation = self._observe()
        return (self._copy_observation(), reward, episode.problem is None, False,
                self._info(elapsed=episode.time() - start))

    def close(self):
        """Drops the episode's diagram and simulator and deletes its trial
        log's file (the environment holds no thread or process)."""
        if self._episode is not None:
            self._episode.close()
        self._episode = None

    def _started_episode(self) -> _Episode:
        if self._episode is None:
            raise RuntimeError("no episode: call reset() first")
        return self._episode

    def _pending_episode(self) -> _Episode:
        if self._started_episode().problem is None:
            raise RuntimeError("the episode has ended: call reset() to start another")
        return self._episode

    def _mask(self) -> np.ndarray:
        episode = self._episode
        if episode is None or episode.problem is None:
            return np.zeros(self._layout.actions, dtype=np.int8)
        return self._layout.action_mask(episode.slot_of)

    def _observe(self) -> dict:
        return self._layout.observe(self._episode.problem, self._episode.slot_of)

    def _copy_observation(self) -> dict:
        """The latest decision's observation, copied (at the end: the last
        decision's, as no decision is pending)."""
        return {key: value.copy() for key, value in self._observation.items()}

    def _info(self, *, elapsed: float) -> dict:
        episode = self._episode
        problem = episode.problem
        return {"action_mask": self._mask(), "time": episode.time(), "elapsed": float(elapsed),
                "decision": problem.decision_count if problem is not None else -1,
                "objects_placed": self._placed, "objects_left_out": episode.slots.left_out}


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point=GazeAllocationEnv)
