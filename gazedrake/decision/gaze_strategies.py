"""Gaze strategies on a plain :class:`GazeProblem` (no Drake): where to look next.

Candidate fixations are the belief means of the entities in memory (at their
heights), in entity-id order, followed by the search points. Every strategy
answers with a :class:`GazeChoice`: the point, the entity it is for (-1 for a
search point) and plain numbers for the log.

- ``reward`` (paper, eqs. 4-8): per arm, V^p at every candidate from
  imaginary observations of the arm's gating entity, which count whenever
  that entity is in the candidate's view (peripheral vision), plus the search
  value at search points covering the arm's side; gaze goes to the arm with
  the largest gain, at its best candidate.
- ``reward_horizon``: the value of a look over every arm's next two gated
  decisions, with the belief diffused to each and gamma**dt, summed over
  the arms it serves, estimated without bias (common random numbers, a
  held-out draw for the chosen candidate); see ``horizon_values``.
- ``random``, ``round_robin``: the paper's baselines, which "randomly
  select an entity from visual memory" and "loop through the current list
  of entities in visual memory" (section III). Our choice where the paper
  is silent: the search points that cover the side of an arm whose memory
  holds nothing for it (``ArmOutlook.needs_search``) join the list, so an
  arm with no object known is not starved; with nothing in memory and no
  such arm, the search points are the list. Round robin is the loop: the
  next in the list after the last fixation, entities by id and the search
  points after them (by index), so an entity added or removed between two
  decisions is neither skipped nor repeated.
- ``static``: always the table centre (the first search point), the
  baseline of a robot that never moves its eyes.
- ``uncertainty`` (Unc): largest expected reduction of positional
  uncertainty, summed over the entities in view; a search point adds, for
  each side its view covers, p_new * trace(covariance of that side's spawn
  region), the uncertainty a newly found entity loses.
- ``reward_uncertainty`` (RU): the (arm, candidate) with the largest V^p,
  without subtracting V^o.
- ``full_information`` (Sprague & Ballard): like ``reward``, but a look makes
  p_location = 1 for the fixated entity only (no periphery, no noise).
- ``sprague_ballard`` (Sprague and Ballard 2003, ``sprague_ballard``): one
  module per goal of every working arm (each object on its side, its
  container), each with its expected loss from uncertainty; the eyes go to
  the belief mean of the module with the largest loss (a look is taken to
  remove that module's uncertainty), or to the search point of largest
  search value where an arm knows no goal and that is larger. It weighs no
  imagined observation (``deliberates`` false); its fixed fixation
  duration (``arbiter.sprague_ballard_fixation_time``) is its decision
  time under the "paper" mode.

Fallback of the value-based strategies (the paper is silent): when no look is
expected to change any arm's value (every gain at most ``min_gain``), they
look at the stalest search point (the most objects expected unseen in its
view; ties: the first), so an idle gaze keeps the memory fresh. Without
search points they take the best candidate anyway.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping

import numpy as np

from gazedrake.decision import gaze_values as gv
from gazedrake.decision import horizon_values as hv
from gazedrake.decision import sprague_ballard as sb
from gazedrake.messages import ArmOutlook
from gazedrake.perception.detection.field_of_view import in_field_of_view
from gazedrake.perception.memory.particle_filter import EntityBelief
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.task_model import CONTAINER_ENTITY_IDS, OBJECT_ENTITY_START, SIDE_Y_DIRECTION, HandStatus

DEFAULT_MIN_GAIN = 1e-6
"""Gain (reward units) at or below which a look counts as worthless."""


@dataclasses.dataclass(frozen=True, eq=False)
class GazeProblem:
    """Everything a strategy may use for one decision.

    ``time`` is the simulator time of the decision (logged). ``beliefs`` are
    sorted by entity id on construction; each is a candidate fixation, so the
    caller leaves out what is not worth a look (a held object, say). ``spawn_regions``
    maps each arm's side to the centres (K, 3) of K equal cells that tile the
    table area where that side's new entities appear; a search point covers
    a side when one of them is in its view. ``spawn_staleness`` maps each
    side to (K,): the objects expected to have appeared since each cell was
    last seen (inf: never), a cell counting as seen when an object of
    ``object_radius`` at its centre is wholly in view. A search point's staleness for a side
    (``search_staleness``) is the sum over the cells in its view divided by
    K, so a view of the whole region counts every unseen object and a view
    of part of it only that part's share; ``new_entity_rate`` turns it into
    p_new (``gaze_values.new_entity_probability``). ``container_views``
    maps each side to (S,): whether each search point's view holds the
    usual place of that side's container whole; an arm that holds an object
    and has never seen its container searches those views
    (``search_inputs``).
    ``discount`` is the SMDP's gamma. ``diffusion_std`` and
    ``unseen_interval`` are the memory's unseen-diffusion rule (for
    ``reward_horizon``). ``last_visited`` is the loop key
    (``loop_key``) of the last fixation, for ``round_robin``; -1 before the
    first.
    """

    time: float
    arms: tuple[ArmOutlook, ...]
    beliefs: tuple[EntityBelief, ...]
    search_points: np.ndarray
    spawn_staleness: Mapping[str, np.ndarray]
    spawn_regions: Mapping[str, np.ndarray]
    container_views: Mapping[str, np.ndarray]
    eye_position: np.ndarray
    q: np.ndarray
    model: ObservationModel
    rng: np.random.Generator
    fov_y_deg: float
    aspect: float
    object_radius: float = 0.0
    """Radius (m) of the objects: a view sees a spawn cell, or an object's
    belief mean, when an object of this radius there is wholly in view
    (``cells_in_view``, ``entity_in_view``)."""
    container_radius: float = 0.0
    """Radius (m) of a sphere about a container's centre that holds its box
    (``task_model.CONTAINER_BOUNDING_RADIUS``): a view sees a container's belief mean
    when that sphere is wholly in view."""
    success: gv.SuccessModel = gv.SuccessModel(0.01)
    """When the arms' grasps and releases succeed (``qmdp.SuccessModel``):
    the right arm's; ``success.for_side`` gives each arm's."""
    n_observations: int = dataclasses.field(kw_only=True)
    new_entity_rate: float = gv.NEW_OBJECT_RATE
    fixation_cycle_time: float = dataclasses.field(kw_only=True)
    discount: float = 0.9
    decision_count: int = 0
    diffusion_std: float = dataclasses.field(kw_only=True)
    unseen_interval: float = dataclasses.field(kw_only=True)
    last_visited: int = -1
    table_centre_y: float = 0.0
    """y of the table's centre line (m): an object whose belief mean lies on
    an arm's side of it is a goal of that arm (``sprague_ballard``)."""
    container_view_test: Callable | None = None
    """(fixations (C, 3), box centres (K, 3)) -> (C, K) whether each view holds
    a container's box whole (``agent.ContainerViewTest``); None: a
    container is seen where the sphere that holds it is in view about its
    belief's mean (``entity_in_view``)."""

    def __post_init__(self) -> None:
        normalised = {
            "arms": tuple(self.arms),
            "beliefs": tuple(sorted(self.beliefs, key=lambda b: b.entity_id)),
            "search_points": np.asarray(self.search_points, dtype=float).reshape(-1, 3),
            "spawn_staleness": {side: np.asarray(v, dtype=float).reshape(-1) for side, v in
                                self.spawn_staleness.items()},
            "eye_position": np.asarray(self.eye_position, dtype=float).reshape(3),
        }
        for name, value in normalised.items():
            object.__setattr__(self, name, value)
        if not self.arms:
            raise ValueError("need at least one arm")
        missing = {a.side for a in self.arms} - set(self.spawn_regions)
        if missing:
            raise ValueError(f"no spawn region for arm side(s) {sorted(missing)}")
        for side, cells in self.spawn_regions.items():
            if self.spawn_staleness.get(side, np.empty(0)).shape != (len(cells),):
                raise ValueError(f"need one staleness per spawn cell on the {side} side")

    @functools.cached_property
    def entity_ids(self) -> np.ndarray:
        """Ids of the beliefs, ascending, (B,)."""
        return np.array([b.entity_id for b in self.beliefs], dtype=int)

    @functools.cached_property
    def entity_points(self) -> np.ndarray:
        """Belief means with heights, (B, 3): each belief's ``position3``."""
        if not self.beliefs:
            return np.empty((0, 3))
        return np.column_stack([np.array([b.mean for b in self.beliefs]), [b.height for b in self.beliefs]])

    @functools.cached_property
    def candidates(self) -> np.ndarray:
        """Entity fixation points then search points, (B + S, 3)."""
        return np.vstack([self.entity_points, self.search_points])

    @functools.cached_property
    def candidate_ids(self) -> np.ndarray:
        """Entity id of each candidate, -1 for search points."""
        return np.concatenate([self.entity_ids, np.full(self.search_points.shape[0], -1)])

    def belief(self, entity_id: int) -> EntityBelief:
        for b in self.beliefs:
            if b.entity_id == entity_id:
                return b
        raise ValueError(f"entity {entity_id} gates an arm but is not in memory")

    @functools.cached_property
    def entity_in_view(self) -> np.ndarray:
        """(C, B): whether each candidate fixation would see each entity
        whole were it at its belief mean: an object (or a container) of
        ``object_radius`` (``container_radius``) wholly inside the view.
        The triangulation drops a blob the image border cuts, so an
        imagined sighting of an entity half in view would promise an
        estimate that never comes (docs/results.md, "Stalls found by the studies")."""
        seen = np.empty((self.candidates.shape[0], len(self.beliefs)), dtype=bool)
        containers = self.entity_ids < OBJECT_ENTITY_START
        for kind, radius in ((containers, self.container_radius), (~containers, self.object_radius)):
            if kind.any():
                seen[:, kind] = in_field_of_view(self.eye_position, self.candidates, self.entity_points[kind],
                                                 self.fov_y_deg, self.aspect, radius)
        return seen

    def seen_probability(self, entity_id: int) -> np.ndarray:
        """(C,): the probability that each candidate's look shows the entity
        whole, over its belief: for a container, the share of its belief's
        mass (``VIEW_TEST_PARTICLES`` of its particles, resampled
        systematically) whose box a view holds whole
        (``container_view_test``); otherwise 1 where ``sees``, else 0."""
        if self.container_view_test is None or entity_id >= OBJECT_ENTITY_START:
            return self.sees(entity_id).astype(float)
        return self._container_seen_probabilities[entity_id]

    @functools.cached_property
    def _container_seen_probabilities(self) -> dict:
        """Container entity id -> (C,) ``seen_probability``, once per
        decision: a strategy asks for it per arm and per gated decision."""
        positions = (np.arange(VIEW_TEST_PARTICLES) + 0.5) / VIEW_TEST_PARTICLES
        probabilities = {}
        for belief in self.beliefs:
            if belief.entity_id < OBJECT_ENTITY_START:
                indices = np.minimum(np.searchsorted(np.cumsum(belief.weights), positions), len(belief.weights) - 1)
                centres = np.column_stack([belief.particles[indices], np.full(indices.size, belief.height)])
                probabilities[belief.entity_id] = self.container_view_test(self.candidates, centres).mean(axis=1)
        return probabilities

    def sees(self, entity_id: int) -> np.ndarray:
        """(C,): which candidates see ``entity_id``."""
        return self.entity_in_view[:, self.entity_ids == entity_id].any(axis=1)

    def repeat_weights(self, entity_id: int) -> np.ndarray:
        """(C, P): ``gaze_values.repeat_weights`` of ``entity_id``'s belief at
        every candidate, computed once per entity (row by row, so a subset
        of candidates takes its rows)."""
        if entity_id not in self._repeat_weights:
            self._repeat_weights[entity_id] = gv.repeat_weights(self.belief(entity_id), self.candidates, self.model)
        return self._repeat_weights[entity_id]

    @functools.cached_property
    def _repeat_weights(self) -> dict[int, np.ndarray]:
        """Entity id -> its ``repeat_weights``, filled as they are asked for."""
        return {}

    @functools.cached_property
    def cells_in_view(self) -> dict[str, np.ndarray]:
        """Side -> (S, K): which of that side's spawn cells each search point's view holds."""
        return {side: in_field_of_view(self.eye_position, self.search_points,
                                       np.asarray(cells, dtype=float).reshape(-1, 3), self.fov_y_deg, self.aspect,
                                       self.object_radius)
                for side, cells in self.spawn_regions.items()}

    @functools.cached_property
    def coverage(self) -> dict[str, np.ndarray]:
        """Side -> (S,): whether each search point's view reaches that side's spawn region."""
        return {side: seen.any(axis=1) for side, seen in self.cells_in_view.items()}

    @functools.cached_property
    def search_staleness(self) -> dict[str, np.ndarray]:
        """Side -> (S,): the objects expected unseen in each search point's
        view, in units of the whole region (see the class docstring)."""
        return {side: np.where(seen, self.spawn_staleness[side], 0.0).sum(axis=1) / max(seen.shape[1], 1)
                for side, seen in self.cells_in_view.items()}

    def search_inputs(self, arm: ArmOutlook) -> tuple[np.ndarray, np.ndarray]:
        """(staleness (S,), covers (S,)) of ``arm``'s search (``gaze_values.search_value``):
        for an arm holding an object its container, never seen but known to stand at its
        usual place, so a view holding that place finds it for sure (staleness inf);
        otherwise a new object in its side's spawn cells."""
        if arm.state.hand_status == HandStatus.GRASPING:
            covers = self.container_views.get(arm.side, np.zeros(self.search_points.shape[0], dtype=bool))
            return np.full(covers.shape, np.inf), covers
        return self.search_staleness[arm.side], self.coverage[arm.side]

    def p_new(self) -> dict[str, np.ndarray]:
        """Side -> (S,): probability that a search point's view holds an entity new to memory on that side."""
        return {side: gv.new_entity_probability(staleness, self.new_entity_rate)
                for side, staleness in self.search_staleness.items()}


VIEW_TEST_PARTICLES = 32
"""Particles of a container's belief that ``seen_probability`` tests."""

SEARCH_LOOP_START = 1_000_000_000
"""Loop key of the first search point: the search points follow every entity."""


def loop_key(entity_id: int, search_index: int) -> int:
    """Place of a fixation in round robin's loop: an entity by its id, the
    k-th search point after every entity, at ``SEARCH_LOOP_START`` + k."""
    return int(entity_id) if entity_id >= 0 else SEARCH_LOOP_START + int(search_index)


@dataclasses.dataclass(frozen=True, eq=False)
class GazeChoice:
    """Where to look (``point`` (3,)), for which entity (-1: search) and
    why; ``search_index`` is the search point's index (-1 for an entity)."""

    point: np.ndarray
    entity_id: int
    values: dict
    search_index: int = -1

    @property
    def loop_key(self) -> int:
        """This fixation's place in round robin's loop (``loop_key``)."""
        return loop_key(self.entity_id, self.search_index)


Imagination = Callable[[GazeProblem, ArmOutlook, EntityBelief, float], np.ndarray]
"""V^p (C,) of an arm with a gating entity, given its belief and V^o."""


def observed_values(problem: GazeProblem, arm: ArmOutlook, belief: EntityBelief, current: float) -> np.ndarray:
    """Eq. 8 with the observation model, each look's imagined sighting
    weighed by the probability that it shows the entity whole
    (``seen_probability``); a look that shows it not leaves V^o."""
    seen = problem.seen_probability(belief.entity_id)
    values = gv.fixation_values(problem.q, arm, belief, problem.candidates, problem.model,
                                problem.n_observations, problem.success.for_side(arm.side), problem.rng, seen > 0,
                                current)
    return np.where(seen == 1.0, values, current + seen * (values - current))   # V^p itself where p = 1


def fully_informed_values(problem: GazeProblem, arm: ArmOutlook, belief: EntityBelief,
                          current: float) -> np.ndarray:
    """Sprague & Ballard: fixating the entity makes p_location = 1; other looks change nothing."""
    values = np.full(problem.candidates.shape[0], current)
    values[problem.candidate_ids == arm.entity_id] = gv.best_value(problem.q, arm.state, 1.0)
    return values


def arm_gains(problem: GazeProblem, imagine: Imagination) -> tuple[gv.ArmGain, ...]:
    """V^o and V^p per candidate of every arm (eqs. 5-8 and the search value)."""
    return tuple(_arm_gain(problem, arm, imagine) for arm in problem.arms)


def _arm_gain(problem: GazeProblem, arm: ArmOutlook, imagine: Imagination) -> gv.ArmGain:
    n_candidates = problem.candidates.shape[0]
    if arm.needs_search:
        current = gv.unknown_value(problem.q, arm.state, problem.discount, problem.fixation_cycle_time)
        values = np.full(n_candidates, current)
    elif arm.entity_id < 0:
        current = gv.current_value(problem.q, arm, None, problem.success.for_side(arm.side))
        values = np.full(n_candidates, current)
    else:
        belief = problem.belief(arm.entity_id)
        current = gv.current_value(problem.q, arm, belief, problem.success.for_side(arm.side))
        values = imagine(problem, arm, belief, current)
    search = gv.search_value(problem.q, arm, *problem.search_inputs(arm),
                             problem.new_entity_rate, problem.fixation_cycle_time, problem.discount)
    values[len(problem.beliefs):] += search
    return gv.ArmGain(arm.side, current, values)


def candidate_choice(problem: GazeProblem, candidate: int, values: dict) -> GazeChoice:
    """The fixation of candidate ``candidate`` of ``problem`` (an index into
    ``candidates``), with ``values`` logged beside the time and the candidate."""
    values = {"time": float(problem.time), "candidate": int(candidate), **values}
    search_index = candidate - len(problem.beliefs) if candidate >= len(problem.beliefs) else -1
    return GazeChoice(problem.candidates[candidate].copy(), int(problem.candidate_ids[candidate]), values,
                      int(search_index))


def _check_candidates(problem: GazeProblem) -> int:
    n_candidates = problem.candidates.shape[0]
    if n_candidates == 0:
        raise ValueError("no candidate fixation: no entity in memory and no search point")
    return n_candidates


def _gain_log(gains: tuple[gv.ArmGain, ...]) -> dict:
    log = {}
    for g in gains:
        log[f"{g.side}_current"] = float(g.current)
        log[f"{g.side}_gain"] = g.gain
        log[f"{g.side}_values"] = [float(v) for v in g.values]
    return log


def _stalest_search(problem: GazeProblem) -> int:
    """The search point whose view holds the most objects expected unseen."""
    return len(problem.beliefs) + int(np.argmax(sum(problem.search_staleness.values())))


class _ValueStrategy:
    """Shared shape of the value-based strategies: gains per arm, a pick, the fallback."""

    name = ""
    deliberates = True
    """Whether the strategy weighs imagined observations (the paper's 0.5 s
    per decision) rather than choosing almost instantly."""
    imagine: Imagination = staticmethod(observed_values)

    def __init__(self, min_gain: float = DEFAULT_MIN_GAIN):
        self.min_gain = min_gain

    def _pick(self, gains: tuple[gv.ArmGain, ...]) -> int:
        """Index of the arm whose best candidate is looked at."""
        return gv.select_arm(gains)

    def decide(self, problem: GazeProblem) -> GazeChoice:
        _check_candidates(problem)
        gains = arm_gains(problem, self.imagine)
        log = {"strategy": self.name, **_gain_log(gains)}
        if max(g.gain for g in gains) <= self.min_gain and problem.search_points.shape[0]:
            return candidate_choice(problem, _stalest_search(problem), {**log, "arm": "", "fallback": 1.0})
        arm = gains[self._pick(gains)]
        return candidate_choice(problem, arm.best, {**log, "arm": arm.side, "fallback": 0.0})


class RewardStrategy(_ValueStrategy):
    """The paper's reward-based gaze (eqs. 4-8) with peripheral vision and search."""

    name = "reward"


class FullInformationStrategy(_ValueStrategy):
    """Reward-based gaze under Sprague & Ballard's assumption that a look removes all uncertainty."""

    name = "full_information"
    imagine = staticmethod(fully_informed_values)


class RewardUncertaintyStrategy(_ValueStrategy):
    """RU: the arm whose best candidate has the largest V^p itself (no V^o subtracted)."""

    name = "reward_uncertainty"

    def _pick(self, gains: tuple[gv.ArmGain, ...]) -> int:
        return int(np.argmax([g.values[g.best] for g in gains]))


def memory_candidates(problem: GazeProblem) -> np.ndarray:
    """Candidate indices of the baselines: the entities in memory, then the
    search points where an arm that needs a search would find what it
    lacks (``GazeProblem.search_inputs``: its container's usual place for
    an arm holding an object, its side's spawn region otherwise; all
    search points when that leaves none)."""
    _check_candidates(problem)
    n_entities = len(problem.beliefs)
    covering = np.zeros(problem.search_points.shape[0], dtype=bool)
    for arm in problem.arms:
        if arm.needs_search:
            covering |= problem.search_inputs(arm)[1]
    searches = n_entities + np.flatnonzero(covering)
    chosen = np.concatenate([np.arange(n_entities), searches]).astype(int)
    if chosen.size == 0:
        chosen = n_entities + np.arange(problem.search_points.shape[0])
    return chosen


class RandomStrategy:
    """Uniform over ``memory_candidates``."""

    deliberates = False

    def decide(self, problem: GazeProblem) -> GazeChoice:
        candidates = memory_candidates(problem)
        candidate = int(candidates[problem.rng.integers(candidates.size)])
        return candidate_choice(problem, candidate, {"strategy": "random"})


class RoundRobinStrategy:
    """The paper's loop through the entities in memory: the first of
    ``memory_candidates`` whose loop key (``loop_key``: entities by id, the
    search points after them in a fixed order) follows the last fixation's
    (``GazeProblem.last_visited``), wrapping around. What was added or
    removed since is neither skipped nor repeated."""

    deliberates = False

    def decide(self, problem: GazeProblem) -> GazeChoice:
        candidates = memory_candidates(problem)
        n_entities = len(problem.beliefs)
        keys = np.array([loop_key(problem.candidate_ids[c], c - n_entities) for c in candidates])
        later = np.flatnonzero(keys > problem.last_visited)
        candidate = int(candidates[later[np.argmin(keys[later])]] if later.size else candidates[np.argmin(keys)])
        return candidate_choice(problem, candidate, {"strategy": "round_robin"})


class StaticStrategy:
    """The table centre (the first search point), always."""

    deliberates = False

    def decide(self, problem: GazeProblem) -> GazeChoice:
        _check_candidates(problem)
        if problem.search_points.shape[0] == 0:
            raise ValueError("the static gaze needs the table centre as a search point")
        return candidate_choice(problem, len(problem.beliefs), {"strategy": "static"})


def uncertainty_reductions(problem: GazeProblem) -> np.ndarray:
    """Expected reduction of trace(cov) per candidate (C,), see the module
    docstring; each entity's weighed by the probability that the look shows
    it whole (``seen_probability``), as a cut view reduces nothing."""
    reductions = np.zeros(problem.candidates.shape[0])
    for belief in problem.beliefs:
        seen = problem.seen_probability(belief.entity_id)
        reductions += seen * gv.uncertainty_reduction(belief, problem.candidates, problem.model,
                                                      problem.n_observations, problem.rng, seen > 0)
    p_new = problem.p_new()
    for side, region in problem.spawn_regions.items():
        reductions[len(problem.beliefs):] += np.where(problem.coverage[side], p_new[side] * spawn_spread(region), 0.0)
    return reductions


def spawn_spread(region: np.ndarray) -> float:
    """trace of the (x, y) covariance of a spawn region's points (K, 3), spread evenly
    over the region: the positional uncertainty of an entity known only to be there."""
    return float(np.var(np.asarray(region, dtype=float)[:, :2], axis=0).sum())


class UncertaintyStrategy:
    """Unc: the candidate with the largest expected reduction of positional uncertainty."""

    deliberates = True

    def decide(self, problem: GazeProblem) -> GazeChoice:
        _check_candidates(problem)
        reductions = uncertainty_reductions(problem)
        return candidate_choice(problem, int(np.argmax(reductions)),
                                {"strategy": "uncertainty", "reductions": [float(r) for r in reductions]})


class HorizonRewardStrategy:
    """``reward_horizon``: the value of a look over both arms' next two gated
    decisions, diffused and discounted, estimated without bias
    (``horizon_values``); the best search point when no look has value,
    the stalest when nothing has."""

    name = "reward_horizon"
    deliberates = True

    def __init__(self, min_gain: float = DEFAULT_MIN_GAIN):
        self.min_gain = min_gain

    def decide(self, problem: GazeProblem) -> GazeChoice:
        n_candidates = _check_candidates(problem)
        n_entities = len(problem.beliefs)
        diffusion = hv.Diffusion(problem.diffusion_std, problem.unseen_interval, problem.fixation_cycle_time)
        decisions = [d for arm in problem.arms
                     for d in hv.gated_decisions(arm, problem.time, problem.fixation_cycle_time)
                     if d.entity_id in problem.entity_ids]
        search = np.concatenate([np.zeros(n_entities), hv.search_values(problem)])
        selection = hv.look_values(problem, decisions, np.arange(n_candidates), diffusion)
        best = int(np.argmax(selection + search))
        look = float(hv.look_values(problem, decisions, np.array([best]), diffusion)[0])
        best_search = int(np.argmax(search))
        log = {"strategy": self.name, "look_value": look, "search_value": float(search[best]),
               "selection_values": [float(v) for v in selection],
               "decisions": [[d.side, d.entity_id, float(d.delay)] for d in decisions]}
        if look + search[best] > self.min_gain and look + search[best] >= search[best_search]:
            basis = "value" if look > self.min_gain else "search"
            return candidate_choice(problem, best, {**log, "basis": basis})
        if search[best_search] > self.min_gain:
            return candidate_choice(problem, best_search, {**log, "basis": "search"})
        fallback = _stalest_search(problem) if problem.search_points.shape[0] else best
        return candidate_choice(problem, fallback, {**log, "basis": "fallback"})


def module_losses(problem: GazeProblem) -> list[tuple[str, int, float]]:
    """(arm side, entity id, loss) of every Sprague-Ballard module: each
    working arm's container and every object whose belief mean lies on its
    side (``sprague_ballard.module_loss``)."""
    modules = []
    for arm in problem.arms:
        direction = SIDE_Y_DIRECTION[arm.side]
        for belief in problem.beliefs:
            own = (belief.entity_id == CONTAINER_ENTITY_IDS[arm.side] if belief.kind == "container"
                   else direction * (belief.mean[1] - problem.table_centre_y) > 0)
            if own:
                loss = sb.module_loss(problem.q, sb.acting_state(belief.kind), belief.particles,
                                      belief.weights, belief.kind, problem.success.for_side(arm.side))
                modules.append((arm.side, belief.entity_id, loss))
    return modules


class SpragueBallardStrategy:
    """``sprague_ballard``: the module (goal) with the largest expected loss
    from uncertainty, its belief mean fixated; the best search point when
    its search value is larger; the stalest search point when nothing has
    value (see the module docstring)."""

    name = "sprague_ballard"
    deliberates = False

    def __init__(self, min_gain: float = DEFAULT_MIN_GAIN):
        self.min_gain = min_gain

    def decide(self, problem: GazeProblem) -> GazeChoice:
        _check_candidates(problem)
        modules = module_losses(problem)
        search = hv.search_values(problem)
        log = {"strategy": self.name, "losses": [[side, entity, float(loss)] for side, entity, loss in modules]}
        best_loss = max((loss for *_, loss in modules), default=0.0)
        best_search = float(search.max()) if search.size else 0.0
        if max(best_loss, best_search) <= self.min_gain:
            fallback = _stalest_search(problem) if problem.search_points.shape[0] else 0
            return candidate_choice(problem, fallback, {**log, "basis": "fallback"})
        if best_search > best_loss:
            return candidate_choice(problem, len(problem.beliefs) + int(np.argmax(search)), {**log, "basis": "search"})
        entity = next(entity for *_, entity, loss in modules if loss == best_loss)
        candidate = int(np.flatnonzero(problem.entity_ids == entity)[0])
        return candidate_choice(problem, candidate, {**log, "basis": "value"})

