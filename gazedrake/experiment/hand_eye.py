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

Gaze is "on" the target from what the eye saw: during a settled fixation
whose image held the target's blob within ``FOVEAL_RADIUS_PX`` of the
principal point (the detector's ``fixation`` record: entities seen and
their pixel centroids), for its dwell, from the moment the gaze settles
(the image is taken) until the next fixation command (which comes after
the decision time, if any; at zero decision time the dwell is zero and a
visit lasts only while consecutive fixations all foveate the target);
consecutive such fixations are one visit. A fixation aimed near the target
that did not foveate it (a search look at a spawn region, or a look at a
belief that was off) is not a visit. Targets and detections name objects
by entity id (``trial_log.ID_LEGEND``). Also reported: whether gaze was on
the target at the hand's arrival and at the grasp's end, and whether the
last image taken before each foveated it. Pure Python and numpy: no Drake.
"""

import gzip
import json
import zlib
from pathlib import Path

import numpy as np

from gazedrake.output_files import save_whole

FOVEAL_RADIUS_PX = 6.0
"""A blob whose centroid lies within this many pixels of the principal
point is foveated: 1 degree, the radius of the central fovea people fixate
with (about the central 2 degrees of the visual field), at the iCub
camera's 320x240 and 38.6 degrees vertical field of view (fy = 342.7 px,
so 6.0 px per degree at the image centre). Chosen for that reason, before
looking at results. There the centroid's noise is still below 1 px
(``triangulation.NoiseModel``: 0.3 px + 20 px x 6 / 199)."""

PRINCIPAL_POINT_PX = (159.0, 119.0)
"""(u, v) of the optical axis in the scenario's images
(``triangulation.intrinsics_from_camera_config`` of the default camera):
the centre the foveal radius is measured from."""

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
    data = _log_data(path, _log_text(path))
    if isinstance(data, dict):   # an object of events, or one line
        data = data.get("events", [data])
    if not isinstance(data, list) or not all(isinstance(e, dict) for e in data):
        raise DamagedLog(f"{path.name} holds no list of events")
    return [e for e in data if e.get("event") not in
            (None, *LOG_FRAME_KINDS)]


class DamagedLog(ValueError):
    """A trial log that cannot be read: empty, cut short, not JSON. The
    message names the file and what is wrong."""


def _log_text(path: Path) -> str:
    """The text of a log, gunzipped when it ends in .gz; ``DamagedLog``
    for an empty file, a gzip stream cut short or bytes that are not
    UTF-8."""
    if path.stat().st_size == 0:
        raise DamagedLog(f"{path.name} is empty")
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", encoding="utf-8") as stream:
            return stream.read()
    except (EOFError, OSError, zlib.error) as error:
        raise DamagedLog(f"{path.name} is not whole gzip (cut short?): {error}") from error
    except UnicodeDecodeError as error:
        raise DamagedLog(f"{path.name} is not UTF-8 text") from error


def _log_data(path: Path, text: str):
    """The JSON of a log: one object, or JSON lines; ``DamagedLog`` naming
    the first line that is not JSON."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:   # JSON lines
        pass
    data = []
    for number, line in enumerate(text.splitlines(), 1):
        try:
            data.extend([json.loads(line)] if line.strip() else [])
        except json.JSONDecodeError as error:
            raise DamagedLog(f"{path.name} is not JSON (line {number}: {error.msg})") from error
    return data


LOG_FRAME_KINDS = ("header", "summary")
"""Lines of a JSON-lines log that are not events of the trial."""


def logged_trials(rows, log_dir):
    """(row, its events, its label "level, condition, S cm") of each good
    row whose runner log ``<spec_id>.json.gz`` is in ``log_dir``, ordered
    by level, condition, sensitivity and seed: what the log analyses
    (``stalls``, ``goal_choices``) read."""
    for row in sorted(rows, key=lambda r: (r["level"], r["condition"], r["sensitivity"], r["seed"])):
        path = Path(log_dir) / f"{row['spec_id']}.json.gz"
        if row["status"] == "ok" and path.exists():
            label = ", ".join(p for p in (row["level"], row["condition"], f"{row['sensitivity'] * 100:g} cm") if p)
            try:
                events = read_trial_events(path)
            except DamagedLog:   # named and counted by the hand-eye summary (``studies.trial_reaches``)
                continue
            yield row, events, label


def fixations_seen(events, end_time=None) -> list[dict]:
    """Every fixation command in order, with ``settled`` (when its image
    was taken; None if the gaze never settled on it), ``left`` (the next
    fixation command, or ``end_time``, default the last event's time) and
    ``centroids`` (entity id -> (u, v) of its blob in the image). Raises
    ValueError on a log whose fixation records carry no centroids (made
    before the detector logged them: run the trial again)."""
    images = {}
    for e in events:
        if e["event"] == "fixation":
            if "centroids" not in e:
                raise ValueError(
                    "this trial log's fixation records have no pixel "
                    "centroids (made before the detector logged them): "
                    "run the trial again")
            images[e["fixation"]] = e
    starts = [e for e in events if e["event"] == "fixation_start"]
    last = end_time if end_time is not None else max(
        (e["time"] for e in events), default=0.0)
    out = []
    for this, following in zip(starts, starts[1:] + [None]):
        image = images.get(this.get("fixation"))
        out.append({
            "settled": None if image is None else image["time"],
            "left": following["time"] if following is not None else last,
            "centroids": {} if image is None else dict(zip(
                image["seen"], (tuple(c) for c in image["centroids"])))})
    return out


def foveates(fixation, entity, radius_px=FOVEAL_RADIUS_PX) -> bool:
    """Whether the fixation's image held ``entity`` within ``radius_px``
    of the principal point."""
    centroid = fixation["centroids"].get(entity)
    return centroid is not None and float(np.hypot(
        centroid[0] - PRINCIPAL_POINT_PX[0],
        centroid[1] - PRINCIPAL_POINT_PX[1])) <= radius_px


def gaze_visits(fixations, entity, radius_px=FOVEAL_RADIUS_PX
                ) -> list[tuple]:
    """(arrival, departure) of each visit of the gaze to ``entity``: runs
    of consecutive fixations that foveated it, from the first one's
    settling to the last one's end of dwell."""
    visits, current = [], None
    for fixation in fixations:
        if foveates(fixation, entity, radius_px):
            current = (current[0] if current else fixation["settled"],
                       fixation["left"])
        elif current:
            visits.append(current)
            current = None
    if current:
        visits.append(current)
    return visits


def last_image_foveated(fixations, entity, time,
                        radius_px=FOVEAL_RADIUS_PX) -> bool:
    """Whether the last image taken at or before ``time`` foveated
    ``entity`` (the gaze may have left since: what the eye last saw)."""
    taken = [f for f in fixations
             if f["settled"] is not None and f["settled"] <= time]
    return bool(taken) and foveates(taken[-1], entity, radius_px)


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


def _grasp_after(options, i, target):
    """(end time, held) of the graspObject on ``target`` that follows
    option ``i``, or (NaN, False)."""
    if i + 1 < len(options):
        start, end = options[i + 1]
        if (start["option"] == "graspObject" and end is not None
                and start["target"] == target):
            return end["time"], bool(end["success"])
    return np.nan, False


def reach_timings(events, radius_px=FOVEAL_RADIUS_PX, end_time=None
                  ) -> list[dict]:
    """One record per finished reach (moveToObject to an object) of a
    trial: arm, target, times of the reach's start, the hand's arrival and
    the grasp's end (NaN if no graspObject on the same target followed),
    whether the grasp held, ``arrival`` and ``departure`` as in the module
    docstring (NaN when gaze never visited the target in the window),
    ``dwell`` (the time gaze was on it in the window), whether gaze was on
    it at the hand's arrival and at the grasp's end, and whether the last
    image before each foveated it."""
    fixations = fixations_seen(events, end_time)
    visits_of = {}
    """target -> the gaze's visits to it: re-reaches share them."""
    out = []
    for arm in sorted({e["arm"] for e in events
                       if e["event"] == "option_start"}):
        options = _options(events, arm)
        for i, (start, end) in enumerate(options):
            if start["option"] != "moveToObject" or end is None \
                    or start["target"] < 0:
                continue
            target = start["target"]
            grasp_end, held = _grasp_after(options, i, target)
            hand = end["time"]
            grasped = bool(np.isfinite(grasp_end))
            window_end = grasp_end if grasped else hand
            if target not in visits_of:
                visits_of[target] = gaze_visits(fixations, target, radius_px)
            visits = [v for v in visits_of[target]
                      if v[1] >= start["time"] and v[0] <= window_end]
            out.append({
                "arm": arm, "target": target,
                "reach_start": start["time"], "hand_arrival": hand,
                "grasp_end": grasp_end, "grasp_held": held,
                "arrival": visits[0][0] - hand if visits else np.nan,
                "departure": (visits[-1][1] - grasp_end if visits
                              else np.nan),
                "dwell": sum(min(d, window_end) - max(a, start["time"])
                             for a, d in visits),
                "gaze_on_at_hand_arrival": any(a <= hand <= d
                                               for a, d in visits),
                "gaze_on_at_grasp_end": grasped and any(
                    a <= grasp_end <= d for a, d in visits),
                "last_image_at_hand_arrival": last_image_foveated(
                    fixations, target, hand, radius_px),
                "last_image_at_grasp_end": grasped and last_image_foveated(
                    fixations, target, grasp_end, radius_px)})
    return sorted(out, key=lambda r: r["reach_start"])


def timing_summary(reaches) -> dict:
    """Counts, fractions and medians of a list of reach records."""
    arrival = np.array([r["arrival"] for r in reaches], float)
    departure = np.array([r["departure"] for r in reaches], float)
    seen = np.isfinite(arrival)
    every = np.ones_like(seen)
    grasped = np.isfinite([r["grasp_end"] for r in reaches])

    def flags(name):
        return np.array([r[name] for r in reaches], bool)

    def median(x):
        x = x[np.isfinite(x)]
        return float(np.median(x)) if len(x) else float("nan")

    def fraction(mask, of):
        return float(np.sum(mask & of) / np.sum(of)) if np.sum(of) \
            else float("nan")

    return {"reaches": len(reaches),
            "fraction_gaze_visited": fraction(seen, every),
            "fraction_gaze_led": fraction(arrival < 0, seen),
            "fraction_on_at_hand_arrival": fraction(
                flags("gaze_on_at_hand_arrival"), every),
            "fraction_on_at_grasp_end": fraction(
                flags("gaze_on_at_grasp_end"), grasped),
            "fraction_last_image_at_hand_arrival": fraction(
                flags("last_image_at_hand_arrival"), every),
            "fraction_last_image_at_grasp_end": fraction(
                flags("last_image_at_grasp_end"), grasped),
            "dwell_median": median(np.array(
                [r["dwell"] for r in reaches], float)[seen]),
            "arrival_median": median(arrival),
            "departure_median": median(departure[grasped]),
            "fraction_left_after_grasp": fraction(
                departure > 0, grasped & np.isfinite(departure))}


LOOK_BASES = ("value", "search", "fallback")
"""Why a value-based strategy chose a look: a look's value of information,
a search value, or neither (the stalest search point)."""


def look_bases(decision_values) -> dict:
    """How many of a trial's gaze decisions (their logged ``values``) had
    each basis of ``LOOK_BASES``: ``reward_horizon`` logs its ``basis``;
    ``reward`` only whether it fell back (its other looks had a positive
    gain, search values included, so they count as value). Empty for a
    strategy that logs neither (the baselines)."""
    counts = dict.fromkeys(LOOK_BASES, 0)
    for values in decision_values:
        if "basis" in values:
            counts[values["basis"]] += 1
        elif "fallback" in values:
            counts["fallback" if values["fallback"] else "value"] += 1
    return counts if sum(counts.values()) else {}


def markdown_look_bases(bases_by_label: dict) -> str:
    """Per condition (``{label: [look_bases of each trial]}``): trials,
    decisions per trial, and the mean over trials of each basis's share,
    with the range of the fallback share over the trials."""
    head = ["condition", "trials", "decisions per trial", *(f"{b} share" for b in LOOK_BASES),
            "fallback share, min-max over trials"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for label, trials in bases_by_label.items():
        totals = np.array([sum(t.values()) for t in trials], float)
        shares = {b: np.array([t[b] for t in trials]) / totals for b in LOOK_BASES}
        lines.append("| " + " | ".join(
            [label, str(len(trials)), f"{totals.mean():.0f}", *(f"{shares[b].mean():.1%}" for b in LOOK_BASES),
             f"{shares['fallback'].min():.1%}-{shares['fallback'].max():.1%}"]) + " |")
    return "\n".join([
        "Why each look was chosen (the decisions' logged basis): its value of information for an arm's "
        "decision, a search value, or neither, when it went to the stalest search point (reward logs only "
        "whether it fell back, so its search looks count as value).", "", *lines])


def markdown_hand_eye(summaries: dict, radius_px=FOVEAL_RADIUS_PX) -> str:
    """The table of ``{label: timing_summary}`` and the human reference."""
    def cell(value, scale=1.0, digits=2):
        return "n/a" if not np.isfinite(value) else \
            f"{value * scale:.{digits}f}"
    columns = (
        ("gaze visited target", "fraction_gaze_visited"),
        ("gaze led hand", "fraction_gaze_led"),
        ("on target at hand arrival", "fraction_on_at_hand_arrival"),
        ("on target at grasp end", "fraction_on_at_grasp_end"),
        ("last image foveated target at hand arrival",
         "fraction_last_image_at_hand_arrival"),
        ("last image foveated target at grasp end",
         "fraction_last_image_at_grasp_end"),
        ("dwell on target, median (s)", "dwell_median"),
        ("arrival - hand arrival, median (s)", "arrival_median"),
        ("departure - grasp end, median (s)", "departure_median"),
        ("left after grasp end", "fraction_left_after_grasp"))
    head = ["condition", "reaches"] + [name for name, _ in columns]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" for _ in head) + "|"]
    for label, s in summaries.items():
        lines.append("| " + " | ".join(
            [label, str(s["reaches"])]
            + [cell(s[key]) for _, key in columns]) + " |")
    return "\n".join([
        "Gaze is on a target during a settled fixation whose image held "
        f"the target's centroid within {radius_px:g} px (1 degree) of the "
        "principal point, from the gaze settling to the next fixation "
        "command; consecutive such fixations are one visit. Fractions are "
        "of all reaches (visited, at hand arrival), of the reaches gaze "
        "visited (led; dwell: time on the target from the reach's start to "
        "the grasp's end), and of those followed by a grasp (at grasp end, "
        "left after grasp end).", "", *lines, "", HUMAN_FINDINGS,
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
    save_whole(path, lambda temporary: fig.savefig(temporary, dpi=150))
    plt.close(fig)
