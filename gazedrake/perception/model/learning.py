"""Learns the observation model of monocular triangulation (paper Sec. II-D-3).

As the paper did on iCub_SIM, the sweep moves the gaze and the objects
systematically in spherical coordinates about the eye (Fig. 4 A-B), reads
each image with the scenario's detector (``DetectorKind.read_sweep_image``:
the rendered one renders the right eye's label image), triangulates every
object it sees with the default noise, and records ``estimate - truth`` in
the table plane.
The points are grouped into the ObservationModel's 405 cells (theta_g,
phi_g, theta_o, phi_o, r_o) and each cell gets a bivariate Gaussian.

The sweep:

- fixations: a grid of gaze directions (theta_g, phi_g) from the reference
  eye, cells of GAZE_STEP radians, each visited in a random order with a
  uniform jitter inside its cell; a direction counts if it meets the object
  plane (z = 0.02) over the table, inset by FIXATION_INSET;
- objects: per image, a grid of directions (theta_o, phi_o) relative to the
  gaze, OBJECT_SPACING radians apart with a random phase, each placed where
  it meets the object plane (objects rest on the table, so r_o follows from
  the direction), kept if on the table, not overlapping another in the
  image and at least partly in view; up to the scene's pool per image.

Features are measured from REFERENCE_EYE, the right eye with the head at
rest; the model stores it, so every later lookup uses the same reference.

``scripts/learn_observation_model.py`` is the command line around
``sweep``, ``fit``, ``summary`` and ``draw_figure``. The functions take a
``Scenario`` (as the render rig does) without importing its module; the
worker processes rebuild it from YAML with its own class.
"""

import collections
import dataclasses as dc
import itertools
from pathlib import Path
from textwrap import indent

import matplotlib.pyplot as plt
import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from tqdm import tqdm

from gazedrake.output_files import save_whole
from gazedrake.perception.detection.registry import detector_kind
from gazedrake.perception.estimation.triangulation import (
    NoiseModel,
    estimate_fixation,
    intrinsics_from_camera_config,
    pose_key,
)
from gazedrake.perception.model.observation_model import (
    FEATURE_NAMES,
    LearntSetting,
    ObservationModel,
    spherical_features,
)
from gazedrake.perception.model.render_rig import RenderRig
from gazedrake.process_pool import spawned_pool
from gazedrake.random_streams import stream_rng
from gazedrake.robot.gaze_geometry import eye_pose_world, solve_head_angles
from gazedrake.world.scene import table_bounds
from gazedrake.world.scene_models import OBJECT_RADIUS

REFERENCE_EYE = eye_pose_world(np.zeros(6))[:3, 3]
"""The eye the spherical features are measured from: the right eye's
optical centre with every head joint at zero."""

GAZE_STEP = (0.1, 0.05)
"""Size of a fixation cell in (theta_g, phi_g) (rad)."""

GAZE_RANGE = ((-1.4, 1.4), (-1.5, -0.45))
"""The (theta_g, phi_g) ranges the fixation grid covers (rad)."""

FIXATION_INSET = 0.04
"""Fixations lie over the table inset by this much (m): where entities can
be, and so where the arbiter looks."""

OBJECT_SPACING = 0.16
"""Angular spacing of the object grid (rad): more than the angular diameter
of a 4 cm sphere seen from 0.25 m, so objects rarely touch in the image."""

OBJECT_RANGE = (1.6, 0.7)
"""Half-ranges of theta_o and phi_o the object grid spans (rad): beyond the
field of view, so partly visible objects are included."""

BIN_EDGES = (
    np.array([-1.3, -0.35, 0.35, 1.3]),
    np.array([-1.35, -1.1, -0.9, -0.6]),
    np.array([-1.6, -0.25, -0.05, 0.05, 0.25, 1.6]),
    np.array([-0.6, -0.05, 0.05, 0.6]),
    np.array([0.32, 0.37, 0.43, 0.65]),
)
"""The 3 x 3 x 5 x 3 x 3 = 405 cells. theta_g, theta_o and phi_o split as
``observation_model.default_bin_edges`` does (left / ahead / right;
far and near periphery on both sides of a +-0.05 rad fovea; below / in
line / above); phi_g and r_o are cut at about the terciles of this table
as seen from REFERENCE_EYE (elevation -1.35 to -0.6 rad, distance 0.32 to
0.65 m), where the defaults, made for iCub_SIM's farther and lower table,
would put nearly every point into one bin. For an object on the table r_o
follows from its total elevation phi_g + phi_o, so its bins refine that."""

@dc.dataclass
class SweepData:
    """One row per detected object."""

    fixations: np.ndarray
    truths: np.ndarray
    estimates: np.ndarray
    """(N, 2) triangulated x, y."""

    touches_border: np.ndarray
    pose_estimates: np.ndarray
    """(N, 2) the same sightings with the pose error alone (no centroid
    noise): what every sighting from one pose shares."""

    images: int

    @property
    def offsets(self) -> np.ndarray:
        return self.estimates - self.truths[:, :2]

    def features(self) -> np.ndarray:
        return spherical_features(REFERENCE_EYE, self.fixations, self.truths)


def _direction(theta, phi) -> np.ndarray:
    """Unit vectors (..., 3) of azimuth ``theta`` and elevation ``phi``."""
    return np.stack([np.cos(phi) * np.cos(theta), np.cos(phi) * np.sin(theta),
                     np.sin(phi)], axis=-1)


def _on_plane(theta, phi, height) -> np.ndarray:
    """Where directions from REFERENCE_EYE meet z = ``height`` (NaN if
    they do not)."""
    d = _direction(theta, phi)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (height - REFERENCE_EYE[2]) / d[..., 2]
    return REFERENCE_EYE + np.where(s > 0, s, np.nan)[..., None] * d


def _inside(xy, bounds, inset=0.0) -> np.ndarray:
    return ((xy[..., 0] >= bounds[0, 0] + inset)
            & (xy[..., 0] <= bounds[0, 1] - inset)
            & (xy[..., 1] >= bounds[1, 0] + inset)
            & (xy[..., 1] <= bounds[1, 1] - inset))


def gaze_cells(bounds, height) -> np.ndarray:
    """Lower corners (M, 2) of the fixation cells whose centre direction
    meets the object plane over the inset table."""
    steps = np.asarray(GAZE_STEP)
    theta, phi = (np.arange(lo, hi, step) for (lo, hi), step
                  in zip(GAZE_RANGE, steps))
    corners = np.stack(np.meshgrid(theta, phi, indexing="ij"),
                       -1).reshape(-1, 2)
    centres = _on_plane(*(corners + steps / 2).T, height)
    return corners[_inside(centres, bounds, FIXATION_INSET)]


def _object_grid(gaze, rng) -> tuple[np.ndarray, np.ndarray]:
    """Directions (theta, phi) of the image's candidate objects: rows of
    constant phi_o, each with a theta_o step that keeps the angular
    spacing, both with a random phase."""
    phase = rng.random(2)
    half_theta, half_phi = OBJECT_RANGE
    phi_o = (np.arange(-half_phi, half_phi, OBJECT_SPACING)
             + phase[1] * OBJECT_SPACING)
    phi = gaze[1] + phi_o[gaze[1] + phi_o < -0.05]
    thetas, phis = [], []
    for row in phi:
        step = OBJECT_SPACING / np.cos(row)
        theta_o = np.arange(-half_theta, half_theta, step) + phase[0] * step
        thetas.append(gaze[0] + theta_o)
        phis.append(np.full(theta_o.size, row))
    return np.concatenate(thetas), np.concatenate(phis)


def _project(points, pose, intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (N, 2) and depth (N,) of world points in the camera ``pose``."""
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    depth = local[:, 2]
    uv = np.column_stack([
        intrinsics.fx * local[:, 0] / depth + intrinsics.cx,
        intrinsics.fy * local[:, 1] / depth + intrinsics.cy])
    return uv, depth


def place_objects(gaze, pose, intrinsics, image_size, bounds, height,
                  pool, rng) -> np.ndarray:
    """Object centres (K, 3), K <= ``pool``, for one image: the candidate
    grid on the table, at least partly in view, none overlapping another
    in the image."""
    points = _on_plane(*_object_grid(gaze, rng), height)
    points = points[np.isfinite(points[:, 0]) & _inside(points, bounds)]
    uv, depth = _project(points, pose, intrinsics)
    radius = intrinsics.fy * OBJECT_RADIUS / np.maximum(depth, 1e-6)
    width, height_px = image_size
    visible = ((depth > 0) & (uv[:, 0] > -radius)
               & (uv[:, 0] < width - 1 + radius) & (uv[:, 1] > -radius)
               & (uv[:, 1] < height_px - 1 + radius))
    kept = []
    for i in rng.permutation(np.flatnonzero(visible)):
        apart = all(np.hypot(*(uv[i] - uv[j])) > radius[i] + radius[j] + 2
                    for j in kept)
        if apart:
            kept.append(i)
        if len(kept) == pool:
            break
    return points[kept]


class SweepRenderer:
    """Renders and triangulates the sweep's images, one rig per process.

    Image i uses fixation cell ``order[i % M]`` of a permutation seeded
    with ``seed``, its own generator ``default_rng([seed, i])`` for the
    layout and, as the Triangulator does for fixation i,
    ``stream_rng(seed, "observation", i)`` for the noise. So an image
    depends on (seed, i) alone, whichever process renders it, and a shorter
    run is a random subset of the same sweep.
    """

    def __init__(self, scenario, seed: int, noise: NoiseModel):
        """The images are read with the scenario's detector
        (``perception.detector``, its ``read_sweep_image``: the rendered
        one renders the label image, the projection one only takes the
        scene from the rig)."""
        self.rig = RenderRig(scenario)
        self.detector = detector_kind(scenario.perception.detector)
        self.seed, self.noise = seed, noise
        self.intrinsics = intrinsics_from_camera_config(scenario.camera)
        self.height = self.rig.scene.object_height()
        self.bounds = table_bounds(scenario)
        self.cells = gaze_cells(self.bounds, self.height)
        self.order = np.random.default_rng([seed]).permutation(
            len(self.cells))
        self.heights = {e.entity_id: self.height
                        for e in self.rig.scene.objects}

    def image(self, i: int) -> tuple[np.ndarray, ...]:
        """Rows of image i: fixations (K, 3), truths (K, 3), estimates
        (K, 2), whether each blob touches the border (K,) and the estimates
        from the pose error alone (K, 2)."""
        layout_rng = np.random.default_rng([self.seed, i])
        gaze = self.cells[self.order[i % len(self.cells)]] + (
            layout_rng.random(2) * GAZE_STEP)
        fixation = _on_plane(*gaze, self.height)
        q_head = solve_head_angles(fixation)
        rig = self.rig
        rig.set_head(q_head)
        truths = place_objects(gaze, eye_pose_world(q_head), self.intrinsics,
                               rig.image_size, self.bounds, self.height,
                               rig.pool_size, layout_rng)
        ids = rig.set_objects(truths)
        seen = [d for d in self.detector.read_sweep_image(rig, q_head, ids, truths, self.intrinsics)
                if d.entity_id in self.heights]
        result = estimate_fixation(
            seen, q_head, intrinsics=self.intrinsics, heights=self.heights,
            noise=self.noise,
            rng=stream_rng(self.seed, "observation", i),
            pose_rng=stream_rng(self.seed, "joint_reading", pose_key(fixation)))
        border = {d.entity_id: d.touches_border for d in seen}
        slots = [ids.index(e) for e in result.entity_ids]
        return (np.tile(fixation, (len(slots), 1)), truths[slots],
                result.estimates[:, :2],
                np.array([border[e] for e in result.entity_ids], bool),
                result.pose_estimates[:, :2])

    def images(self, first: int, count: int) -> list:
        return [self.image(i) for i in range(first, first + count)]


_WORKER = {}
"""The worker process's SweepRenderer."""


def _start_worker(scenario_class, scenario_yaml, seed, noise):
    scenario = yaml_load_typed(schema=scenario_class, data=scenario_yaml)
    _WORKER["renderer"] = SweepRenderer(scenario, seed, noise)


def _worker_images(first, count):
    return _WORKER["renderer"].images(first, count)


CHUNK = 25
"""Images per task handed to a worker process."""


def _images_in_order(scenario, seed, noise, workers):
    """Every image's rows, in image order, made in ``workers``
    processes (or in this one)."""
    if workers == 1:
        renderer = SweepRenderer(scenario, seed, noise)
        yield from (renderer.image(i) for i in itertools.count())
        return
    with spawned_pool(workers, _start_worker,
                      (type(scenario), yaml_dump_typed(scenario), seed,
                       noise)) as pool:
        pending = collections.deque()
        for first in itertools.count(0, CHUNK):
            pending.append(pool.apply_async(_worker_images, (first, CHUNK)))
            if len(pending) > 2 * workers:
                yield from pending.popleft().get()


def sweep(scenario, points: int, seed: int, noise: NoiseModel, *,
          workers: int = 1, progress: bool = True) -> SweepData:
    """Renders images in order until at least ``points`` objects have been
    detected; the result does not depend on ``workers``."""
    rows, count = [], 0
    images = _images_in_order(scenario, seed, noise, workers)
    with tqdm(total=points, disable=not progress, unit="pt",
              mininterval=1.0) as bar:
        for image in images:
            rows.append(image)
            count += len(image[0])
            bar.update(len(image[0]))
            if count >= points:
                break
    images.close()
    return SweepData(*(np.concatenate(column) for column in zip(*rows)),
                     images=len(rows))


def fit(data: SweepData, metadata: str = "",
        setting: LearntSetting | None = None) -> ObservationModel:
    """The 405-cell model of the sweep's errors, from the blobs clear of the
    image border (the Triangulator does not use the others), with each
    cell's shared (pose) fraction of the variance and the ``setting`` the
    sweep was made with."""
    clear = ~data.touches_border
    return ObservationModel.fit(REFERENCE_EYE, data.fixations[clear],
                                data.truths[clear], data.estimates[clear],
                                BIN_EDGES, metadata=metadata,
                                pose_estimates=data.pose_estimates[clear],
                                setting=setting)


def eccentricity(data: SweepData) -> np.ndarray:
    """Angle (rad) between each object's and the fixation's direction from
    REFERENCE_EYE."""
    a = data.truths - REFERENCE_EYE
    b = data.fixations - REFERENCE_EYE
    cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(
        b, axis=1)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def metadata_text(scenario, settings: dict, noise: NoiseModel) -> str:
    """What made the model: the script's settings, then the scenario."""
    lines = ["# scripts/learn_observation_model.py", "learning:"]
    lines += [f"  {key}: {value}" for key, value in settings.items()]
    lines += [f"  reference_eye: {np.round(REFERENCE_EYE, 6).tolist()}",
              f"  gaze_step: {list(GAZE_STEP)}",
              f"  gaze_range: {[list(r) for r in GAZE_RANGE]}",
              f"  fixation_inset: {FIXATION_INSET}",
              f"  object_spacing: {OBJECT_SPACING}",
              f"  object_range: {list(OBJECT_RANGE)}",
              f"  bin_edges: {[e.tolist() for e in BIN_EDGES]}",
              "  noise_model:"]
    lines += [f"    {k}: {v}" for k, v in dc.asdict(noise).items()]
    lines += ["scenario:", indent(yaml_dump_typed(scenario).rstrip(), "  ")]
    return "\n".join(lines) + "\n"


def summary(model: ObservationModel, data: SweepData) -> str:
    """Counts per cell, and the mean error over the fovea and periphery."""
    counts = model.counts
    filled = counts[counts > 0]
    cells = model.feature_cells(data.features())
    index = np.unravel_index(cells, model.shape)
    error = np.hypot(*data.offsets.T) * 1000.0
    lines = [
        f"{len(data.truths)} points from {data.images} images "
        f"({data.touches_border.mean():.0%} of blobs cut by the border)",
        f"cells: {model.n_cells}; with data {filled.size}; fitted from "
        f"their own >= 20 points {np.sum(counts >= 20)}; empty "
        f"{np.sum(counts == 0)}",
        "points per non-empty cell: min {} / median {:.0f} / max {}".format(
            filled.min(), np.median(filled), filled.max())]
    for k, name in enumerate(FEATURE_NAMES):
        per_bin = np.bincount(index[k], minlength=model.shape[k])
        lines.append(f"  points per {name} bin: {per_bin.tolist()}")
    lines.append("mean error (mm), phi_o rows (below, in line, above) x "
                 "theta_o columns (right far .. left far):")
    for row in range(model.shape[3]):
        means = [error[(index[2] == col) & (index[3] == row)].mean()
                 for col in range(model.shape[2])]
        lines.append("  " + "  ".join(f"{m:6.1f}" for m in means))
    return "\n".join(lines)


FIGURE_PANELS = (("C. left of the fixation point", 4),
                 ("D. at the fixation point", 2),
                 ("E. right of the fixation point", 0))
"""Fig. 4 C-E: title and theta_o bin, objects in line with the fixation
(middle phi_o bin) while looking straight ahead."""


def _ellipse(ax, mean, cov, scale, **style):
    values, vectors = np.linalg.eigh(cov)
    angle = np.linspace(0, 2 * np.pi, 100)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    points = mean[:, None] + vectors @ (scale * np.sqrt(values)[:, None]
                                        * circle)
    ax.plot(*points, **style)


def draw_figure(model: ObservationModel, data: SweepData, scenario,
                path: Path, title: str) -> None:
    """Fig. 4 C-E (estimate offsets looking straight ahead, at the table
    centre) plus the mean error against eccentricity."""
    table = scenario.table
    centre = np.array([[*table.centre_xy, table.top_height + OBJECT_RADIUS]])
    gaze_bins = np.unravel_index(model.cell_index(centre, centre)[0],
                                 model.shape)[:2]
    index = np.unravel_index(model.feature_cells(data.features()),
                             model.shape)
    ahead = (index[0] == gaze_bins[0]) & (index[1] == gaze_bins[1]) & (
        index[3] == 1)
    # Seen from above with the robot at the bottom: right = -y, up = x.
    view = np.column_stack([-data.offsets[:, 1], data.offsets[:, 0]]) * 100
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.8))
    for ax, (name, column) in zip(axes, FIGURE_PANELS):
        picked = view[ahead & (index[2] == column)]
        ax.scatter(*picked.T, s=2, alpha=0.3, color="tab:blue",
                   label="estimate - truth")
        ax.add_patch(plt.Circle((0, 0), 2.0, fill=False, color="tab:red",
                                label="2 cm (the object's radius)"))
        if len(picked) > 2:
            for scale, line in ((1, "-"), (2, "--")):
                _ellipse(ax, picked.mean(axis=0), np.cov(picked.T), scale,
                         color="k", lw=1, ls=line,
                         label=f"{scale} sigma ellipse")
        radial = np.hypot(*picked.T).mean() * 10 if len(picked) else np.nan
        ax.set(title=f"{name}\nn = {len(picked)}, mean error "
               f"{radial:.1f} mm", xlim=(-6, 6), ylim=(-6, 6),
               xlabel="offset to the right (cm)",
               ylabel="offset forward (cm)", aspect="equal")
    axes[0].legend(loc="upper left", fontsize="small", markerscale=4)
    _draw_eccentricity(axes[3], data)
    fig.suptitle(title)
    fig.tight_layout()
    save_whole(path, lambda temporary: fig.savefig(temporary, dpi=120, bbox_inches="tight"))
    plt.close(fig)


def _draw_eccentricity(ax, data: SweepData):
    ecc = eccentricity(data)
    error = np.hypot(*data.offsets.T) * 1000.0
    edges = np.linspace(0.0, 0.75, 16)
    middle = 0.5 * (edges[:-1] + edges[1:])
    for mask, label in ((np.ones(len(ecc), bool), "all blobs"),
                        (~data.touches_border, "blobs clear of the border")):
        which = np.digitize(ecc[mask], edges) - 1
        means = [error[mask][which == k].mean() if np.any(which == k)
                 else np.nan for k in range(len(middle))]
        ax.plot(middle, means, marker="o", label=label)
    ax.set(title="mean error against eccentricity",
           xlabel="angle from the fixation direction\n"
                  "at the reference eye (rad)",
           ylabel="mean |estimate - truth| (mm)")
    ax.legend()
    ax.grid(alpha=0.3)
