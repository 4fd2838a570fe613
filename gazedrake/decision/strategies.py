"""Gaze strategies as the arbiter calls them: ``decide(DecisionInputs)``,
and the registry of every strategy a Scenario can name.

``ArmTargetsStrategy`` is the scripted one of the world-only set-up: it
looks at each arm's current target in turn. ``ProblemStrategy`` adapts the
strategies of ``gaze_strategies`` to the arms' outlooks, the decision each
faces next as the arm publishes it (eqs. 4-8 value the next decision: an
option under way counts as ended at its current goal).

The registry (``strategy_entry``, ``strategy_names``) holds one
``StrategyEntry`` per strategy: its class (whose ``deliberates`` says
whether it weighs imagined observations and is charged the paper's
decision time), a one-line summary for the scripts' help, its colour in
the figures, whether the Fig. 5 study runs it, and the arbiter field that
holds the least time its looks hold the eyes, if any. The Scenario's
check, the scripts, the studies and the figures read it; adding a strategy
is its class, its test, one entry here and its line in the manual (docs/method.md).
"""

import contextlib
import dataclasses as dc
from collections.abc import Mapping

import numpy as np

from gazedrake.arm_model.qmdp import ArmModel
from gazedrake.decision import gaze_strategies as gs
from gazedrake.decision.decision_inputs import DecisionInputs
from gazedrake.decision.gaze_strategies import GazeChoice, GazeProblem
from gazedrake.decision.learnt_policy import LearntStrategy
from gazedrake.random_streams import stream_rng
from gazedrake.task_model import CONTAINER_BOUNDING_RADIUS, SIDES
from gazedrake.world.scene_models import OBJECT_RADIUS


class ArmTargetsStrategy:
    """Looks at the right arm's target, then the left's, and so on; an arm
    with no target gets a look at its side's search point (the centre of
    its spawn region) instead."""

    deliberates = False

    def __init__(self, *, search_points):
        self._search_points = {side: tuple(point)
                               for side, point in search_points.items()}

    def decide(self, inputs: DecisionInputs) -> GazeChoice:
        side = SIDES[inputs.decision_count % len(SIDES)]
        target_id = inputs.arms[side].target_id
        target = inputs.beliefs.get(target_id) if target_id >= 0 else None
        if target is None:
            return GazeChoice(np.array(self._search_points[side]), -1,
                              {"arm": side})
        return GazeChoice(np.array(target.position3), target_id,
                          {"arm": side})


@dc.dataclass(frozen=True)
class StrategyEntry:
    """One gaze strategy as the project knows it."""

    name: str
    """What a Scenario's ``arbiter.strategy`` names."""

    strategy_class: type
    """A ``gaze_strategies`` strategy, built with ``parameters``; or, when
    ``scripted``, one that reads the arbiter's inputs directly, built with
    ``search_points`` (side -> point)."""

    summary: str
    """One line for the scripts' help."""

    colour: str | None = None
    """Its colour in the figures (a matplotlib colour); None: one of the
    palette's by position."""

    in_fig5: bool = True
    """Whether the Fig. 5 study runs it."""

    scripted: bool = False
    """Whether it reads the arbiter's inputs directly (then it needs
    neither the observation model nor the Q-values) instead of solving a
    ``GazeProblem``."""

    fixation_time_field: str = ""
    """The ``arbiter`` field of this strategy's fixed fixation duration, its
    decision time under the "paper" mode ("": none)."""

    parameters: Mapping[str, object] = dc.field(default_factory=dict)
    """The keyword arguments ``strategy_class`` is built with: a strategy's
    knobs, set here, so that one with a knob is its class, this entry and
    its test."""

    def build(self):
        """A new strategy of this entry (a ``GazeProblem`` solver)."""
        return self.strategy_class(**self.parameters)

    @property
    def deliberates(self) -> bool:
        """Whether it weighs imagined observations (charged the paper's
        decision time) or chooses almost instantly."""
        return bool(self.strategy_class.deliberates)


_REGISTRY: dict[str, StrategyEntry] = {}


def register_strategy(entry: StrategyEntry) -> StrategyEntry:
    """Adds ``entry`` to the registry; a name taken is refused."""
    if entry.name in _REGISTRY:
        raise ValueError(f"gaze strategy {entry.name!r} is already registered")
    if not isinstance(getattr(entry.strategy_class, "deliberates", None), bool):
        raise ValueError(f"gaze strategy {entry.name!r}: its class must say whether it deliberates")
    _REGISTRY[entry.name] = entry
    return entry


def unregister_strategy(name: str) -> None:
    """Removes a strategy ``register_strategy`` added."""
    del _REGISTRY[name]


@contextlib.contextmanager
def registered_strategy(entry: StrategyEntry):
    """``entry`` registered for the duration of a ``with`` block."""
    register_strategy(entry)
    try:
        yield entry
    finally:
        unregister_strategy(entry.name)


def strategy_names() -> tuple[str, ...]:
    """Every registered strategy's name, in registration order."""
    return tuple(_REGISTRY)


def strategy_entry(name: str) -> StrategyEntry:
    """The registered strategy ``name``; ValueError naming the registered ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown gaze strategy {name!r}; registered: {', '.join(_REGISTRY)}") from None


def strategies_help() -> str:
    """One line per registered strategy, its name and summary, for the
    scripts' help."""
    width = max(map(len, _REGISTRY)) + 2
    return "\n".join(f"  {e.name:<{width}}{e.summary}" for e in _REGISTRY.values())


def fig5_strategies() -> tuple[str, ...]:
    """The strategies the Fig. 5 study runs, in registration order."""
    return tuple(e.name for e in _REGISTRY.values() if e.in_fig5)


for _entry in (
    StrategyEntry("reward", gs.RewardStrategy, "the paper's rule (eqs. 4-8): the look of largest expected gain",
                  colour="tab:blue"),
    StrategyEntry("reward_horizon", gs.HorizonRewardStrategy,
                  "reward over every arm's next two decisions, summed over arms, unbiased", colour="tab:cyan"),
    StrategyEntry("random", gs.RandomStrategy, "the paper's baseline: an entity of memory at random",
                  colour="tab:orange"),
    StrategyEntry("round_robin", gs.RoundRobinStrategy, "the paper's baseline: the entities of memory in a loop",
                  colour="tab:green"),
    StrategyEntry("uncertainty", gs.UncertaintyStrategy, "the largest expected reduction of uncertainty",
                  colour="tab:purple"),
    StrategyEntry("reward_uncertainty", gs.RewardUncertaintyStrategy, "the largest V^p, V^o not subtracted",
                  colour="tab:brown"),
    StrategyEntry("full_information", gs.FullInformationStrategy,
                  "reward with a look that makes the fixated entity's location certain", colour="tab:pink"),
    StrategyEntry("sprague_ballard", gs.SpragueBallardStrategy,
                  "Sprague and Ballard (2003): the goal module of largest loss from uncertainty",
                  colour="tab:red", fixation_time_field="sprague_ballard_fixation_time"),
    StrategyEntry("static", gs.StaticStrategy, "always the table centre"),
    StrategyEntry("arm_targets", ArmTargetsStrategy, "scripted: each arm's target in turn", colour="tab:olive",
                  in_fig5=False, scripted=True),
):
    register_strategy(_entry)
del _entry

LEARNT_POLICY_FILE = "models/gaze_policy_1cm+2cm_300k_seed0.npz"
"""The learnt gaze policy every user can run, as trained ("learnt") or by
its argmax ("learnt_greedy"): MaskablePPO, 300,000 gaze decisions on the
projection detector at 1 and 2 cm, training seed 0
(``scripts/train_gaze_policy.py --steps 300000 --seed 0 --sensitivity
0.01 0.02``; its curve and times beside it)."""

for _entry in (
    StrategyEntry("learnt", LearntStrategy, "a gaze policy learnt by MaskablePPO, its actions sampled as in training",
                  colour="black", in_fig5=False, parameters={"model_file": LEARNT_POLICY_FILE, "sampled": True}),
    StrategyEntry("learnt_greedy", LearntStrategy, "the same learnt policy's most probable action",
                  colour="tab:gray", in_fig5=False, parameters={"model_file": LEARNT_POLICY_FILE}),
):
    register_strategy(_entry)
del _entry


class ProblemStrategy:
    """A ``gaze_strategies`` strategy behind the arbiter's interface: the
    one ``scenario.arbiter.strategy`` names, posed the problem the
    Scenario's sections set (the camera's view, the imagined observations,
    the gaze's cycle, the memory's diffusion, the table's centre line, the
    seed). An arm at rest (``ArmOutlook.working`` false) is left out of
    its problem, and so is its side's spawn region, where no object
    appears.

    ``arm`` is the arms' task model (Q-values, discount, success model),
    ``model`` the observation model; ``search_points`` (S, 3) the fixed
    candidate fixations, ``spawn_regions`` side -> its cells' centres,
    ``container_views`` side -> (S,) whether each search point's view
    holds the usual place of that side's container whole
    (``agent.container_views``), ``container_view_test`` whether a view
    holds a container's box whole (``agent.ContainerViewTest``; None: the
    sphere test about the belief's mean)."""

    def __init__(self, *, scenario, arm: ArmModel, model, search_points,
                 spawn_regions, container_views, container_view_test=None):
        self._strategy = strategy_entry(scenario.arbiter.strategy).build()
        self._scenario = scenario
        self._arm = arm
        self._model = model
        self._search_points = search_points
        self._spawn_regions = spawn_regions
        self._container_views = container_views
        self._container_view_test = container_view_test

    @property
    def deliberates(self) -> bool:
        """Whether the strategy weighs imagined observations (charged the
        paper's decision time) or chooses almost instantly."""
        return self._strategy.deliberates

    def problem(self, inputs: DecisionInputs) -> GazeProblem:
        s, arm = self._scenario, self._arm
        beliefs = inputs.beliefs
        arms = tuple(a for a in inputs.arms.values() if a.working)
        sides = {a.side for a in arms}
        return GazeProblem(
            time=inputs.time,
            arms=arms,
            beliefs=tuple(b for b in beliefs.entities if not b.held),
            search_points=self._search_points,
            spawn_staleness={side: v for side, v in inputs.spawn_unseen.items() if side in sides},
            spawn_regions={side: r for side, r in self._spawn_regions.items() if side in sides},
            container_views=self._container_views, container_view_test=self._container_view_test,
            eye_position=inputs.eye_position,
            q=arm.q, model=self._model,
            rng=stream_rng(s.random_seed, "arbiter", inputs.decision_count),
            fov_y_deg=s.camera.focal.y, aspect=s.camera.width / s.camera.height,
            object_radius=OBJECT_RADIUS, container_radius=CONTAINER_BOUNDING_RADIUS,
            success=arm.success, n_observations=s.arbiter.n_imaginary_observations,
            fixation_cycle_time=s.gaze.neck_time, discount=arm.discount,
            decision_count=inputs.decision_count,
            diffusion_std=s.perception.diffusion_std,
            unseen_interval=s.perception.unseen_interval,
            last_visited=inputs.last_visited, table_centre_y=s.table.centre_xy[1])

    def decide(self, inputs: DecisionInputs) -> GazeChoice:
        return self._strategy.decide(self.problem(inputs))
