"""Stalled arms, read from trial event logs: the signatures of the two
faults the studies found (README, "Stalls found by the studies, and
their fixes"), in which a look expected to show an entity brings no
sighting and the same look is chosen again; kept to show that no trial
stalls so.

- **Container loop**: an arm starts moveToContainer ``LOOP_LENGTH`` or
  more times in a row (its hand over a container it cannot see, so it
  never releases).
- **Held and idle**: an arm holding an object starts no option for
  ``IDLE_SECONDS`` or more (it waits for a container it never finds).

Reads the logs only; runs no trial.
"""

from pathlib import Path

from gazedrake.experiment.hand_eye import logged_trials

LOOP_LENGTH = 3
"""moveToContainer options in a row that make a container loop: one retry
is the Q-MDP choice working as meant; two retries means the look that
should have settled the release did not."""

IDLE_SECONDS = 60.0
"""Seconds an arm holding an object starts no option before it counts as
idle: an option lasts 1-3 s (Table II), so a minute is twenty of them."""


def arm_stalls(events, duration: float) -> dict:
    """The longest moveToContainer run and the longest time an arm held an
    object without starting an option, over both arms of one trial."""
    longest_run, longest_idle = 0, 0.0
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
    return {"longest_container_run": longest_run, "longest_held_idle": longest_idle}


def stalls_by_condition(rows, log_dir: Path) -> dict:
    """``{"level, condition, S cm": [arm_stalls of each logged trial]}``
    over the good rows whose log is in ``log_dir``."""
    by_label = {}
    for row, events, label in logged_trials(rows, log_dir):
        by_label.setdefault(label, []).append(arm_stalls(events, row["duration"]))
    return by_label


def markdown_stalls(by_label: dict) -> str:
    """Per condition: logged trials, those with a container loop, those
    with an arm held and idle, and the longest of each."""
    head = ["condition", "trials", f"with a container loop ({LOOP_LENGTH}+ moveToContainer in a row)",
            "longest run", f"with an arm holding an object idle {IDLE_SECONDS:g} s+", "longest idle (s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for label, trials in by_label.items():
        runs = [t["longest_container_run"] for t in trials]
        idles = [t["longest_held_idle"] for t in trials]
        lines.append("| " + " | ".join([
            label, str(len(trials)), str(sum(r >= LOOP_LENGTH for r in runs)), str(max(runs)),
            str(sum(i >= IDLE_SECONDS for i in idles)), f"{max(idles):.0f}"]) + " |")
    return "\n".join([
        "Stalled arms (the signatures of the stalls found by the studies, README; from the trial logs, "
        "`experiment/stalls.py`):", "",
        *lines])
