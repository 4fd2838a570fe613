"""The paper's own detection (section II-D-3), without rendering (numpy,
its per-pixel loops compiled in ``projection_kernels``).

The paper projected the true entity centres into the image and kept those
inside the field of view. Projection alone misses two things the rendered
label image shows, and this module adds both so the two detectors report
the same kind of ``Detection``:

- a blob cut by the image border: each entity's silhouette is rasterised
  on the pixel grid (a sphere as the pixels whose ray meets it, an ellipse
  off the axis; a container as the convex hull of its projected corners)
  and only the pixels inside the image count, so the pixel count falls and the centroid
  moves inwards exactly as a rendered blob's does, and ``touches_border``
  is set the same way;
- an entity hidden by a hand or by another entity: the pixels whose
  camera ray meets an arm (its links as capsules, the palm as a box)
  nearer than the entity are removed, and a pixel two entities' silhouettes
  share belongs to the nearer one (entities ordered by their centres'
  distance from the camera, as a depth buffer would for equal spheres). A
  half-hidden object then has half its pixels, and the Triangulator's
  visible-fraction rule drops it as it drops rendered ones.
  Only the rays that can meet a part are cast: parts wholly outside the
  view are left out, and each remaining part is tested, in one batch for
  all entities, only against the pixels inside its own pixel box and
  beyond its nearest point (bounds that never drop a true hit).

Pixel coordinates follow ``detection.Detection`` and the calibrated
``triangulation.Intrinsics`` (u right, v down, origin at the top-left pixel
centre).
"""

import dataclasses as dc
import math

import numpy as np

from gazedrake.perception.detection import projection_kernels as kernels
from gazedrake.perception.detection.label_blobs import Detection
from gazedrake.robot import icub_kinematics as ik


def _sphere_pixels(centre, radius, camera_pose_world, intrinsics, width,
                   height):
    """Pixels of a sphere's silhouette: those whose ray lies inside the
    cone tangent to the sphere (an ellipse off the optical axis, as in a
    render), tested over the pixel box that holds the ellipse
    (``projection_kernels.sphere_silhouette``)."""
    cone = _sphere_cone(centre, radius, camera_pose_world, intrinsics)
    if cone is None:
        return np.empty(0), np.empty(0)
    u, v, half, axis, cos_cone = cone
    return kernels.sphere_silhouette(u - half, v - half, u + half, v + half, *axis, cos_cone,
                                     np.asarray(camera_pose_world, float)[:3, :3],
                                     *_camera_constants(intrinsics), width, height)


def _sphere_cone(centre, radius, camera_pose_world, intrinsics):
    """The projected centre (u, v) of a sphere in front of the camera, the
    half side of the pixel box that holds its silhouette, and the cone
    tangent to it (unit axis, world; cosine of its half angle); None for
    a sphere not wholly in front. Scalar arithmetic: a handful of numpy
    calls on 3-vectors cost more than the sums themselves."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(camera_pose_world, float)[:3, :3].tolist()
    d0, d1, d2 = (np.asarray(centre, float) - camera_pose_world[:3, 3]).tolist()
    depth = d0 * r02 + d1 * r12 + d2 * r22
    distance = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if depth <= radius or distance <= radius:
        return None
    fx, fy, cx, cy = _camera_constants(intrinsics)
    u = fx * (d0 * r00 + d1 * r10 + d2 * r20) / depth + cx
    v = fy * (d0 * r01 + d1 * r11 + d2 * r21) / depth + cy
    radius_px = fy * radius / math.sqrt(distance**2 - radius**2)
    stretch = (distance / depth) ** 2  # the ellipse's long axis
    half = radius_px * stretch + 1.0
    cos_cone = math.sqrt(1.0 - (radius / distance) ** 2)
    return u, v, half, (d0 / distance, d1 / distance, d2 / distance), cos_cone


def _camera_constants(intrinsics):
    """fx, fy, cx, cy as floats, for the kernels."""
    return (float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
            float(intrinsics.cy))


_CUBE = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1)
                  for k in (-1, 1)], float)
"""The corners of the cube [-1, 1]^3."""


def _box_pixels(centre, size, camera_pose_world, intrinsics, width,
                height):
    """Pixels of an axis-aligned box's silhouette (the convex hull of its
    projected corners; ``projection_kernels.box_silhouette``)."""
    pose = np.asarray(camera_pose_world, float)
    return kernels.box_silhouette(np.asarray(centre, float), np.asarray(size, float), _CUBE, pose[:3, 3],
                                  pose[:3, :3], *_camera_constants(intrinsics), width, height)


@dc.dataclass(frozen=True)
class ArmParts:
    """Arm links (capsules) and palms (boxes) as one image sees them,
    stacked for batched ray tests, each with its pixel box (u0, v0, u1,
    v1) and the nearest a camera ray can meet it."""

    starts: np.ndarray
    ends: np.ndarray
    radii: np.ndarray
    link_boxes: np.ndarray
    link_nearest: np.ndarray
    palm_poses: np.ndarray
    palm_half_sizes: np.ndarray
    palm_boxes: np.ndarray
    palm_nearest: np.ndarray

    @staticmethod
    def of(occluders, camera_pose_world, intrinsics, width,
           height) -> "ArmParts":
        """The parts of every (ArmOccluder, q_arm) in ``occluders`` that
        can appear in the image (those wholly outside the view are left
        out), with their bounds (``projection_kernels.arm_part_bounds``)."""
        if not occluders:
            return _NO_PARTS
        geometries = [(np.array(segments), palm) for segments, palm in
                      (arm.geometry(q_arm) for arm, q_arm in occluders)]
        starts = np.concatenate([segments[:, 0] for segments, _ in geometries])
        ends = np.concatenate([segments[:, 1] for segments, _ in geometries])
        radii = np.concatenate([np.full(len(segments), arm.radius) for (segments, _), (arm, _) in
                                zip(geometries, occluders)])
        palm_poses = np.array([palm for _, palm in geometries])
        palm_half_sizes = np.array([arm.half_palm for arm, _ in occluders])
        pose = np.asarray(camera_pose_world, float)
        link_outside, link_boxes, link_nearest, palm_outside, palm_boxes, palm_nearest = kernels.arm_part_bounds(
            starts, ends, radii, palm_poses, palm_half_sizes, _CUBE, pose[:3, 3], pose[:3, :3],
            *_camera_constants(intrinsics), width, height)
        links, palms = ~link_outside, ~palm_outside
        return ArmParts(
            starts=starts[links], ends=ends[links], radii=radii[links], link_boxes=link_boxes[links],
            link_nearest=link_nearest[links], palm_poses=palm_poses[palms],
            palm_half_sizes=palm_half_sizes[palms], palm_boxes=palm_boxes[palms],
            palm_nearest=palm_nearest[palms])

    def hidden(self, u, v, depth, camera_pose_world, intrinsics):
        """Which pixels (u, v) of entities at ``depth`` (per pixel) a part
        hides: a ray meets it nearer than the entity. A pixel outside a
        part's pixel box, or nearer than the part can be, is not tested
        against it; a pixel no part can hide casts no ray
        (``projection_kernels.hidden_pixels``)."""
        pose = np.asarray(camera_pose_world, float)
        return kernels.hidden_pixels(
            u, v, depth, pose[:3, 3], pose[:3, :3], *_camera_constants(intrinsics), self.starts, self.ends,
            self.radii, self.link_boxes, self.link_nearest, self.palm_poses, self.palm_half_sizes, self.palm_boxes,
            self.palm_nearest)


_NO_PARTS = ArmParts(
    starts=np.empty((0, 3)), ends=np.empty((0, 3)), radii=np.empty(0), link_boxes=np.empty((0, 4)),
    link_nearest=np.empty(0), palm_poses=np.empty((0, 4, 4)), palm_half_sizes=np.empty((0, 3)),
    palm_boxes=np.empty((0, 4)), palm_nearest=np.empty(0))
"""No arm in the scene."""


class ArmOccluder:
    """One arm's geometry as the camera sees it: the links of the iKin
    chain as capsules, the palm as a box (as in ``humanoid_model``)."""

    def __init__(self, side, link_radius, palm_size, palm_offset):
        self._side = side
        self._rows = ik.TORSO_ROWS + ik.arm_rows(side)
        self.radius = link_radius
        self.half_palm = np.asarray(palm_size, float) / 2
        self._palm_offset = np.asarray(palm_offset, float)

    def geometry(self, q_arm):
        """The link segments (list of (a, b)) and the palm box pose, world
        frame, for 7 arm angles."""
        q = np.concatenate([np.zeros(3), q_arm])
        pose, origins = ik.H0_ROOT, []
        for row, qi in zip(self._rows, q):
            pose = pose @ ik.dh_transform(row, qi)
            origins.append((ik.X_WORLD_ROOT @ pose)[:3, 3])
        palm = ik.X_WORLD_ROOT @ pose  # the chain's last frame is the palm
        palm_box = palm.copy()
        palm_box[:3, 3] = palm[:3, :3] @ self._palm_offset + palm[:3, 3]
        segments = list(zip(origins[2:-1], origins[3:]))
        return segments, palm_box


def project_entities(*, camera_pose_world, intrinsics, width, height,
                     spheres=(), boxes=(), occluders=()) -> tuple:
    """Detections of the entities the camera at ``camera_pose_world``
    would see, sorted by entity id.

    ``spheres``: (entity_id, centre, radius); ``boxes``: (entity_id,
    centre, size); ``occluders``: (ArmOccluder, q_arm).
    """
    origin = np.asarray(camera_pose_world, float)[:3, 3]
    shapes = [(i, c, _sphere_pixels(np.asarray(c, float), r,
                                    camera_pose_world, intrinsics, width,
                                    height)) for i, c, r in spheres]
    shapes += [(i, c, _box_pixels(c, s, camera_pose_world, intrinsics,
                                  width, height)) for i, c, s in boxes]
    shapes = sorted((s for s in shapes if len(s[2][0])), key=lambda s: s[0])
    if not shapes:
        return ()
    counts = [len(u) for _, _, (u, _) in shapes]
    u = np.concatenate([u for _, _, (u, _) in shapes])
    v = np.concatenate([v for _, _, (_, v) in shapes])
    depth = np.repeat([np.linalg.norm(np.asarray(c, float) - origin)
                       for _, c, _ in shapes], counts)
    hidden = ArmParts.of(occluders, camera_pose_world, intrinsics, width, height).hidden(
        u, v, depth, camera_pose_world, intrinsics)
    blobs = kernels.visible_blobs(u, v, depth, np.array(counts), hidden, width, height)
    return tuple(Detection(int(entity_id), int(count), (float(u_mean), float(v_mean)), bool(border))
                 for (entity_id, _, _), count, u_mean, v_mean, border in zip(shapes, *blobs) if count)


def box_seen_whole(*, camera_pose_world, intrinsics, width, height, centre, size) -> bool:
    """Whether a box at ``centre`` (``size``: its extent), nothing in
    front of it, would be detected clear of the image border by the camera
    at ``camera_pose_world``: whether a view holds it whole, as the
    Triangulator needs its blob."""
    detections = project_entities(camera_pose_world=camera_pose_world, intrinsics=intrinsics, width=width,
                                  height=height, boxes=[(0, np.asarray(centre, float), size)])
    return bool(detections) and not detections[0].touches_border
