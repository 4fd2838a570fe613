"""Gaze strategies as the arbiter calls them: ``decide(DecisionInputs)``.

``ArmTargetsStrategy`` is the scripted one of the world-only set-up: it
looks at each arm's current target in turn. ``ProblemStrategy`` adapts the
strategies of ``gaze_strategies`` to the arms' outlooks, the decision each
faces next as the arm publishes it (eqs. 4-8 value the next decision: an
option under way counts as ended at its current goal).

The registry of strategies is here: ``STRATEGY_NAMES`` (what a Scenario
can name, the scripts offer and the studies run) and their classes
(``gaze_strategies.STRATEGIES`` and ``SCRIPTED_STRATEGIES``); each class
says whether it deliberates (``deliberates``: the reward-type strategies,
which weigh imagined observations and are charged the paper's decision
time).
"""

import dataclasses as dc

import numpy as np

from gazedrake.arm_model.qmdp import ArmModel
from gazedrake.decision.decision_inputs import DecisionInputs
from gazedrake.decision.gaze_strategies import STRATEGIES, GazeChoice, GazeProblem
from gazedrake.random_streams import stream_rng
from gazedrake.task_model import SIDES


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


SCRIPTED_STRATEGIES = {"arm_targets": ArmTargetsStrategy}
"""Strategies that read the arbiter's inputs directly instead of solving a
``GazeProblem``."""

STRATEGY_NAMES = (*STRATEGIES, *SCRIPTED_STRATEGIES)
"""Every strategy a Scenario can name: the ``gaze_strategies`` registry,
then the scripted ones."""


@dc.dataclass(frozen=True)
class ProblemSettings:
    """The Scenario's numbers a ``GazeProblem`` needs."""

    seed: int
    arm: ArmModel
    """The arms' task model (Q-values, discount, success model)."""
    model: object
    search_points: np.ndarray
    spawn_regions: dict
    fov_y_deg: float
    aspect: float
    object_radius: float
    """Radius (m) of the objects: which spawn cells a view sees whole."""
    container_places: dict
    """Side -> the usual place (3,) of its container."""
    container_size: tuple
    """Extent (m) of a container's box, for which views hold it whole."""
    n_observations: int
    fixation_cycle_time: float
    diffusion_std: float = 0.01
    unseen_interval: float = 3.0
    """The memory's unseen-diffusion rule (``perception``)."""
    table_centre_y: float = 0.0
    """y of the table's centre line (m), which parts the arms' goals."""


class ProblemStrategy:
    """A ``gaze_strategies`` strategy behind the arbiter's interface; an
    arm at rest (``ArmOutlook.working`` false) is left out of its problem,
    and so is its side's spawn region, where no object appears."""

    def __init__(self, *, name, settings: ProblemSettings):
        self._strategy = STRATEGIES[name]()
        self._settings = settings

    @property
    def deliberates(self) -> bool:
        """Whether the strategy weighs imagined observations (charged the
        paper's decision time) or chooses almost instantly."""
        return self._strategy.deliberates

    def problem(self, inputs: DecisionInputs) -> GazeProblem:
        s = self._settings
        beliefs = inputs.beliefs
        arms = tuple(arm for arm in inputs.arms.values() if arm.working)
        sides = {arm.side for arm in arms}
        return GazeProblem(
            time=inputs.time,
            arms=arms,
            beliefs=tuple(b for b in beliefs.entities if not b.held),
            search_points=s.search_points,
            spawn_staleness={side: v for side, v in inputs.spawn_unseen.items() if side in sides},
            spawn_regions={side: r for side, r in s.spawn_regions.items() if side in sides},
            container_places=s.container_places,
            container_size=s.container_size, eye_position=inputs.eye_position,
            q=s.arm.q, model=s.model,
            rng=stream_rng(s.seed, "arbiter", inputs.decision_count),
            fov_y_deg=s.fov_y_deg, aspect=s.aspect, object_radius=s.object_radius,
            success=s.arm.success, n_observations=s.n_observations,
            fixation_cycle_time=s.fixation_cycle_time, discount=s.arm.discount,
            decision_count=inputs.decision_count,
            diffusion_std=s.diffusion_std, unseen_interval=s.unseen_interval,
            last_visited=inputs.last_visited, table_centre_y=s.table_centre_y)

    def decide(self, inputs: DecisionInputs) -> GazeChoice:
        return self._strategy.decide(self.problem(inputs))
