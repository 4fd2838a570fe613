"""Stalled arms, read from trial event logs: the signatures of the faults
the studies found (docs/results.md, "Stalls found by the studies, and their
fixes", and "Known defects"), in which a look expected to show an entity
brings no sighting and the same look is chosen again, or a confidently
wrong belief sends an arm to the same wrong place again and again.

- **Container loop**: an arm starts moveToContainer ``LOOP_LENGTH`` or
  more times in a row (its hand over a container it cannot see, so it
  never releases).
- **Held and idle**: an arm holding an object starts no option for
  ``IDLE_SECONDS`` or more (it waits for a container it never finds).
- **Reach loop**: an arm's moves to one target (moveToObject or
  moveToContainer) fail ``REACH_LOOP_LENGTH`` or more times in a row.

Reads the logs only; runs no trial.
"""

from pathlib import Path

from gazedrake.experiment.hand_eye import logged_trials

LOOP_LENGTH = 3
"""moveToContainer options in a row that make a container loop: one retry
is the Q-MDP choice working as meant; two retries means the look that
should have settled the release did not."""

REACH_LOOP_LENGTH = 10
"""Failed moves to one target in a row that make a reach loop: a move
fails when the belief is off by more than the grasp sensitivity, and a
look between two tries usually mends it; ten failures in a row (about
30 s of reaching) mean the memory holds on to a wrong place."""

_REACHES = ("moveToObject", "moveToContainer")
"""The options that reach for a target entity."""

IDLE_SECONDS = 60.0
"""Seconds an arm holding an object starts no option before it counts as
idle: an option lasts 1-3 s (Table II), so a minute is twenty of them."""


def arm_stalls(events, duration: float) -> dict:
    """The longest moveToContainer run, the longest time an arm held an
    object without starting an option, and the longest run of failed moves
    to one target, over both arms of one trial."""
    longest_run, longest_idle = 0, 0.0
    longest_reach_loop = max((reach_loop(events, arm) for arm in {e.get("arm") for e in events}), default=0)
    for arm in {e["arm"] for e in events if e["event"] == "option_start"}:
        run, holding, last = 0, False, 0.0
        for event in (e for e in events if e.get("arm") == arm):
            if event["event"] == "option_start":
                if holding:
                    longest_idle = max(longest_idle, event["time"] - last)
                last = event["time"]
                run = run + 1 if event["option"] == "moveToContainer" else 0
                longest_run = max(longest_run, run)
            elif event["event"] == "grasp":
                holding = holding or bool(event.get("success", True))
            elif event["event"] == "release":
                holding = False
        if holding:
            longest_idle = max(longest_idle, duration - last)
    return {"longest_container_run": longest_run, "longest_held_idle": longest_idle,
            "longest_reach_loop": longest_reach_loop}


def reach_loop(events, arm: str) -> int:
    """The longest run of ``arm``'s failed moves to one target, consecutive
    among its ended options (any other ending breaks the run)."""
    longest, run, target = 0, 0, None
    for event in events:
        if event["event"] != "option_end" or event.get("arm") != arm:
            continue
        failed_reach = event["option"] in _REACHES and not event["success"]
        run = run + 1 if failed_reach and event["target"] == target else int(failed_reach)
        target = event["target"] if failed_reach else None
        longest = max(longest, run)
    return longest


def container_loop_looks(events) -> dict:
    """What the gaze did during one trial's container loops: the loops
    (``LOOP_LENGTH`` or more moveToContainer to one container in a row,
    each lasting until the arm's next other option), their seconds, the
    looks commanded then, those at the looping container, the images of
    those looks that held its blob, and the estimates of it the
    triangulator made from them. A blob seen and no estimate made is one
    the triangulator dropped (cut by the image border)."""
    windows = []
    for arm in sorted({e["arm"] for e in events if e["event"] == "option_start"}):
        starts = [e for e in events if e["event"] == "option_start" and e["arm"] == arm]
        run = []
        for start in [*starts, None]:
            if start is not None and start["option"] == "moveToContainer" and (
                    not run or start["target"] == run[0]["target"]):
                run.append(start)
                continue
            if len(run) >= LOOP_LENGTH:
                end = start["time"] if start is not None else events[-1]["time"]
                windows.append((run[0]["time"], end, run[0]["target"]))
            run = [start] if start is not None and start["option"] == "moveToContainer" else []
    looks = _looks(events)
    counts = {"loops": len(windows), "seconds": sum(end - begin for begin, end, _ in windows),
              "looks": 0, "at_container": 0, "blob_seen": 0, "estimates": 0}
    for begin, end, container in windows:
        during = [look for look in looks if begin <= look["time"] < end]
        at = [look for look in during if look["entity"] == container]
        counts["looks"] += len(during)
        counts["at_container"] += len(at)
        counts["blob_seen"] += sum(container in look["seen"] for look in at)
        counts["estimates"] += sum(str(container) in look["estimates"] for look in at)
    return counts


def _looks(events) -> list[dict]:
    """Each commanded look: when it was commanded, the entity it was for
    (-1: a search), the entities its image held and the estimates made."""
    looks, by_fixation, pending = [], {}, None
    for event in events:
        if event["event"] == "decision":
            pending = {"time": event["time"], "entity": event["entity"], "seen": [], "estimates": {}}
        elif event["event"] == "fixation_start" and pending is not None:
            by_fixation[event["fixation"]], pending = pending, None
            looks.append(by_fixation[event["fixation"]])
        elif event["event"] == "fixation" and event["fixation"] in by_fixation:
            by_fixation[event["fixation"]]["seen"] = event["seen"]
        elif event["event"] == "observation" and event["fixation"] in by_fixation:
            by_fixation[event["fixation"]]["estimates"] = event["estimates"]
    return looks


def stalls_by_condition(rows, log_dir: Path) -> dict:
    """``{"level, condition, S cm": [arm_stalls of each logged trial]}``
    over the good rows whose log is in ``log_dir``."""
    by_label = {}
    for row, events, label in logged_trials(rows, log_dir):
        by_label.setdefault(label, []).append(arm_stalls(events, row["duration"]))
    return by_label


def markdown_stalls(by_label: dict) -> str:
    """Per condition: logged trials, those with a container loop, those
    with an arm held and idle, those with a reach loop, and the longest of
    each."""
    head = ["condition", "trials", f"with a container loop ({LOOP_LENGTH}+ moveToContainer in a row)",
            "longest run", f"with an arm holding an object idle {IDLE_SECONDS:g} s+", "longest idle (s)",
            f"with a reach loop ({REACH_LOOP_LENGTH}+ failed moves to one target in a row)", "longest loop"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for label, trials in by_label.items():
        runs = [t["longest_container_run"] for t in trials]
        idles = [t["longest_held_idle"] for t in trials]
        loops = [t["longest_reach_loop"] for t in trials]
        lines.append("| " + " | ".join([
            label, str(len(trials)), str(sum(r >= LOOP_LENGTH for r in runs)), str(max(runs)),
            str(sum(i >= IDLE_SECONDS for i in idles)), f"{max(idles):.0f}",
            str(sum(n >= REACH_LOOP_LENGTH for n in loops)), str(max(loops))]) + " |")
    return "\n".join([
        "Stalled arms (the signatures of the stalls found by the studies, README; from the trial logs, "
        "`experiment/stalls.py`):", "",
        *lines])
