"""Ground truth of the pick-and-place task (plain numpy).

Where every object really is, which hand holds it, what fell into which
container, and the rules of the paper's task: a new object every
``spawn_period`` seconds and after every correct placement, at a random spot
of a random side's spawn region at least ``min_spacing`` from every object
on the table (the other side's when that one is full; none when both are);
the magnet grasp, which holds when the hand is empty and the palm is
close enough to an object (``arm_model.outcomes.grasp_holds``); and
release, which places the object when the palm is over its side's
container (``outcomes.over_footprint``), lets it fall on the table where
the palm is otherwise, or drops it off the table when the palm is beyond
the table's edge.
"""

import dataclasses as dc

import numpy as np

from gazedrake.arm_model.outcomes import grasp_holds, over_footprint, planar_distances
from gazedrake.immutable import frozen_array
from gazedrake.messages import WorldState
from gazedrake.task_model import SIDES, ObjectStatus, side_xy
from gazedrake.world.scene_models import OBJECT_RADIUS


@dc.dataclass(frozen=True)
class TaskRules:
    """The numbers of the task, taken from the Scenario at build time."""

    seed: int
    table_height: float
    table_bounds: np.ndarray
    spawn_x: tuple
    spawn_y_right: tuple
    container_xy: dict
    grasp_sensitivity: float
    spawn_period: float
    min_spacing: float
    grasp_height: float
    """Height of the palm centre above a held object's centre."""
    spawn_sides: tuple = (0, 1)
    """Indices (into ``SIDES``) of the sides whose regions new objects
    appear in: both, or the working arm's alone in the single-arm task."""

    def object_height(self) -> float:
        return self.table_height + OBJECT_RADIUS


def initial_world(pool_size: int, rules: TaskRules) -> WorldState:
    """An empty table; the first spawns come from ``spawn_initial``."""
    return WorldState(
        status=frozen_array(np.zeros(pool_size), int),
        positions=frozen_array(np.zeros((pool_size, 3))),
        side=frozen_array(-np.ones(pool_size), int),
        holding=frozen_array([-1, -1], int),
        grip_seen=frozen_array([0, 0], int),
        spawn_serial=frozen_array(-np.ones(pool_size), int),
        next_spawn_time=rules.spawn_period, spawn_count=0, placed_count=0,
        dropped_count=0)


SPAWN_TRIES = 100
"""Random draws a spawn region gets to find a spot ``min_spacing`` away
from every object on the table before it counts as full."""


def _spawn_point(rules, rng, side, occupied) -> np.ndarray | None:
    """A random point of ``side``'s spawn region at least ``min_spacing``
    from every object in ``occupied``, or None when ``SPAWN_TRIES`` draws
    found none (the region is full: a new object there would overlap
    one on the table)."""
    y_range = np.sort([side_xy([0, y], side)[1] for y in rules.spawn_y_right])
    for _ in range(SPAWN_TRIES):
        xy = np.array([rng.uniform(*rules.spawn_x), rng.uniform(*y_range)])
        if len(occupied) == 0 or np.min(np.linalg.norm(
                occupied[:, :2] - xy, axis=1)) >= rules.min_spacing:
            return np.array([*xy, rules.object_height()])
    return None


def free_slot(world: WorldState) -> int:
    """The pool slot a new object takes: a never-used one, else the slot
    of the object placed longest ago (placed objects have left the scene),
    so that a trial of any length runs the task; -1 when every slot is on
    the table or in a hand (or dropped)."""
    unused = world.objects_with(ObjectStatus.INACTIVE)
    if len(unused):
        return int(unused[0])
    placed = world.objects_with(ObjectStatus.PLACED)
    if len(placed):
        return int(placed[np.argmin(world.spawn_serial[placed])])
    return -1


NO_FREE_SLOT = "no free pool slot"
NO_ROOM = "no room in either spawn region"
"""Why ``spawn`` put no object on the table."""


def _spawn_order(rules: TaskRules, rng) -> tuple:
    """The sides a new object tries, in order: a random one of the two,
    then the other; only the one side of ``rules.spawn_sides`` when it
    names one (no draw)."""
    if len(rules.spawn_sides) == 1:
        return tuple(rules.spawn_sides)
    first = int(rng.integers(2))
    return first, 1 - first


def spawn(world: WorldState, rules: TaskRules, rng):
    """Puts a new object on a random side, or on the other side when the
    first has no room (on the one side of ``rules.spawn_sides`` when it
    names one); returns (world, slot, "") or, when it cannot,
    (world, -1, NO_FREE_SLOT or NO_ROOM)."""
    slot = free_slot(world)
    if slot < 0:
        return world, -1, NO_FREE_SLOT
    on_table = world.positions[world.objects_with(ObjectStatus.ON_TABLE)]
    for side_index in _spawn_order(rules, rng):
        point = _spawn_point(rules, rng, SIDES[side_index], on_table)
        if point is not None:
            break
    else:
        return world, -1, NO_ROOM
    status, positions, side, serial = (
        world.status.copy(), world.positions.copy(), world.side.copy(),
        world.spawn_serial.copy())
    status[slot], positions[slot], side[slot], serial[slot] = (
        ObjectStatus.ON_TABLE, point, side_index, world.spawn_count)
    return world.replace(status=status, positions=positions, side=side,
                         spawn_serial=serial,
                         spawn_count=world.spawn_count + 1), slot, ""


def grasp(world: WorldState, rules: TaskRules, arm: int, palm):
    """The magnet: the nearest object on the table within the sensitivity
    of the palm centre (table plane) sticks to an empty hand. Returns
    (world, slot or -1)."""
    candidates = world.objects_with(ObjectStatus.ON_TABLE)
    if world.holding[arm] >= 0 or len(candidates) == 0:
        return world, -1
    distances = planar_distances(palm, world.positions[candidates])
    best = int(np.argmin(distances))
    if not grasp_holds(distances[best], rules.grasp_sensitivity):
        return world, -1
    slot = int(candidates[best])
    status, holding = world.status.copy(), world.holding.copy()
    status[slot], holding[arm] = ObjectStatus.IN_HAND, slot
    return world.replace(status=status, holding=holding), slot


def release_outcome(rules: TaskRules, arm: int, palm) -> str:
    """Where an object let go at ``palm`` ends: "placed" over the arm's own
    container, "on_table" over the table, "dropped" beyond it."""
    if over_footprint(palm, rules.container_xy[SIDES[arm]]):
        return "placed"
    bounds = rules.table_bounds
    inside = (bounds[0, 0] <= palm[0] <= bounds[0, 1]
              and bounds[1, 0] <= palm[1] <= bounds[1, 1])
    return "on_table" if inside else "dropped"


def release(world: WorldState, rules: TaskRules, arm: int, palm):
    """Lets go of the held object; returns (world, slot, outcome), outcome
    None when the hand was empty."""
    slot = int(world.holding[arm])
    if slot < 0:
        return world, slot, None
    outcome = release_outcome(rules, arm, palm)
    status, positions, holding = (world.status.copy(),
                                  world.positions.copy(),
                                  world.holding.copy())
    holding[arm] = -1
    if outcome == "placed":
        status[slot] = ObjectStatus.PLACED
        positions[slot] = [*rules.container_xy[SIDES[arm]],
                           rules.object_height()]
    elif outcome == "on_table":
        status[slot] = ObjectStatus.ON_TABLE
        positions[slot] = [palm[0], palm[1], rules.object_height()]
    else:
        status[slot] = ObjectStatus.DROPPED
    world = world.replace(
        status=status, positions=positions, holding=holding,
        placed_count=world.placed_count + (outcome == "placed"),
        dropped_count=world.dropped_count + (outcome == "dropped"))
    return world, slot, outcome
