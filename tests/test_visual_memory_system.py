"""VisualMemorySystem as a device under test: fixations, grasps, releases
and the unseen-diffusion, driven through its input ports."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from gazedrake.event_clock import EventClock
from gazedrake.immutable import frozen_array
from gazedrake.messages import ArmStatus, MissedReach
from gazedrake.perception.estimation.triangulator_system import EntityEstimate, ObservationSet
from gazedrake.perception.memory.particle_filter import in_region
from gazedrake.perception.memory.visual_memory_system import VisualMemorySystem
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.scenario import PerceptionConfig
from gazedrake.task_model import ArmPosition, HandStatus

EYE = np.array([0.063, -0.034, 0.341])
OBJECT, CONTAINER = 5, 0


def FakeArm(hand_status=HandStatus.EMPTY,
            arm_position=ArmPosition.ON_TABLE, held_id=-1):
    """An arm controller's status message, as the memory reads it."""
    return ArmStatus(hand_status=hand_status, arm_position=arm_position,
                     held_id=held_id)


def _observations(fixation_id, time, xy, entity=OBJECT):
    return ObservationSet(
        fixation_id, time, frozen_array([*xy, 0.02]), frozen_array(EYE),
        (EntityEstimate(entity, frozen_array(xy), 0.02),))


class MemoryHarness:
    def __init__(self):
        perception = PerceptionConfig(n_particles=300, diffusion_std=0.01, unseen_interval=3.0)
        self.memory = VisualMemorySystem(
            perception=perception, seed=0, model=ObservationModel.synthetic(EYE),
            kinds={OBJECT: "object", CONTAINER: "container"})
        self.context = self.memory.CreateDefaultContext()
        self.set_arm("right", FakeArm(), [0.2, -0.1, 0.1])
        self.set_arm("left", FakeArm(), [0.2, 0.1, 0.1])
        self.observe(_observations(0, 0.0, [0.25, -0.1]))
        self.clock = EventClock(Simulator(self.memory, self.context))

    def set_arm(self, side, status, palm):
        self.memory.GetInputPort(f"{side}_arm_status").FixValue(
            self.context, status)
        self.memory.GetInputPort(f"{side}_palm_position").FixValue(
            self.context, np.asarray(palm, float))

    def observe(self, observations):
        self.memory.GetInputPort("observations").FixValue(self.context,
                                                          observations)

    def step_to(self, time):
        self.clock.AdvanceTo(time)
        return self.memory.GetOutputPort("beliefs").Eval(self.context)


def test_memory_starts_empty_and_learns_from_a_fixation():
    harness = MemoryHarness()
    assert harness.step_to(0.05).entities == ()
    harness.observe(_observations(1, 0.05, [0.25, -0.1]))
    beliefs = harness.step_to(0.1)
    assert beliefs.fixation_id == 1
    belief = beliefs.get(OBJECT)
    assert np.linalg.norm(belief.mean - [0.25, -0.1]) < 0.005


def test_repeated_foveal_fixations_shrink_the_belief():
    harness = MemoryHarness()
    rng = np.random.default_rng(0)
    truth = np.array([0.25, -0.1])
    for k in range(1, 9):
        harness.observe(_observations(k, 0.1 * k,
                                      truth + rng.normal(0, 0.003, 2)))
        beliefs = harness.step_to(0.1 * k + 0.05)
    belief = beliefs.get(OBJECT)
    assert np.sqrt(np.max(np.linalg.eigvalsh(belief.covariance))) < 0.003
    assert np.linalg.norm(belief.mean - truth) < 0.003


def test_unseen_for_three_seconds_diffuses():
    harness = MemoryHarness()
    harness.observe(_observations(1, 0.0, [0.25, -0.1]))
    before = harness.step_to(2.9).get(OBJECT)
    after = harness.step_to(3.1).get(OBJECT)
    growth = np.trace(after.covariance) - np.trace(before.covariance)
    assert growth == pytest.approx(2 * 0.01**2, rel=0.25)


def _grasp_the_seen_object(harness, palm):
    """The object seen at (0.25, -0.1) at time 0, then held by the right
    hand at ``palm``; the beliefs at 0.1 s."""
    harness.observe(_observations(1, 0.0, [0.25, -0.1]))
    harness.step_to(0.05)
    harness.set_arm("right", FakeArm(HandStatus.GRASPING,
                                     ArmPosition.ON_OBJECT, OBJECT), palm)
    return harness.step_to(0.1)


def _release_over_the_container(harness, palm):
    """The right hand lets go at ``palm`` believing it is over its
    container; the beliefs at 0.2 s."""
    harness.set_arm("right", FakeArm(HandStatus.EMPTY,
                                     ArmPosition.ON_CONTAINER), palm)
    return harness.step_to(0.2)


def test_grasp_pins_to_the_palm_and_placement_forgets():
    harness = MemoryHarness()
    palm = [0.251, -0.099, 0.05]
    held = _grasp_the_seen_object(harness, palm).get(OBJECT)
    assert held.held
    np.testing.assert_allclose(held.mean, palm[:2])
    beliefs = _release_over_the_container(harness, palm)
    assert beliefs.get(OBJECT) is None and beliefs.placements == 1


def test_an_object_believed_placed_but_still_on_the_table_comes_back():
    """A release beside the container leaves the object on the table: the
    next sighting of it puts it back into memory."""
    harness = MemoryHarness()
    palm = [0.25, -0.18, 0.08]
    _grasp_the_seen_object(harness, palm)
    assert _release_over_the_container(harness, palm).get(OBJECT) is None
    harness.observe(_observations(2, 0.2, [0.25, -0.18]))
    back = harness.step_to(0.3).get(OBJECT)
    assert back is not None
    assert np.linalg.norm(back.mean - [0.25, -0.18]) < 0.005


def test_a_placed_objects_reused_slot_is_remembered_afresh():
    """Placed objects leave the scene and their pool slot is reused: the
    id seen again is a new object, born where it is seen."""
    harness = MemoryHarness()
    palm = [0.251, -0.099, 0.05]
    _grasp_the_seen_object(harness, palm)
    _release_over_the_container(harness, palm)
    harness.observe(_observations(2, 0.2, [0.27, 0.1]))
    beliefs = harness.step_to(0.3)
    reborn = beliefs.get(OBJECT)
    assert reborn is not None and not reborn.held
    np.testing.assert_allclose(reborn.mean, [0.27, 0.1], atol=0.01)
    assert beliefs.placements == 1


def test_release_on_the_table_leaves_it_where_the_palm_was():
    harness = MemoryHarness()
    harness.observe(_observations(1, 0.0, [0.25, -0.1]))
    harness.step_to(0.05)
    harness.set_arm("left", FakeArm(HandStatus.GRASPING,
                                    ArmPosition.ON_OBJECT, OBJECT),
                    [0.25, -0.1, 0.05])
    harness.step_to(0.1)
    drop = [0.22, -0.05, 0.08]
    harness.set_arm("left", FakeArm(HandStatus.EMPTY, ArmPosition.ON_TABLE),
                    drop)
    belief = harness.step_to(0.2).get(OBJECT)
    assert not belief.held
    np.testing.assert_allclose(belief.mean, drop[:2])


def test_same_inputs_give_the_same_beliefs():
    runs = []
    for _ in range(2):
        harness = MemoryHarness()
        harness.observe(_observations(1, 0.0, [0.25, -0.1]))
        runs.append(harness.step_to(3.5).get(OBJECT).particles.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_missed_reach_is_evidence_the_memory_uses_once():
    """The right arm's move ended where the belief put the object and felt nothing there: the
    memory drops the belief's mass within the grasp sensitivity of that point, and the same
    miss, read again, changes nothing."""
    harness = MemoryHarness()
    harness.observe(_observations(1, 0.0, [0.25, -0.1]))
    before = harness.step_to(0.05).get(OBJECT)
    reach = frozen_array(before.mean + [0.004, 0.0])
    miss = MissedReach(count=1, target_id=OBJECT, centre=reach, half_width=0.01)
    harness.set_arm("right", ArmStatus(last_miss=miss), [0.25, -0.1, 0.1])
    after = harness.step_to(0.1).get(OBJECT)
    assert before.weights[in_region(before.particles, reach, 0.01, False)].sum() > 0.5
    assert after.weights[in_region(after.particles, reach, 0.01, False)].sum() == 0.0
    assert np.linalg.norm(after.mean - reach) > np.linalg.norm(before.mean - reach) + 0.005
    harness.observe(_observations(2, 0.1, [0.25, -0.1]))
    harness.step_to(0.15)
    again = harness.step_to(0.2).get(OBJECT)
    assert again.weights[in_region(again.particles, reach, 0.01, False)].sum() > 0.0
