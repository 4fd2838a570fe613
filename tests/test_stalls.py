"""The stalled-arm signatures read from trial logs (experiment/stalls.py)."""

from gazedrake.experiment.stalls import (
    IDLE_SECONDS,
    LOOP_LENGTH,
    REACH_LOOP_LENGTH,
    arm_stalls,
    container_loop_looks,
    markdown_stalls,
    reach_loop,
)


def _start(time, arm, option):
    return {"time": time, "event": "option_start", "arm": arm, "option": option}


def test_a_trial_that_places_its_objects_has_no_stall():
    events = [_start(0.0, "right", "moveToObject"), _start(2.0, "right", "graspObject"),
              {"time": 4.0, "event": "grasp", "arm": "right", "success": True},
              _start(4.0, "right", "moveToContainer"), _start(7.0, "right", "moveToContainer"),
              _start(10.0, "right", "releaseObject"), {"time": 11.0, "event": "release", "arm": "right"},
              _start(11.0, "right", "moveToTable")]
    assert arm_stalls(events, duration=300.0) == {"longest_container_run": 2, "longest_held_idle": 3.0,
                                                  "longest_reach_loop": 0}


def test_a_container_loop_and_an_arm_held_idle_are_found_on_either_arm():
    loop = [_start(3.0 * k, "left", "moveToContainer") for k in range(LOOP_LENGTH + 1)]
    held = [{"time": 5.0, "event": "grasp", "arm": "right", "success": True}, _start(5.0, "right", "moveToTable")]
    stalls = arm_stalls(loop + held, duration=300.0)
    assert stalls["longest_container_run"] == LOOP_LENGTH + 1
    assert stalls["longest_held_idle"] == 295.0 >= IDLE_SECONDS


def test_a_failed_grasp_holds_nothing():
    events = [{"time": 5.0, "event": "grasp", "arm": "right", "success": False}, _start(5.0, "right", "moveToTable")]
    assert arm_stalls(events, duration=300.0)["longest_held_idle"] == 0.0


def _end(arm, option, target, success):
    return {"time": 0.0, "event": "option_end", "arm": arm, "option": option, "target": target, "success": success}


def test_a_reach_loop_is_the_longest_run_of_failed_moves_to_one_target():
    right = [_end("right", "moveToObject", 7, False)] * 3 + [_end("right", "moveToObject", 8, False)] * 2
    right += [_end("right", "moveToObject", 8, True), _end("right", "moveToObject", 8, False)]
    left = [_end("left", "moveToContainer", 1, False)] * 4 + [_end("left", "graspObject", 1, False)]
    left += [_end("left", "moveToContainer", 1, False)] * 2
    events = [e for pair in zip(right, left) for e in pair]   # the arms interleave
    assert reach_loop(events, "right") == 3 and reach_loop(events, "left") == 4
    assert arm_stalls(events, duration=300.0)["longest_reach_loop"] == 4


def test_the_table_counts_the_trials_of_each_condition():
    table = markdown_stalls({"zero, reward, 1 cm": [
        {"longest_container_run": 4, "longest_held_idle": 0.0, "longest_reach_loop": REACH_LOOP_LENGTH + 5},
        {"longest_container_run": 1, "longest_held_idle": 70.0, "longest_reach_loop": 2}]})
    assert f"| zero, reward, 1 cm | 2 | 1 | 4 | 1 | 70 | 1 | {REACH_LOOP_LENGTH + 5} |" in table


def _look(time, fixation, entity, seen, estimates):
    return [{"time": time, "event": "decision", "entity": entity},
            {"time": time, "event": "fixation_start", "fixation": fixation},
            {"time": time + 0.5, "event": "fixation", "fixation": fixation, "seen": seen},
            {"time": time + 0.5, "event": "observation", "fixation": fixation, "estimates": estimates}]


def test_the_looks_of_a_container_loop_count_its_container_blobs_and_the_estimates_made_of_them():
    loop = [{**_start(2.0 * k, "right", "moveToContainer"), "target": 0} for k in range(LOOP_LENGTH + 1)]
    short = [{**_start(2.0 * k, "left", "moveToContainer"), "target": 1} for k in range(LOOP_LENGTH - 1)]
    ended = [{**_start(2.0 * (LOOP_LENGTH + 1), "right", "releaseObject"), "target": 0}]
    looks = (_look(1.0, 1, 0, [0, 3], {}) + _look(3.0, 2, 0, [0], {"0": [0.24, -0.24]})
             + _look(4.5, 3, 1, [1], {"1": [0.24, 0.24]}) + _look(5.0, 4, 0, [], {})
             + _look(9.0, 5, 0, [0], {}))                      # after the loop ended
    events = sorted(loop + short + ended + looks, key=lambda e: e["time"])
    assert container_loop_looks(events) == {"loops": 1, "seconds": 2.0 * (LOOP_LENGTH + 1), "looks": 4,
                                            "at_container": 3, "blob_seen": 2, "estimates": 1}
    other_target = [{**e, "target": 1} if e["time"] == 4.0 else e for e in events]
    assert container_loop_looks(other_target)["loops"] == 0   # a run to another container breaks it
