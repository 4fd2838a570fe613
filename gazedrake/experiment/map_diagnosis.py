"""Why the map's 31-degree column goes against reward: measures from trial logs.

The map (``specs.ConditionGrid.map``) found reward behind round robin at
about 31 degrees of vertical field of view, between columns where it ties
or wins. Three candidate mechanisms, each measured here:

- how the arms spend their time: options run and the seconds an arm is
  idle (its policy waits when it has no target to act on) per arm
  (``arm_activity``), failed grasps, and how long a new object stays
  unseen (``discovery_delays``);
- what the reward strategy does when no look has any gain: the share of
  its decisions that fall back to the stalest search point, which points
  those are (``decision_shares``), and what each search point's view
  shows of the spawn regions and containers at each field of view, and
  which share of each region the arbiter then counts as searched
  (``search_point_coverage``, with the projection detector's geometry and
  the arbiter's pinhole test);
- how well the observation model fits the sightings it weighs: the
  squared Mahalanobis distance of every sighting of a resting object
  under the model the trial used (``sighting_misfit``; 2 on average and
  above 5.99 for 5% of sightings when the model fits), and the cell-by-
  cell difference of two models (``model_difference``).

Only ``search_point_coverage`` computes anything beyond the logs (plain
geometry and the projection detector, no simulation).
"""

from __future__ import annotations

import collections
import gzip
import json
from pathlib import Path

import numpy as np

from gazedrake.perception.detection.field_of_view import in_field_of_view
from gazedrake.perception.detection.projection import project_entities
from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config
from gazedrake.robot.gaze_geometry import eye_pose_world, solve_head_angles
from gazedrake.task_model import CONTAINER_ENTITY_IDS, OBJECT_ENTITY_START, SIDES, side_xy, spawn_cells
from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS

SEARCH_POINT_NAMES = ("table centre", "right spawn region", "right container", "left spawn region", "left container")
"""The search points in ``agent.search_points`` order."""

CHI2_95_2D = 5.991
"""95% quantile of the chi-square distribution with 2 degrees of freedom."""


def read_trial_log(path: str | Path) -> dict:
    """A gzipped trial log as the study runner writes it: ``spec`` (or the
    diagnosis run's labels), ``summary`` and ``events``."""
    with gzip.open(path, "rt") as stream:
        return json.load(stream)


def arm_activity(events: list[dict], duration: float) -> dict:
    """Per arm: options started, failed, by name, and the seconds spent in
    options and idle (waiting) over ``duration``."""
    started, busy = {}, collections.Counter()
    out = {side: {"options": 0, "failed": 0, "by_option": collections.Counter()} for side in SIDES}
    for event in events:
        kind = event.get("event")
        if kind == "option_start":
            arm = out[event["arm"]]
            arm["options"] += 1
            arm["by_option"][event["option"]] += 1
            started[event["arm"]] = event["time"]
        elif kind == "option_end" and event["arm"] in started:
            busy[event["arm"]] += event["time"] - started.pop(event["arm"])
            out[event["arm"]]["failed"] += not event["success"]
    for side, start in started.items():
        busy[side] += duration - start
    for side in SIDES:
        out[side]["busy_s"] = busy[side]
        out[side]["idle_s"] = duration - busy[side]
    return out


def decision_shares(events: list[dict], search_points: np.ndarray) -> dict:
    """The gaze decisions, how many fell back (no look with any gain), the
    search point each fallback looked at (by name), how many looked at an
    object, and at how many distinct points the eyes were sent (to 1 mm)."""
    decisions = [e for e in events if e.get("event") == "decision"]
    fallbacks = [e for e in decisions if e.get("values", {}).get("fallback")]
    targets = collections.Counter()
    for event in fallbacks:
        nearest = int(np.argmin(np.linalg.norm(search_points - np.asarray(event["point"]), axis=1)))
        targets[SEARCH_POINT_NAMES[nearest]] += 1
    return {"decisions": len(decisions), "fallbacks": len(fallbacks), "fallback_targets": dict(targets),
            "object_looks": sum(e["entity"] >= OBJECT_ENTITY_START for e in decisions),
            "distinct_points": len({_point_key(e["point"]) for e in decisions})}


def _point_key(point) -> tuple:
    """A fixation point to the millimetre, to tell points apart."""
    return tuple(np.round(np.asarray(point, float) * 1000.0).astype(int).tolist())


def repeated_sightings(events: list[dict]) -> dict:
    """Object sightings, and how many came from a fixation point that had
    already given a sighting of the same object: a repeat from one pose,
    whose error the earlier one shares (``particle_filter.repeat_weight``),
    so that it adds little to the belief."""
    points, seen_from = {}, collections.defaultdict(set)
    sightings = repeats = 0
    for event in events:
        kind = event.get("event")
        if kind == "fixation_start":
            points[event["fixation"]] = _point_key(event["point"])
        elif kind == "observation" and event["fixation"] in points:
            key = points[event["fixation"]]
            for entity in map(int, event["estimates"]):
                if entity >= OBJECT_ENTITY_START:
                    sightings += 1
                    repeats += key in seen_from[entity]
                    seen_from[entity].add(key)
    return {"sightings": sightings, "repeats": repeats}


def discovery_delays(events: list[dict], duration: float) -> np.ndarray:
    """Seconds from each object's spawn to its first sighting (an
    observation that estimates it); an object never seen counts until the
    trial's end (``duration``)."""
    spawned, delays = {}, []
    for event in events:
        kind = event.get("event")
        if kind == "spawn":
            spawned[event["entity"]] = event["time"]
        elif kind == "observation":
            for entity in event["estimates"]:
                if int(entity) in spawned:
                    delays.append(event["time"] - spawned.pop(int(entity)))
    delays += [duration - t for t in spawned.values()]
    return np.array(delays, float)


def resting_object_sightings(events: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fixation points (N, 3), true centres (N, 3) and estimates (N, 2) of
    every sighting of an object resting where it spawned (before its first
    successful grasp): the only sightings whose truth the log gives."""
    truth, points, rows = {}, {}, []
    for event in events:
        kind = event.get("event")
        if kind == "spawn":
            truth[event["entity"]] = np.asarray(event["position"], float)
        elif kind == "grasp" and event["success"]:
            truth.pop(event["entity"], None)
        elif kind == "fixation_start":
            points[event["fixation"]] = np.asarray(event["point"], float)
        elif kind == "observation":
            for entity, estimate in event["estimates"].items():
                if int(entity) in truth:
                    rows.append((points[event["fixation"]], truth[int(entity)], estimate))
    if not rows:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2))
    fixations, truths, estimates = (np.array(column, float) for column in zip(*rows))
    return fixations, truths, estimates


def sighting_misfit(events: list[dict], model) -> dict:
    """Squared Mahalanobis distances of the resting objects' sightings under
    ``model`` (the error ``estimate - truth`` against its cell's Gaussian):
    their count, mean (2 for a model that fits), share beyond CHI2_95_2D
    (0.05 for a model that fits), and the mean error (mm)."""
    fixations, truths, estimates = resting_object_sightings(events)
    if not len(truths):
        return {"sightings": 0, "mean_d2": float("nan"), "beyond_95": float("nan"), "mean_error_mm": float("nan")}
    means, covs = model.gaussians(fixations, truths)
    residual = estimates - truths[:, :2] - means
    d2 = np.einsum("ni,nij,nj->n", residual, np.linalg.inv(covs), residual)
    return {"sightings": int(len(d2)), "mean_d2": float(d2.mean()), "beyond_95": float(np.mean(d2 > CHI2_95_2D)),
            "mean_error_mm": float(np.mean(np.hypot(*(estimates - truths[:, :2]).T)) * 1000.0)}


def model_difference(used, matched) -> dict:
    """Cell by cell, the model ``used`` against the one learnt for the
    trial's setting (``matched``), weighted by the matched model's counts:
    the median and 10-90% range of the ratio of their error stds
    (sqrt of the covariance trace, used / matched) and the mean shift of
    their error means (mm)."""
    weights = matched.counts.astype(float)
    ratio = np.sqrt(np.trace(used.covs, axis1=1, axis2=2) / np.trace(matched.covs, axis1=1, axis2=2))
    shift = np.linalg.norm(used.means - matched.means, axis=1) * 1000.0
    order = np.argsort(ratio)
    cumulative = np.cumsum(weights[order]) / weights.sum()
    quantile = {q: float(ratio[order][np.searchsorted(cumulative, q)]) for q in (0.1, 0.5, 0.9)}
    return {"std_ratio_median": quantile[0.5], "std_ratio_p10": quantile[0.1], "std_ratio_p90": quantile[0.9],
            "mean_shift_mm": float(np.average(shift, weights=weights))}


def spawn_grid(scenario, side: str, height: float, steps: int = 9) -> np.ndarray:
    """Object centres (steps^2, 3) evenly over ``side``'s spawn region."""
    workspace = scenario.workspace
    xs, ys = np.linspace(*workspace.spawn_x, steps), np.linspace(*workspace.spawn_y, steps)
    return np.array([[*side_xy([x, y], side), height] for x in xs for y in ys])


def search_point_coverage(scenario, search_points: np.ndarray, height: float) -> dict:
    """For each search point (by name): the share of each side's spawn
    region where a lone object is seen whole (detected and clear of the
    image border, as the Triangulator uses it) by the projection
    detector's geometry, whether each container is seen whole, and the
    share of each side's spawn cells a look there marks as searched (by the
    arbiter's test: an object at the cell's centre wholly in view)."""
    camera = scenario.camera
    fov_y_deg = float(camera.focal.y)
    intrinsics = intrinsics_from_camera_config(camera)
    grids = {side: spawn_grid(scenario, side, height) for side in SIDES}
    cells = {side: spawn_cells(scenario.workspace.spawn_x, scenario.workspace.spawn_y, side, height)
             for side in SIDES}
    size = np.array(CONTAINER_SIZE)
    box_z = scenario.table.top_height + size[2] / 2
    containers = {side: np.array([*side_xy(scenario.workspace.container_xy, side), box_z]) for side in SIDES}
    out = {}
    for name, point in zip(SEARCH_POINT_NAMES, search_points):
        pose = eye_pose_world(solve_head_angles(np.asarray(point, float)))

        def whole(spheres=(), boxes=(), pose=pose):
            seen = project_entities(camera_pose_world=pose, intrinsics=intrinsics, width=camera.width,
                                    height=camera.height, spheres=spheres, boxes=boxes)
            return bool(seen) and not seen[0].touches_border

        row = {f"{side} spawn": float(np.mean([whole(spheres=[(2, p, OBJECT_RADIUS)]) for p in grids[side]]))
               for side in SIDES}
        row.update({f"{side} container": whole(boxes=[(CONTAINER_ENTITY_IDS[side], containers[side], size)])
                    for side in SIDES})
        row.update({f"{side} cells marked": float(np.mean(in_field_of_view(
            pose[:3, 3], np.asarray(point, float), cells[side], fov_y_deg, camera.width / camera.height,
            OBJECT_RADIUS)))
            for side in SIDES})
        out[name] = row
    return out
