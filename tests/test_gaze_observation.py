"""The environment's entity slots (``decision.gaze_observation``): an object
keeps its slot while it stays a candidate, and a freed slot goes to the
next newcomer, so that an action names the same object from decision to
decision."""

from gazedrake.decision.gaze_observation import EntitySlots, SpaceLayout


def test_an_object_keeps_its_slot_and_a_freed_slot_goes_to_the_next_newcomer():
    slots = EntitySlots(SpaceLayout(object_slots=3, search_points=2, duration=30.0))
    assert slots.update([0, 1, 2, 5]) == {0: 0, 1: 1, 2: 2, 5: 3}
    assert slots.update([0, 5, 7]) == {0: 0, 5: 3, 7: 2}   # 2 left: 7 takes its slot, 5 stays
    assert slots.update([1, 5, 7, 9]) == {1: 1, 7: 2, 5: 3, 9: 4}
    assert slots.left_out == 0


def test_an_object_that_finds_every_slot_taken_is_left_out_until_one_frees():
    slots = EntitySlots(SpaceLayout(object_slots=2, search_points=1, duration=30.0))
    assert slots.update([2, 3, 4]) == {2: 2, 3: 3}
    assert slots.left_out == 1
    assert slots.update([3, 4]) == {3: 3, 4: 2}
    assert slots.left_out == 0


def test_the_mask_allows_the_filled_slots_and_every_search_point():
    layout = SpaceLayout(object_slots=3, search_points=2, duration=30.0)
    assert layout.action_mask({0: 0, 5: 3}).tolist() == [1, 0, 0, 1, 0, 1, 1]
