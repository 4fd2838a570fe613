"""What a learnt gaze policy sees and does at a gaze decision, as
fixed-size numpy arrays: plain numerics on a ``GazeProblem``, no Drake,
no Gymnasium. The Gymnasium environment (``rl.environment``) poses them
to its agent, and ``policy_strategy`` to a policy run as a gaze strategy,
so that a policy learnt in the one runs unchanged in the other.

Everything here is read from the ``GazeProblem`` the arbiter poses, which
it builds from its ``DecisionInputs`` (the memory's beliefs, the arms'
outlooks, its own search bookkeeping): what the robot believes, never the
world's truth.

**Actions.** ``SpaceLayout``: one action per entity slot, then one per
search point. Slots 0 and 1 are the right and left containers (their
entity ids); the object slots after them are given to objects as they
enter the candidates, each keeping its slot while it stays one, a freed
slot going to the next newcomer (``EntitySlots``). The candidates are the
entities in memory that no hand holds, and the search points; an action
is valid (``action_mask``) when its slot holds a candidate. An object
that finds every slot taken has no action until one frees (``left_out``
counts them).

**Observation** (``observe``), a dict of float32 arrays, every feature
clipped to its bounds (``SpaceLayout.bounds``: times within the episode's
duration, positions and spreads within ``POSITION_BOUND``):

- ``entities`` (slots, ``ENTITY_FEATURES``): per slot whether it holds a
  candidate, whether it is a container, the belief's mean (x, y, m), its
  standard deviations and their correlation, the seconds since it was
  last seen, and per arm whether the arm's option under way aims at it
  (``target``), whether it gates the arm's next decision (``next``) and
  the decision after (``then``). Zeros for an empty slot.
- ``arms`` (right, left; ``ARM_FEATURES``): whether the arm works,
  whether it needs a search, the Table I state of its next decision (arm
  position one-hot, grasping, objects on the table), the seconds until
  that decision, and the same of the gated decision after it when one is
  known.
- ``search_points`` (S, ``SEARCH_FEATURES``): each point's (x, y) and its
  staleness for each side (objects expected unseen in its view,
  ``GazeProblem.search_staleness``; 0 for a side at rest).
- ``clock``: the decision's time and the seconds left in the episode.
"""

import dataclasses as dc

import numpy as np

from gazedrake.decision.gaze_strategies import GazeChoice, GazeProblem
from gazedrake.task_model import (
    CONTAINER_ENTITY_IDS,
    OBJECT_ENTITY_START,
    SIDES,
    ArmPosition,
    ArmState,
    HandStatus,
    TableStatus,
)

DEFAULT_OBJECT_SLOTS = 10
"""Object slots of the action space: the spawn regions hold about four
objects each, so ten leave room for a dropped one or two."""

POSITION_BOUND = 10.0
"""|x|, |y| and standard deviations (m) beyond any the table's beliefs reach."""

COUNT_BOUND = 1e6
"""Search staleness (objects expected unseen) beyond any a trial reaches."""

ARM_REFERENCES = ("target", "next", "then")
"""How an arm's outlook can name an entity: its option under way's target,
the gate of its next decision, the gate of the decision after."""

ENTITY_FEATURES = ("present", "container", "mean_x", "mean_y", "std_x", "std_y", "correlation", "unseen_for",
                   *(f"{side}_{reference}" for side in SIDES for reference in ARM_REFERENCES))

_STATE_FEATURES = (*(f"on_{p.name.lower()}" for p in ArmPosition), "grasping", "objects_on_table")

ARM_FEATURES = ("working", "needs_search", *_STATE_FEATURES, "decision_in",
                "then_known", *(f"then_{name}" for name in _STATE_FEATURES), "then_in")

SEARCH_FEATURES = ("x", "y", *(f"{side}_staleness" for side in SIDES))

CLOCK_FEATURES = ("time", "time_left")

OBSERVATION_FEATURES = {"entities": ENTITY_FEATURES, "arms": ARM_FEATURES, "search_points": SEARCH_FEATURES,
                        "clock": CLOCK_FEATURES}
"""Each key of the observation and the names of its last axis."""

_TIMES = ("unseen_for", "decision_in", "then_in", "time", "time_left")
_RANGES = {"mean_x": (-POSITION_BOUND, POSITION_BOUND), "mean_y": (-POSITION_BOUND, POSITION_BOUND),
           "x": (-POSITION_BOUND, POSITION_BOUND), "y": (-POSITION_BOUND, POSITION_BOUND),
           "std_x": (0.0, POSITION_BOUND), "std_y": (0.0, POSITION_BOUND), "correlation": (-1.0, 1.0),
           **{f"{side}_staleness": (0.0, COUNT_BOUND) for side in SIDES}}
"""Each feature's range but the flags' [0, 1] and the times' [0, duration]."""


@dc.dataclass(frozen=True)
class SpaceLayout:
    """The fixed shapes and bounds of an episode's actions and observations:
    ``object_slots`` object slots, ``search_points`` search points, episodes
    of ``duration`` seconds."""

    object_slots: int
    search_points: int
    duration: float

    @property
    def entity_slots(self) -> int:
        """The containers' slots and the objects'."""
        return OBJECT_ENTITY_START + self.object_slots

    @property
    def actions(self) -> int:
        return self.entity_slots + self.search_points

    def shapes(self) -> dict:
        """Each observation key's array shape."""
        rows = {"entities": self.entity_slots, "arms": len(SIDES), "search_points": self.search_points}
        return {key: (rows[key], len(names)) if key in rows else (len(names),)
                for key, names in OBSERVATION_FEATURES.items()}

    def bounds(self) -> dict:
        """Each observation key's (low, high), float32 arrays of its shape."""
        shapes = self.shapes()
        bounds = {}
        for key, names in OBSERVATION_FEATURES.items():
            ranges = np.array([(0.0, self.duration) if name in _TIMES else _RANGES.get(name, (0.0, 1.0))
                               for name in names], dtype=np.float32)
            bounds[key] = tuple(np.broadcast_to(ranges[:, i], shapes[key]).copy() for i in (0, 1))
        return bounds

    def search_actions(self) -> np.ndarray:
        """(actions,) bool: the search points' actions, valid at every decision."""
        return np.arange(self.actions) >= self.entity_slots

    def action_mask(self, slot_of: dict) -> np.ndarray:
        """(actions,) int8: 1 for the slots that hold a candidate (``slot_of``
        from ``EntitySlots.update``) and for every search point."""
        mask = self.search_actions().astype(np.int8)
        mask[list(slot_of.values())] = 1
        return mask

    def checked_action(self, action, mask: np.ndarray) -> int:
        """``action`` as an int, if it is a whole number that ``mask``
        (``action_mask``) allows; ValueError naming it otherwise."""
        value = np.asarray(action)
        if value.ndim != 0 or not np.issubdtype(value.dtype, np.integer):
            raise ValueError(f"an action is a whole number in [0, {self.actions}), got {action!r}")
        action = int(value)
        if not 0 <= action < self.actions:
            raise ValueError(f"action {action} is outside [0, {self.actions})")
        if not mask[action]:
            raise ValueError(f"action {action} is masked out: entity slot {action} holds no candidate at this "
                             f"decision; valid actions: {np.flatnonzero(mask).tolist()}")
        return action

    def candidate_of_action(self, action: int, problem: GazeProblem, slot_of: dict) -> int:
        """The index into ``problem.candidates`` that the valid ``action`` fixates."""
        if action >= self.entity_slots:
            return len(problem.beliefs) + action - self.entity_slots
        entity = next(entity for entity, slot in slot_of.items() if slot == action)
        return int(np.flatnonzero(problem.entity_ids == entity)[0])

    def action_of_choice(self, choice: GazeChoice, slot_of: dict) -> int:
        """The action that fixates what ``choice`` fixates: its entity's slot,
        or its search point's action. ValueError for an entity with no slot."""
        if choice.entity_id < 0:
            return self.entity_slots + choice.search_index
        if choice.entity_id not in slot_of:
            raise ValueError(f"entity {choice.entity_id} has no slot: all {self.object_slots} object slots are taken")
        return slot_of[choice.entity_id]

    def observe(self, problem: GazeProblem, slot_of: dict) -> dict:
        """The observation of ``problem`` (see the module docstring), each
        feature clipped to ``bounds``."""
        time = float(problem.time)
        arms = {arm.side: arm for arm in problem.arms}
        entities = np.zeros(self.shapes()["entities"])
        for belief in problem.beliefs:
            if belief.entity_id in slot_of:
                entities[slot_of[belief.entity_id]] = _entity_row(belief, arms, time)
        rows = [_arm_row(arms[side], time) if side in arms else [0.0] * len(ARM_FEATURES) for side in SIDES]
        staleness = [problem.search_staleness.get(side, np.zeros(self.search_points)) for side in SIDES]
        observation = {
            "entities": entities,
            "arms": np.array(rows),
            "search_points": np.column_stack([problem.search_points[:, :2], *staleness]),
            "clock": np.array([time, self.duration - time]),
        }
        bounds = self.bounds()
        return {key: np.clip(value, *bounds[key]).astype(np.float32) for key, value in observation.items()}


class EntitySlots:
    """The entity slot of each candidate entity of one episode, kept while it
    stays a candidate (see the module docstring)."""

    def __init__(self, layout: SpaceLayout):
        self._object_of_slot = [-1] * layout.object_slots
        self.left_out = 0
        """Candidate objects of the latest ``update`` that found no free slot."""

    def update(self, entity_ids) -> dict:
        """Entity id -> slot for the candidates ``entity_ids`` (ascending):
        the containers at their ids, objects kept in their slots, newcomers
        in the lowest free ones."""
        ids = [int(i) for i in entity_ids]
        objects = {i for i in ids if i >= OBJECT_ENTITY_START}
        self._object_of_slot = [i if i in objects else -1 for i in self._object_of_slot]
        for entity in sorted(objects - set(self._object_of_slot)):
            if -1 in self._object_of_slot:
                self._object_of_slot[self._object_of_slot.index(-1)] = entity
        slots = {i: i for i in ids if i < OBJECT_ENTITY_START}
        slots.update({entity: OBJECT_ENTITY_START + k for k, entity in enumerate(self._object_of_slot)
                      if entity >= 0})
        self.left_out = len(objects) - sum(entity >= 0 for entity in self._object_of_slot)
        return slots


def _state_features(state: ArmState) -> list:
    position = [float(state.arm_position == p) for p in ArmPosition]
    return [*position, float(state.hand_status == HandStatus.GRASPING),
            float(state.table_status == TableStatus.OBJECTS_ON_TABLE)]


def _arm_row(arm, time: float) -> list:
    then_known = arm.then_state is not None and np.isfinite(arm.then_at)
    then = (_state_features(arm.then_state) + [max(arm.then_at - time, 0.0)] if then_known
            else [0.0] * (len(_STATE_FEATURES) + 1))
    return [1.0, float(arm.needs_search), *_state_features(arm.state), max(arm.decision_at - time, 0.0),
            float(then_known), *then]


def _spread(covariance: np.ndarray) -> list:
    """Standard deviations of x and y and their correlation (0 where one is 0)."""
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    product = std[0] * std[1]
    return [std[0], std[1], covariance[0, 1] / product if product > 0 else 0.0]


def _entity_row(belief, arms: dict, time: float) -> list:
    entity = belief.entity_id
    references = [float(entity == getattr(arms[side], field)) if side in arms else 0.0
                  for side in SIDES for field in ("target_id", "entity_id", "then_entity_id")]
    return [1.0, float(entity in CONTAINER_ENTITY_IDS.values()), *belief.mean, *_spread(belief.covariance),
            max(time - belief.last_seen, 0.0), *references]
