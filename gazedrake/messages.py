"""The typed messages that flow between the systems: the bottom floor.

Each producer publishes the narrow message its consumers need, and every
layer imports these types from here, so the world, perception, control and
decision layers never import each other in a circle. Plain frozen
dataclasses on numpy; this module imports only the other floor modules
(``task_model``, ``immutable``).

Every message is ``Immutable`` (copying returns the value itself) and has a
default, which serves as the model value of the abstract ports that carry it.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from gazedrake.immutable import Immutable, frozen_array
from gazedrake.task_model import ArmPosition, ArmState, HandStatus, ObjectStatus, TableStatus


@dc.dataclass(frozen=True)
class FixationCommand(Immutable):
    """Where to look; ``command_id`` grows by one with every command
    (the GazeArbiter to the GazeController)."""

    command_id: int = 0
    point: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([1.0, 0.0, 0.0]))


@dc.dataclass(frozen=True)
class GazeState(Immutable):
    """The current gaze shift, from the GazeController. Replaced, never
    changed."""

    fixation_id: int = 0
    point: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([1.0, 0.0, 0.0]))
    t_start: float = 0.0
    settle_time: float = 0.0
    """When the shift has finished and the image can be read."""

    q_start: np.ndarray = dc.field(default_factory=lambda: frozen_array(
        np.zeros(6)))
    q_goal: np.ndarray = dc.field(default_factory=lambda: frozen_array(
        np.zeros(6)))

    def settled(self, time: float) -> bool:
        return time >= self.settle_time


@dc.dataclass(frozen=True)
class WorldState(Immutable):
    """The ground truth at one moment, from the World. Replaced, never
    changed. The default is an empty pool (a port's model value)."""

    status: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([], int))
    """ObjectStatus per pool slot."""

    positions: np.ndarray = dc.field(
        default_factory=lambda: frozen_array(np.zeros((0, 3))))
    """(N, 3) object centres; for a held object, where it was grasped."""

    side: np.ndarray = dc.field(default_factory=lambda: frozen_array([], int))
    """Spawn side per slot: 0 right, 1 left, -1 none."""

    holding: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([-1, -1], int))
    """Slot held by each arm (right, left), -1 for an empty hand."""

    grip_seen: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([0, 0], int))
    """The last grip command of each arm that the world has acted on."""

    spawn_serial: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([], int))
    """Per slot, the spawn count when it last spawned (-1 never): placed
    objects' slots are reused, the longest-placed first."""

    next_spawn_time: float = np.inf
    spawn_count: int = 0
    placed_count: int = 0
    dropped_count: int = 0
    skipped_count: int = 0
    """Spawns skipped for want of a free pool slot."""

    failed_grasp_count: int = 0
    """Magnet closings that caught nothing."""

    version: int = 0
    """Counts changes: every ``replace`` makes a higher version."""

    def replace(self, **changes) -> WorldState:
        frozen = {k: frozen_array(v, getattr(self, k).dtype)
                  for k, v in changes.items()
                  if isinstance(getattr(self, k), np.ndarray)}
        return dc.replace(self, **{**changes, **frozen},
                          version=self.version + 1)

    def objects_with(self, status: ObjectStatus) -> np.ndarray:
        return np.flatnonzero(self.status == status)


@dc.dataclass(frozen=True)
class ArmOutlook(Immutable):
    """The decision an arm faces next, as its policy will face it (from
    each ArmOptionController, for the gaze strategies).

    ``state`` is the Table I state of that decision: the arm's current one
    when it is idle, else the one its option under way ends in when it
    succeeds at its current goal; tableStatus as the policy reads it from
    the memory. ``entity_id`` is the entity whose location gates that
    decision (eq. 3): the target object when the next choice is graspObject
    vs moveToObject (from onObject / empty), the container when it is
    releaseObject (from onContainer / grasping), -1 when no location gates
    it. ``needs_search``: the arm knows no object on its side, or needs its
    container and has never seen it. ``target_id`` is the entity the arm's
    option under way (or its last one) aims at, -1 for none.

    The horizon of two decisions (for ``reward_horizon``): ``decision_at``
    is the simulator time of that next decision (the end of the option
    under way; at or before now for an idle arm). ``then_state``,
    ``then_entity_id`` and ``then_at`` describe the next decision gated by
    a location after it, on the path where the options succeed: the
    container's release while the hand holds or is about to grasp an
    object, the next object's grasp otherwise (-1 and inf when there is
    none, or none known); ``then_at`` adds Table II's mean durations of
    the options in between.
    """

    side: str = "right"
    state: ArmState = ArmState(ArmPosition.OUTSIDE_TABLE, HandStatus.EMPTY,
                               TableStatus.EMPTY)
    entity_id: int = -1
    needs_search: bool = False
    target_id: int = -1
    decision_at: float = 0.0
    then_state: ArmState | None = None
    then_entity_id: int = -1
    then_at: float = float("inf")
    working: bool = True
    """False for the arm at rest of the single-arm task: it takes no
    decision, and the gaze strategies leave it out."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "entity_id", int(self.entity_id))
        object.__setattr__(self, "needs_search", bool(self.needs_search))
        object.__setattr__(self, "target_id", int(self.target_id))
        object.__setattr__(self, "then_entity_id", int(self.then_entity_id))
        if self.needs_search and self.entity_id >= 0:
            raise ValueError("an arm that needs search has no gating entity "
                             "in memory")


@dc.dataclass(frozen=True)
class MissedReach(Immutable):
    """The latest move of an arm that reached its goal but not its target,
    as the arm feels it (its hand closed on nothing there): the target
    ``target_id`` is not in the region about ``centre`` (x, y) where the
    move would have ended on it, a disc of radius ``half_width`` (an
    object: the grasp sensitivity) or, when ``square``, the square of that
    half side (a container: its footprint). ``count`` numbers an arm's
    misses (0: none yet), so that the memory uses each once."""

    count: int = 0
    target_id: int = -1
    centre: np.ndarray = dc.field(default_factory=lambda: frozen_array([0.0, 0.0]))
    half_width: float = 0.0
    square: bool = False


@dc.dataclass(frozen=True)
class ArmStatus(Immutable):
    """What an arm knows of its own hand (proprioception), from each
    ArmOptionController for the visual memory: where the hand is in Table
    I's terms, whether it holds an object and which one (-1: none), and
    its latest missed reach (``MissedReach``)."""

    arm_position: ArmPosition = ArmPosition.OUTSIDE_TABLE
    hand_status: HandStatus = HandStatus.EMPTY
    held_id: int = -1
    last_miss: MissedReach = MissedReach()


@dc.dataclass(frozen=True)
class OptionCommand(Immutable):
    """What an arm's policy tells the arm (from each ArmOptionChooser of
    the agent to its ArmOptionController in the station).

    While the arm is idle, ``option`` is the option it runs next (an
    ``Option``; None: wait) and ``target_id`` its target (-1 for none);
    while an option runs, ``target_id`` is that option's target.
    ``target_position`` is the latest estimate of the target's centre
    (None when none is known): where an option starts for, and what a
    move under way re-targets on. ``estimate_version`` tells estimates
    apart (``BeliefSet.version``), so that the arm re-plans only on a new
    one. ``record`` is what the log keeps of the choice, as (field, value)
    pairs: the success the policy predicts for a grasp or release, the
    goal another rule would have taken."""

    option: int | None = None
    target_id: int = -1
    target_position: np.ndarray | None = None
    estimate_version: int = -1
    record: tuple = ()
