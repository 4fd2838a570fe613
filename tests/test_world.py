"""The World system: magnet grasp, release and the spawn schedule."""

import numpy as np
import pytest
from conftest import LoggedSystem
from pydrake.systems.framework import DiagramBuilder

from gazedrake.scenario import Scenario
from gazedrake.station import task_rules
from gazedrake.task_model import ObjectStatus
from gazedrake.world import task
from gazedrake.world.scene import AddScene, object_pool_size
from gazedrake.world.world_system import World

SENSITIVITY = 0.01


class WorldHarness:
    """The World alone, its grip and palm inputs fixed by the test."""

    def __init__(self, initial_objects=2):
        scenario = Scenario()
        scenario.task.grasp_sensitivity = SENSITIVITY
        scene = AddScene(DiagramBuilder(), scenario)
        self.rules = task_rules(scenario, scene)
        self.world = World(rules=self.rules, pool_size=6,
                           initial_objects=initial_objects)
        logged = LoggedSystem(self.world)
        self.context = logged.context
        self.set_hand("right", 0, [0.0, 0.0, 0.5])
        self.set_hand("left", 0, [0.0, 0.0, 0.5])
        self.clock = logged.start()
        self.log = logged.log

    def set_hand(self, side, grip, palm):
        self.world.GetInputPort(f"{side}_grip").FixValue(self.context,
                                                         [grip])
        self.world.GetInputPort(f"{side}_palm_position").FixValue(
            self.context, np.asarray(palm, float))

    def step(self, seconds=0.02):
        self.clock.AdvanceTo(self.context.get_time() + seconds)
        return self.state()

    def state(self):
        return self.world.world_state(self.context)

    def object_on(self, side):
        state = self.state()
        index = {"right": 0, "left": 1}[side]
        slots = [s for s in state.objects_with(ObjectStatus.ON_TABLE)
                 if state.side[s] == index]
        return slots[0] if slots else None


def _harness_with_object(side):
    for seed_objects in range(2, 6):
        harness = WorldHarness(initial_objects=seed_objects)
        slot = harness.object_on(side)
        if slot is not None:
            return harness, slot
    pytest.fail("no object spawned on that side")


@pytest.mark.parametrize("fraction, held", [(0.9, True), (1.1, False)])
def test_grasp_holds_only_within_the_sensitivity(fraction, held):
    harness, slot = _harness_with_object("right")
    position = harness.state().positions[slot]
    offset = np.array([fraction * SENSITIVITY, 0.0, 0.03])
    harness.set_hand("right", 1, position + offset)
    state = harness.step()
    assert (state.holding[0] == slot) == held
    assert (state.status[slot] == ObjectStatus.IN_HAND) == held
    assert state.failed_grasp_count == (not held)


def test_a_full_hand_does_not_grasp_again():
    harness, slot = _harness_with_object("right")
    harness.set_hand("right", 1, harness.state().positions[slot])
    harness.step()
    harness.set_hand("right", 0, harness.state().positions[slot])
    harness.step()  # let go over the table
    assert harness.state().holding[0] == -1


def test_held_object_follows_the_palm():
    harness, slot = _harness_with_object("right")
    harness.set_hand("right", 1, harness.state().positions[slot])
    harness.step()
    palm = np.array([0.2, -0.2, 0.15])
    harness.set_hand("right", 1, palm)
    q = harness.world.GetOutputPort("object_positions").Eval(
        harness.context).reshape(-1, 7)
    np.testing.assert_allclose(q[slot, 4:], palm - [0, 0, 0.03])


def test_release_over_the_container_places_and_spawns():
    harness, slot = _harness_with_object("right")
    harness.set_hand("right", 1, harness.state().positions[slot])
    harness.step()
    spawned = harness.state().spawn_count
    container = [*harness.rules.container_xy["right"], 0.08]
    harness.set_hand("right", 1, container)
    harness.step()
    harness.set_hand("right", 0, container)
    state = harness.step()
    assert state.status[slot] == ObjectStatus.PLACED
    assert state.placed_count == 1
    assert state.spawn_count == spawned + 1
    assert harness.log.of_kind("spawn")[-1]["reason"] == "placement"


@pytest.mark.parametrize("palm, status", [
    ([0.30, -0.12, 0.08], ObjectStatus.ON_TABLE),
    ([0.30, -0.60, 0.08], ObjectStatus.DROPPED)])
def test_release_elsewhere_falls_where_the_palm_is(palm, status):
    harness, slot = _harness_with_object("right")
    harness.set_hand("right", 1, harness.state().positions[slot])
    harness.step()
    harness.set_hand("right", 1, palm)
    harness.step()
    harness.set_hand("right", 0, palm)
    state = harness.step()
    assert state.status[slot] == status
    assert state.placed_count == 0
    if status == ObjectStatus.ON_TABLE:
        np.testing.assert_allclose(state.positions[slot][:2], palm[:2])


def test_objects_spawn_every_sixty_seconds():
    harness = WorldHarness(initial_objects=0)
    assert harness.state().spawn_count == 0
    harness.step(59.9)
    assert harness.state().spawn_count == 0
    harness.step(0.2)
    assert harness.state().spawn_count == 1
    harness.step(60.0)
    assert harness.state().spawn_count == 2
    times = [e["time"] for e in harness.log.of_kind("spawn")]
    assert times == pytest.approx([60.0, 120.0])


def test_spawns_lie_in_the_spawn_regions():
    harness = WorldHarness(initial_objects=6)
    state = harness.state()
    x, y = state.positions[:, 0], state.positions[:, 1]
    assert np.all((x >= 0.20) & (x <= 0.30))
    assert np.all((np.abs(y) >= 0.04) & (np.abs(y) <= 0.16))
    assert np.all(np.sign(y) == np.where(state.side == 0, -1, 1))


def test_an_exhausted_pool_is_logged_not_silent():
    harness = WorldHarness(initial_objects=6)
    harness.step(60.1)
    assert harness.state().spawn_count == 6
    assert harness.log.count("spawn_skipped") == 1
    assert harness.log.of_kind("spawn_skipped")[0]["cause"] == task.NO_FREE_SLOT
    assert harness.state().skipped_count == 1


def _fill_table(rules, pool=40):
    """Spawns into a 40-slot pool until a spawn finds no room; the world
    and the (slot, cause) of every spawn."""
    world, outcomes = task.initial_world(pool, rules), []
    for k in range(pool):
        world, slot, cause = task.spawn(world, rules,
                                        np.random.default_rng([7, k]))
        outcomes.append((slot, cause))
        if cause:
            break
    return world, outcomes


def test_no_spawn_lands_within_the_spacing_of_an_object_on_the_table():
    rules = WorldHarness().rules
    world, outcomes = _fill_table(rules)
    xy = world.positions[world.objects_with(ObjectStatus.ON_TABLE), :2]
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    assert np.min(gaps[np.triu_indices(len(xy), 1)]) >= rules.min_spacing
    assert outcomes[-1] == (-1, task.NO_ROOM)


def test_a_full_spawn_region_sends_new_objects_to_the_other_side():
    rules = WorldHarness().rules
    world, _ = _fill_table(rules)
    on_table = world.objects_with(ObjectStatus.ON_TABLE)
    per_side = np.bincount(world.side[on_table], minlength=2)
    assert np.all(per_side >= 3)  # both regions filled before a skip


def _place_one(harness, side="right"):
    """Grasps an object of ``side`` and releases it over its container."""
    slot = harness.object_on(side)
    harness.set_hand(side, 1, harness.state().positions[slot])
    harness.step()
    container = [*harness.rules.container_xy[side], 0.08]
    harness.set_hand(side, 1, container)
    harness.step()
    harness.set_hand(side, 0, container)
    harness.step()
    return slot


def test_placed_objects_slots_are_reused_so_the_pool_never_runs_out():
    harness = WorldHarness(initial_objects=6)   # the whole pool of 6
    for _ in range(15):
        side = "right" if harness.object_on("right") is not None else "left"
        _place_one(harness, side)
    state = harness.state()
    assert state.placed_count == 15
    assert state.spawn_count == 6 + 15
    assert harness.log.count("spawn_skipped") == 0
    assert len(state.objects_with(ObjectStatus.ON_TABLE)) == 6


def test_a_freed_slot_is_reused_and_logged_by_entity_id():
    harness = WorldHarness(initial_objects=6)
    first = _place_one(harness, "right" if harness.object_on("right")
                       is not None else "left")
    respawned = harness.log.of_kind("spawn")[-1]["entity"]
    assert respawned == first + 2   # entity id of the slot just freed
    assert harness.state().status[first] == ObjectStatus.ON_TABLE


def test_free_slot_prefers_unused_then_the_oldest_placed():
    harness = WorldHarness(initial_objects=0)
    world = harness.state()
    assert task.free_slot(world) == 0
    status = np.full(6, ObjectStatus.ON_TABLE)
    status[[1, 4]] = ObjectStatus.PLACED
    world = world.replace(status=status,
                          spawn_serial=np.array([0, 5, 1, 2, 3, 4]))
    assert task.free_slot(world) == 4   # spawned (serial 4) before slot 1
    world = world.replace(status=np.full(6, ObjectStatus.ON_TABLE))
    assert task.free_slot(world) == -1


def test_the_pool_grows_with_the_trial_length_only_past_max_objects():
    scenario = Scenario()
    assert object_pool_size(scenario.task) == 80        # 300 s: 8 in play
    scenario.task.seconds_per_trial = 86400.0
    assert object_pool_size(scenario.task) == 2 + 1 + 1440
