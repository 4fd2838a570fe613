"""Monocular triangulation of detected entities, and its noise model.

Plain numpy. With one camera a pixel fixes only a ray; the robot gets depth
by intersecting that ray with the horizontal plane at the height the entity's
centre must have (an object resting on the table has its centre one radius
above the top: z = 0.02 m). The ray is cast from the camera pose the robot
*believes*, i.e. forward kinematics of its joint readings, not the true pose
the image was rendered from: a monocular robot has nothing else.

Where the error comes from (paper Sec. II-D-3, Fig. 4): the paper's
detection was noiseless and its noise came from triangulation alone; here
the sources are explicit, and ``NoiseModel.observation_noise`` scales the
random ones together (0 = noiseless geometry, 1 = the defaults below).

(a) Joint readings. Each head joint's reading differs from its true angle
    by a Gaussian error (encoder calibration of iCub's neck and eye joints),
    std ``joint_std_deg``. The error is repeatable: it is a function of the
    pose, drawn once per fixation pose (``pose_key``: the fixation point to
    1 mm), so every sighting of one fixation shares it and so does a
    repeated look at the same point. The believed camera pose moves with
    it; the resulting ground-plane error grows with the ray's length and
    with how grazing it is.
(b) Centroid noise. The blob centroid is perturbed by an isotropic Gaussian
    in pixels with std ``centroid_std_centre_px + centroid_std_edge_px *
    r / r_max``, r the centroid's distance from the principal point and
    r_max that of the image corner: off-axis blur and the lens distortion
    that the robot's pinhole model leaves uncorrected grow towards the
    periphery, to 20 px (about 3.3 degrees) at the corner at the defaults;
    random because the robot cannot predict it. This is the source that makes
    peripheral estimates much worse than foveal ones (paper Fig. 4 C-E);
    its size is set from the paper's premise (section III: at 1 cm a
    peripheral sighting alone is usually not enough to grasp, at 2 cm it
    sometimes is; tests/test_setup_premises.py).
(c) Partial views. A blob cut by the image border has the centroid of its
    visible part, pulled towards the image centre; the Triangulator does
    not use such blobs.
(d) Perspective. A sphere's image is an ellipse whose centroid lies
    slightly outward of the projection of the sphere's centre, more so away
    from the optical axis. This bias, with the pixel grid's quantisation,
    is what is left at observation_noise = 0.

Measured on rendered 4 cm spheres: see the figure and summary of
scripts/learn_observation_model.py (models/observation_model_v2.png).
"""

import dataclasses as dc
import math
from typing import NamedTuple

import numpy as np

from gazedrake.robot.gaze_geometry import eye_pose_world


class Intrinsics(NamedTuple):
    """Pinhole intrinsics in pixels; (u, v) = (0, 0) is the top-left
    pixel's centre, as in ``detection.Detection.centroid``."""

    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def corner_radius(self) -> float:
        """Distance from the principal point to the top-left image corner
        (pixels): about that to any corner, the principal point being at
        the image centre."""
        return float(np.hypot(self.cx, self.cy))


RENDER_PRINCIPAL_POINT_SHIFT_PX = -0.5
"""Where RenderEngineVtk's images put the optical axis, relative to the
principal point Drake documents for a ``CameraConfig`` ((w - 1) / 2,
(h - 1) / 2 in pixel-centre coordinates), in pixels along both u and v.
Measured: a sphere centred on the optical axis has its blob centroid half a
pixel up and left of that point at every image size tried. The robot's
intrinsics are its calibration, so they include the shift (otherwise it
would be a ~1 mm bias at the fovea); tests/test_triangulation.py checks it."""


def intrinsics_from_camera_config(camera_config) -> Intrinsics:
    """The calibrated intrinsics of the camera a ``CameraConfig`` makes:
    fy = 0.5 * height / tan(fov_y / 2), fx = fy for square pixels when only
    fov_y is given, principal point at the image centre (unless the config
    sets it) plus ``RENDER_PRINCIPAL_POINT_SHIFT_PX``."""
    cx, cy = np.asarray(camera_config.principal_point(), float) \
        + RENDER_PRINCIPAL_POINT_SHIFT_PX
    return Intrinsics(camera_config.focal_x(), camera_config.focal_y(),
                      float(cx), float(cy))


@dc.dataclass(frozen=True)
class NoiseModel:
    """The random sources of triangulation error (see the module doc)."""

    observation_noise: float = 1.0
    """Scales every std below together: 0 = noiseless geometry."""

    joint_std_deg: float = 0.3
    """Std of each head joint's reading error, drawn per fixation (deg)."""

    centroid_std_centre_px: float = 0.3
    """Std of the centroid error per image axis at the principal point
    (pixels)."""

    centroid_std_edge_px: float = 20.0
    """Growth of that std from the principal point to the image corner
    (pixels)."""

    def joint_std(self) -> float:
        """Std of a joint reading's error (rad), scaled."""
        return self.observation_noise * np.deg2rad(self.joint_std_deg)

    def centroid_std(self, radius_px, corner_radius_px) -> np.ndarray:
        """Centroid std (pixels, scaled) at distances ``radius_px`` from the
        principal point."""
        ratio = np.asarray(radius_px, float) / corner_radius_px
        return self.observation_noise * (
            self.centroid_std_centre_px + self.centroid_std_edge_px * ratio)


def noisy_head_reading(q_head, noise: NoiseModel,
                       rng: np.random.Generator) -> np.ndarray:
    """The six head angles the encoders report for the true ``q_head``."""
    q_head = np.asarray(q_head, float)
    return q_head + noise.joint_std() * rng.standard_normal(q_head.shape)


def noisy_centroids(centroids_uv, intrinsics: Intrinsics, noise: NoiseModel,
                    rng: np.random.Generator) -> np.ndarray:
    """Centroids (N, 2) with the eccentricity-dependent pixel noise added."""
    uv = np.atleast_2d(np.asarray(centroids_uv, float))
    radius = np.hypot(uv[:, 0] - intrinsics.cx, uv[:, 1] - intrinsics.cy)
    std = noise.centroid_std(radius, intrinsics.corner_radius)
    return uv + std[:, None] * rng.standard_normal(uv.shape)


def pose_key(fixation_point) -> int:
    """One non-negative integer per fixation pose: the fixation point to
    1 mm (the head's posture is a function of it), as the counter of the
    joint-reading stream. (``pose_keys``' arithmetic on Python numbers:
    for one point, numpy's per-call overhead is most of the cost.)"""
    mm = [c * 1000.0 for c in np.asarray(fixation_point, float).reshape(3).tolist()]
    if not all(math.isfinite(c) for c in mm):
        return int(pose_keys(np.asarray(fixation_point, float).reshape(1, 3))[0])
    x, y, z = (min(max(round(c), -49_999), 49_999) + 50_000 for c in mm)
    return (x * 100_000 + y) * 100_000 + z


def pose_keys(fixation_points: np.ndarray) -> np.ndarray:
    """``pose_key`` of every fixation point (N, 3), as an int64 array (N,)."""
    mm = np.round(np.asarray(fixation_points, float).reshape(-1, 3) * 1000.0)
    x, y, z = (np.clip(mm, -49_999, 49_999) + 50_000).astype(np.int64).T
    return (x * 100_000 + y) * 100_000 + z


def triangulate(centroid_uv, camera_pose_world, intrinsics: Intrinsics,
                plane_height) -> np.ndarray:
    """World point where the ray through pixel ``centroid_uv`` meets the
    plane z = ``plane_height``.

    ``camera_pose_world`` is the 4x4 pose of the camera frame (z optical
    axis, x right, y down). A (2,) centroid gives (3,), (N, 2) gives (N, 3);
    ``plane_height`` may be a scalar or (N,). A ray that does not meet the
    plane in front of the camera gives NaN.
    """
    uv = np.asarray(centroid_uv, float)
    fx, fy, cx, cy = intrinsics
    rays_camera = np.stack([(uv[..., 0] - cx) / fx, (uv[..., 1] - cy) / fy,
                            np.ones(uv.shape[:-1])], axis=-1)
    pose = np.asarray(camera_pose_world, float)
    rays = rays_camera @ pose[:3, :3].T
    origin = pose[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = (np.asarray(plane_height, float) - origin[2]) / rays[..., 2]
    scale = np.where(scale > 0.0, scale, np.nan)
    return origin + scale[..., None] * rays


@dc.dataclass(frozen=True)
class FixationEstimate:
    """What triangulating one image gives."""

    believed_camera_pose: np.ndarray
    """4x4 camera pose from the noisy joint readings."""

    entity_ids: np.ndarray
    estimates: np.ndarray
    """(N, 3) triangulated points; rays that miss the plane are dropped."""

    pose_estimates: np.ndarray
    """(N, 3) the same rays without centroid noise: the error of the pose
    alone, shared by every sighting from this pose (for learning)."""


def estimate_fixation(detections, q_head, *, intrinsics: Intrinsics,
                      heights, noise: NoiseModel, rng: np.random.Generator,
                      pose_rng: np.random.Generator | None = None
                      ) -> FixationEstimate:
    """Triangulates every detection of one image taken at the true head
    angles ``q_head``: reads the joints (source a, from ``pose_rng``, by
    default ``rng``), perturbs the centroids (source b, from ``rng``) and
    casts each ray onto its entity's plane, ``heights`` mapping entity id
    -> plane height. The joint reading is drawn first, so it does not
    depend on how many entities are seen."""
    reading = noisy_head_reading(q_head, noise,
                                 rng if pose_rng is None else pose_rng)
    pose = eye_pose_world(reading)
    ids = np.array([d.entity_id for d in detections], dtype=int)
    uv = np.array([d.centroid for d in detections], float).reshape(-1, 2)
    z = np.array([heights[i] for i in ids], float)
    points = triangulate(noisy_centroids(uv, intrinsics, noise, rng), pose,
                         intrinsics, z).reshape(-1, 3)
    pose_only = triangulate(uv, pose, intrinsics, z).reshape(-1, 3)
    hit = np.isfinite(points[:, 0]) & np.isfinite(pose_only[:, 0])
    return FixationEstimate(pose, ids[hit], points[hit], pose_only[hit])


def visible_fraction(pixel_count, estimate, camera_position, intrinsics,
                     radius) -> float:
    """A sphere's blob size against the size a whole sphere of ``radius``
    at the estimate's distance would have (pi (f r / d)^2 pixels): well
    under one when an arm hides part of it or the border cuts it."""
    distance = np.linalg.norm(np.asarray(estimate) - camera_position)
    expected = np.pi * (intrinsics.fy * radius / distance) ** 2
    return float(pixel_count / expected)
