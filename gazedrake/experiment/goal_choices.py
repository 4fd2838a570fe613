"""How often goals chosen by value differ from the nearest object, read
from trial event logs, and how the grasps after each kind of choice end.

Under ``policy.goal_choice: value`` every moveToObject's log names the goal
the nearest-object rule would have taken (``nearest_goal``) beside the one
chosen (``target``). A move is *followed by a grasp* when that arm's next
option is graspObject; its outcome is that grasp's success. The share of
moves changed by value and the success of the grasps after changed and
unchanged moves say what the choice does, move by move, beside the
objects-placed tests of the study's summary.

Reads the logs only; runs no trial.
"""

from pathlib import Path

from gazedrake.experiment.hand_eye import logged_trials
from gazedrake.experiment.specs import goal_level_parts


def trial_goal_choices(events) -> dict:
    """Counts over one trial's moveToObject options that name a
    ``nearest_goal``: ``moves``, ``changed`` (target not the nearest), and
    for changed and unchanged moves, how many were followed by a grasp and
    how many of those grasps held an object."""
    counts = dict.fromkeys(("moves", "changed", "changed_grasps", "changed_held",
                            "same_grasps", "same_held"), 0)
    pending = {}   # arm -> whether its last moveToObject was changed by value
    for event in events:
        arm = event.get("arm")
        if event["event"] == "option_start":
            if event["option"] == "moveToObject" and "nearest_goal" in event:
                changed = event["target"] != event["nearest_goal"]
                counts["moves"] += 1
                counts["changed"] += changed
                pending[arm] = changed
            elif event["option"] == "graspObject" and arm in pending:
                counts["changed_grasps" if pending[arm] else "same_grasps"] += 1
            else:
                pending.pop(arm, None)
        elif event["event"] == "grasp" and arm in pending:
            if event.get("success", False):
                counts["changed_held" if pending[arm] else "same_held"] += 1
            pending.pop(arm)
    return counts


def goal_choices_by_condition(rows, log_dir: Path) -> dict:
    """``{"level, condition, S cm": summed trial_goal_choices}`` over the
    good rows of value-goal conditions whose log is in ``log_dir``."""
    by_label = {}
    value_rows = [r for r in rows if goal_level_parts(r["level"])[0] == "value"]
    for _, events, label in logged_trials(value_rows, log_dir):
        counts = trial_goal_choices(events)
        total = by_label.setdefault(label, dict.fromkeys(counts, 0))
        for key, value in counts.items():
            total[key] += value
    return by_label


def _share(part: int, whole: int) -> str:
    return f"{part}/{whole} ({100 * part / whole:.0f}%)" if whole else "0/0"


def markdown_goal_choices(by_label: dict) -> str:
    """Per value-goal condition: moves changed by value, and the grasps
    held after changed and after unchanged moves."""
    head = ["condition", "moveToObject changed by value", "grasps held after a changed move",
            "grasps held after an unchanged move"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for label, c in by_label.items():
        lines.append("| " + " | ".join([
            label, _share(c["changed"], c["moves"]), _share(c["changed_held"], c["changed_grasps"]),
            _share(c["same_held"], c["same_grasps"])]) + " |")
    return "\n".join([
        "## How often value changes the goal", "",
        "Each moveToObject under value goals against the goal the nearest-object "
        "rule would have taken at the same moment (the log's `nearest_goal`); a "
        "grasp counts after a move when it is that arm's next option "
        "(`experiment/goal_choices.py`).", "", *lines])
