"""Hand-eye timing from trial event logs, for comparison with human data.

Johansson, Westling, Bäckström and Flanagan (2001, "Eye-hand coordination
in object manipulation", J. Neurosci. 21(17):6917-6932) found that gaze
leads the hand to the grasp site and exits it when the kinematic event
there (the grasp) is complete. For every reach of a trial this module
measures the same two times:

- **arrival**: when gaze first arrives on the reach target (within the
  reach, from moveToObject's start to the end of the graspObject that
  follows it), minus the time the hand arrives (moveToObject's end);
  negative means gaze leads the hand;
- **departure**: when gaze last leaves the target within that window,
  minus the end of the grasp (graspObject's end); NaN when no grasp
  followed the reach.

Gaze is "on" the target during a fixation whose point lies within
``radius`` of the target's true position in the table plane, from the
moment the gaze settles until the next fixation command; consecutive
fixations on the target are one visit. The true position is the object's
spawn position, or where it was last let go on the table. Targets, spawns
and releases name objects by entity id (``trial_log.ID_LEGEND``). Pure
Python and numpy: no Drake.
"""

import gzip
import json
from pathlib import Path

import numpy as np

DEFAULT_RADIUS = 0.03
"""Gaze within this distance (m) of an object's centre in the table plane
is on it: the object's radius (2 cm) plus 1 cm. Our choice; the human
study used landmark zones around each contact site."""

HUMAN_REFERENCE = (
    "Johansson RS, Westling G, Bäckström A, Flanagan JR (2001) Eye-hand "
    "coordination in object manipulation. J Neurosci 21(17):6917-6932, "
    "http://www.jneurosci.org/cgi/content/full/21/17/6917")
HUMAN_FINDINGS = (
    "Human data (Johansson et al. 2001, abstract): gaze and hand are linked "
    "at landmarks \"with gaze leading\"; \"the instant that gaze exited a "
    "given landmark coincided with a kinematic event at that landmark\". "
    "We found no numerical distributions we could cite, so only ours are "
    "drawn.")


def read_trial_events(path) -> list[dict]:
    """The events of one trial log, in time order. Reads every form a log
    takes here: the runner's ``<spec_id>.json.gz`` (a JSON object with
    "events") and ``simulate.py``'s ``trial_log.jsonl`` (JSON lines: a
    header line, the events, a summary line), gzipped or not. The one place
    that knows the log format."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as stream:
        text = stream.read()
    try:
        data = json.loads(text)
    except json.JSONDecodeError:   # JSON lines
        data = [json.loads(line) for line in text.splitlines()
                if line.strip()]
    if isinstance(data, dict):   # an object of events, or one line
        data = data.get("events", [data])
    return [e for e in data if e.get("event") not in
            (None, *LOG_FRAME_KINDS)]


LOG_FRAME_KINDS = ("header", "summary")
"""Lines of a JSON-lines log that are not events of the trial."""


def fixation_intervals(events, end_time=None) -> list[tuple]:
    """(settled, left, point xy) of every fixation: from the gaze settling
    on its point until the next fixation command (or ``end_time``, default
    the last event's time)."""
    starts = [e for e in events if e["event"] == "fixation_start"]
    last = end_time if end_time is not None else max(
        (e["time"] for e in events), default=0.0)
    out = []
    for this, following in zip(starts, starts[1:] + [None]):
        left = following["time"] if following is not None else last
        settled = min(this["settle_time"], left)
        out.append((settled, left, np.asarray(this["point"][:2], float)))
    return out


def gaze_visits(fixations, xy, radius=DEFAULT_RADIUS) -> list[tuple]:
    """(arrival, departure) of each visit of the gaze to ``xy``: runs of
    consecutive fixations within ``radius`` of it."""
    visits, current = [], None
    for settled, left, point in fixations:
        if np.linalg.norm(point - xy) <= radius:
            current = (current[0] if current else settled, left)
        elif current:
            visits.append(current)
            current = None
    if current:
        visits.append(current)
    return visits


def _object_positions(events):
    """entity id -> [(time, xy)]: where each object was put on the
    table."""
    places = {}
    for e in events:
        if e["event"] == "spawn":
            places.setdefault(e["entity"], []).append(
                (e["time"], np.asarray(e["position"][:2], float)))
        elif e["event"] == "release" and e.get("outcome") == "on_table":
            places.setdefault(e["entity"], []).append(
                (e["time"], np.asarray(e["palm"][:2], float)))
    return places


def _position_at(places, entity, time):
    known = [xy for t, xy in places.get(entity, []) if t <= time]
    return known[-1] if known else None


def _options(events, arm):
    """(start event, end event or None) of each option of ``arm``."""
    out, open_start = [], None
    for e in events:
        if e.get("arm") != arm:
            continue
        if e["event"] == "option_start":
            if open_start is not None:
                out.append((open_start, None))
            open_start = e
        elif e["event"] == "option_end" and open_start is not None:
            out.append((open_start, e))
            open_start = None
    if open_start is not None:
        out.append((open_start, None))
    return out


def reach_timings(events, radius=DEFAULT_RADIUS, end_time=None
                  ) -> list[dict]:
    """One record per finished reach (moveToObject to an object) of a
    trial: arm, target, times of the reach's start, the hand's arrival and
    the grasp's end (NaN if no graspObject on the same target followed),
    whether the grasp held, and ``arrival`` and ``departure`` as in the
    module docstring (NaN when gaze never visited the target in the
    window), plus ``gaze_on_at_hand_arrival``."""
    fixations = fixation_intervals(events, end_time)
    places = _object_positions(events)
    visits_of = {}
    """(target, its position) -> the gaze's visits there: re-reaches of
    one target share them."""
    out = []
    for arm in sorted({e["arm"] for e in events
                       if e["event"] == "option_start"}):
        options = _options(events, arm)
        for i, (start, end) in enumerate(options):
            if start["option"] != "moveToObject" or end is None:
                continue
            xy = _position_at(places, start["target"], start["time"])
            if xy is None:
                continue
            grasp_end, held = np.nan, False
            if i + 1 < len(options):
                g_start, g_end = options[i + 1]
                if (g_start["option"] == "graspObject" and g_end is not None
                        and g_start["target"] == start["target"]):
                    grasp_end, held = g_end["time"], bool(g_end["success"])
            hand = end["time"]
            window_end = grasp_end if np.isfinite(grasp_end) else hand
            key = (start["target"], xy.tobytes())
            if key not in visits_of:
                visits_of[key] = gaze_visits(fixations, xy, radius)
            visits = [v for v in visits_of[key]
                      if v[1] >= start["time"] and v[0] <= window_end]
            out.append({
                "arm": arm, "target": start["target"],
                "reach_start": start["time"], "hand_arrival": hand,
                "grasp_end": grasp_end, "grasp_held": held,
                "arrival": visits[0][0] - hand if visits else np.nan,
                "departure": (visits[-1][1] - grasp_end if visits
                              else np.nan),
                "gaze_on_at_hand_arrival": any(a <= hand <= d
                                               for a, d in visits)})
    return sorted(out, key=lambda r: r["reach_start"])


def timing_summary(reaches) -> dict:
    """Counts, fractions and medians of a list of reach records."""
    arrival = np.array([r["arrival"] for r in reaches], float)
    departure = np.array([r["departure"] for r in reaches], float)
    seen = np.isfinite(arrival)
    grasped = np.isfinite([r["grasp_end"] for r in reaches])

    def median(x):
        x = x[np.isfinite(x)]
        return float(np.median(x)) if len(x) else float("nan")

    def fraction(mask, of):
        return float(np.sum(mask & of) / np.sum(of)) if np.sum(of) \
            else float("nan")

    return {"reaches": len(reaches),
            "fraction_gaze_visited": fraction(seen, np.ones_like(seen)),
            "fraction_gaze_led": fraction(arrival < 0, seen),
            "fraction_on_at_hand_arrival": fraction(
                np.array([r["gaze_on_at_hand_arrival"] for r in reaches],
                         bool), np.ones_like(seen)),
            "arrival_median": median(arrival),
            "departure_median": median(departure[grasped]),
            "fraction_left_after_grasp": fraction(
                departure > 0, grasped & np.isfinite(departure))}


def markdown_hand_eye(summaries: dict, radius=DEFAULT_RADIUS) -> str:
    """The table of ``{label: timing_summary}`` and the human reference."""
    def cell(value, scale=1.0, digits=2):
        return "n/a" if not np.isfinite(value) else \
            f"{value * scale:.{digits}f}"
    head = ["condition", "reaches", "gaze visited target", "gaze led hand",
            "gaze on target at hand arrival",
            "arrival - hand arrival, median (s)",
            "departure - grasp end, median (s)", "left after grasp end"]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" for _ in head) + "|"]
    for label, s in summaries.items():
        lines.append("| " + " | ".join([
            label, str(s["reaches"]),
            cell(s["fraction_gaze_visited"]), cell(s["fraction_gaze_led"]),
            cell(s["fraction_on_at_hand_arrival"]),
            cell(s["arrival_median"]), cell(s["departure_median"]),
            cell(s["fraction_left_after_grasp"])]) + " |")
    return "\n".join([
        "Fractions are of all reaches (visited, on at hand arrival), of the "
        "reaches gaze visited (led), and of those followed by a grasp (left "
        f"after grasp end). Gaze is on a target within {radius * 100:g} cm "
        "of it in the table plane.", "", *lines, "", HUMAN_FINDINGS,
        f"Source: {HUMAN_REFERENCE}."])


def hand_eye_figure(reaches_by_label: dict, title: str, bin_width=0.25):
    """Histograms, one row per condition: gaze arrival relative to the
    hand's arrival, and gaze departure relative to the grasp's end.
    Returns the figure."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    labels = list(reaches_by_label)
    values = {label: (np.array([r["arrival"] for r in reaches], float),
                      np.array([r["departure"] for r in reaches], float))
              for label, reaches in reaches_by_label.items()}
    finite = np.concatenate([v[np.isfinite(v)] for pair in values.values()
                             for v in pair] + [np.zeros(1)])
    low = np.floor(max(finite.min(), -10.0) / bin_width) * bin_width
    high = np.ceil(min(finite.max(), 10.0) / bin_width) * bin_width
    bins = np.arange(low, high + bin_width, bin_width)
    fig, axes = plt.subplots(len(labels), 2, squeeze=False, sharex="col",
                             figsize=(9.0, 1.3 + 1.5 * len(labels)),
                             layout="constrained")
    for row, label in enumerate(labels):
        for col, x in enumerate(values[label]):
            ax = axes[row][col]
            shown = np.clip(x[np.isfinite(x)], low, high)
            ax.hist(shown, bins=bins, color="C0" if col == 0 else "C1")
            ax.axvline(0.0, color="black", linewidth=0.8)
            ax.set_title(f"{label}: {len(shown)} of {len(x)} reaches",
                         fontsize=8)
            if row == len(labels) - 1:
                ax.set_xlabel("gaze arrival - hand arrival (s)" if col == 0
                              else "gaze departure - grasp end (s)")
    fig.suptitle(f"{title}\nnegative: gaze first (values beyond ±10 s in "
                 "the end bins). Humans: gaze leads the hand and leaves "
                 "when the grasp is done\n(Johansson et al. 2001; "
                 "no numerical human distribution drawn)", fontsize=8)
    return fig


def plot_hand_eye(reaches_by_label: dict, path: Path, title: str):
    """Writes ``hand_eye_figure(...)`` to ``path`` (PNG)."""
    import matplotlib.pyplot as plt
    fig = hand_eye_figure(reaches_by_label, title)
    fig.savefig(path, dpi=150)
    plt.close(fig)
