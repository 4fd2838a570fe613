"""The paper's own detection (section II-D-3), without rendering (plain
numpy).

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

import numpy as np

from gazedrake.perception import projection_kernels as kernels
from gazedrake.perception.detection import Detection
from gazedrake.robot import icub_kinematics as ik


def _project(points_world, camera_pose_world, intrinsics):
    """(N, 3) world points -> (N, 2) pixels and (N,) depths along the
    optical axis."""
    pose = np.asarray(camera_pose_world, float)
    local = (np.asarray(points_world, float) - pose[:3, 3]) @ pose[:3, :3]
    depth = local[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([intrinsics.fx * local[:, 0] / depth + intrinsics.cx,
                       intrinsics.fy * local[:, 1] / depth + intrinsics.cy],
                      axis=1)
    return uv, depth


def _sphere_pixels(centre, radius, camera_pose_world, intrinsics, width,
                   height):
    """Pixels of a sphere's silhouette: those whose ray lies inside the
    cone tangent to the sphere (an ellipse off the optical axis, as in a
    render), tested over the pixel box that holds the ellipse
    (``projection_kernels.sphere_silhouette``)."""
    uv, depth = _project(centre[None], camera_pose_world, intrinsics)
    offset = centre - camera_pose_world[:3, 3]
    distance = np.linalg.norm(offset)
    if depth[0] <= radius or distance <= radius:
        return np.empty(0), np.empty(0)
    radius_px = intrinsics.fy * radius / np.sqrt(distance**2 - radius**2)
    stretch = (distance / depth[0]) ** 2  # the ellipse's long axis
    half = radius_px * stretch + 1.0
    cos_cone = np.sqrt(1.0 - (radius / distance) ** 2)
    (u, v), = uv
    return kernels.sphere_silhouette(u - half, v - half, u + half, v + half, offset / distance, cos_cone,
                                     camera_pose_world[:3, :3], *_camera_constants(intrinsics), width, height)


def _camera_constants(intrinsics):
    """fx, fy, cx, cy as floats, for the kernels."""
    return (float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
            float(intrinsics.cy))


_CUBE = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1)
                  for k in (-1, 1)], float)
"""The corners of the cube [-1, 1]^3."""


def _box_corners(centre, size):
    return np.asarray(centre, float) + 0.5 * _CUBE * np.asarray(size, float)


def _box_pixels(centre, size, camera_pose_world, intrinsics, width,
                height):
    """Pixels of an axis-aligned box's silhouette (the convex hull of its
    projected corners; ``projection_kernels.hull_silhouette``)."""
    uv, depth = _project(_box_corners(centre, size), camera_pose_world,
                         intrinsics)
    if np.any(depth <= 1e-3):
        return np.empty(0), np.empty(0)
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    if u1 < 0 or v1 < 0 or u0 > width - 1 or v0 > height - 1:   # wholly outside the image
        return np.empty(0), np.empty(0)
    return kernels.hull_silhouette(u0, v0, u1, v1, _hull_equations(uv), width, height)


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull_equations(points) -> np.ndarray:
    """(E, 3) edges (n_u, n_v, offset) of the convex hull of a few 2-D
    points, n the outward unit normal: a point x is inside where
    n . x + offset <= 0 (the form of ``scipy.spatial.ConvexHull``'s
    ``equations``). Andrew's monotone chain: for the eight corners of a box
    a few Python steps, against a Qhull call's hundreds of microseconds."""
    ordered = sorted(set(map(tuple, np.asarray(points, float).tolist())))
    lower, upper = [], []
    for point in ordered:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], point) <= 0:
            lower.pop()
        lower.append(point)
    for point in reversed(ordered):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], point) <= 0:
            upper.pop()
        upper.append(point)
    corners = np.array(lower[:-1] + upper[:-1])      # counter-clockwise
    edges = np.roll(corners, -1, axis=0) - corners
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return np.column_stack([normals, -np.einsum("ij,ij->i", normals, corners)])


def _rays(u, v, camera_pose_world, intrinsics):
    """Unit world directions of the camera rays through pixels (u, v)."""
    local = np.stack([(u - intrinsics.cx) / intrinsics.fx,
                      (v - intrinsics.cy) / intrinsics.fy,
                      np.ones_like(u)], axis=1)
    rays = local @ np.asarray(camera_pose_world)[:3, :3].T
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def _corner_boxes(corners_world, camera_pose_world, intrinsics):
    """(N, 4) pixel boxes (u0, v0, u1, v1) that the projections of each of
    N sets of corners ((N, M, 3)) span, with a pixel's margin; unbounded
    for a set with a corner near or behind the camera (a part there is
    never culled by its box)."""
    n, m, _ = corners_world.shape
    uv, depth = _project(corners_world.reshape(-1, 3), camera_pose_world,
                         intrinsics)
    uv, depth = uv.reshape(n, m, 2), depth.reshape(n, m)
    boxes = np.concatenate([uv.min(axis=1) - 1.0, uv.max(axis=1) + 1.0],
                           axis=1)
    boxes[np.any(depth <= 1e-3, axis=1)] = _NEVER_CULLED
    return boxes


_NEVER_CULLED = np.array([-np.inf, -np.inf, np.inf, np.inf])


def _capsule_corners(a, b, radius, camera_pose_world):
    """(N, 16, 3): corners of the camera-axis-aligned cubes around each
    capsule's end spheres; their projections' hull holds its image."""
    offsets = radius * _CUBE @ np.asarray(camera_pose_world)[:3, :3].T
    return np.concatenate([a[:, None] + offsets, b[:, None] + offsets],
                          axis=1)


def _point_segment_distances(point, a, b) -> np.ndarray:
    """Distance from ``point`` to each segment a-b ((N, 3) ends)."""
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, d)
                / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(point - (a + t[:, None] * d), axis=1)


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
        out)."""
        origin = np.asarray(camera_pose_world)[:3, 3]
        outside = _FrustumTest(camera_pose_world, intrinsics, width, height)
        links, palms = [], []
        for arm, q_arm in occluders:
            segments, palm_pose = arm.geometry(q_arm)
            a, b = np.array(segments).transpose(1, 0, 2)
            keep = ~outside(np.stack([a, b], axis=1), arm.radius)
            a, b = a[keep], b[keep]
            links.append((a, b, np.full(len(a), arm.radius), _corner_boxes(
                _capsule_corners(a, b, arm.radius, camera_pose_world),
                camera_pose_world, intrinsics),
                _point_segment_distances(origin, a, b) - arm.radius))
            corners = palm_pose[:3, 3] + (
                _CUBE * arm.half_palm) @ palm_pose[:3, :3].T
            if not outside(corners[None], 0.0)[0]:
                palms.append((palm_pose, arm.half_palm, _corner_boxes(
                    corners[None], camera_pose_world, intrinsics)[0],
                    np.linalg.norm(palm_pose[:3, 3] - origin)
                    - np.linalg.norm(arm.half_palm)))
        links = [np.concatenate(column) for column in zip(*links)] or [
            np.empty((0, 3)), np.empty((0, 3)), np.empty(0),
            np.empty((0, 4)), np.empty(0)]
        palms = list(zip(*palms)) or [()] * 4
        return ArmParts(
            starts=links[0], ends=links[1], radii=links[2],
            link_boxes=links[3], link_nearest=links[4],
            palm_poses=np.reshape(palms[0], (-1, 4, 4)),
            palm_half_sizes=np.reshape(palms[1], (-1, 3)),
            palm_boxes=np.reshape(palms[2], (-1, 4)),
            palm_nearest=np.asarray(palms[3], float))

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


class _FrustumTest:
    """Whether points, grown by a radius, lie wholly beyond one side of
    the view: the image's four side planes through the camera centre (a
    pixel beyond each edge) and the camera plane. A convex part whose
    points all do is met by no pixel's ray."""

    def __init__(self, camera_pose_world, intrinsics, width, height):
        pose = np.asarray(camera_pose_world, float)
        self._origin, self._rotation = pose[:3, 3], pose[:3, :3]
        fx, fy, cx, cy = (intrinsics.fx, intrinsics.fy, intrinsics.cx,
                          intrinsics.cy)
        normals = np.array([[-fx, 0.0, -(cx + 1.0)],      # u < -1
                            [fx, 0.0, -(width - cx)],     # u > width
                            [0.0, -fy, -(cy + 1.0)],      # v < -1
                            [0.0, fy, -(height - cy)],    # v > height
                            [0.0, 0.0, -1.0]])            # behind
        self._normals = normals / np.linalg.norm(normals, axis=1,
                                                 keepdims=True)

    def __call__(self, points_world, radius) -> np.ndarray:
        """For (N, M, 3) sets of points: whether each set lies beyond one
        plane by more than ``radius``."""
        local = (points_world - self._origin) @ self._rotation
        beyond = local @ self._normals.T > radius
        return np.any(np.all(beyond, axis=1), axis=1)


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


def _in_front(u, v, depth, width) -> np.ndarray:
    """Whether each silhouette pixel (u, v) at ``depth`` is the nearest of
    all the silhouettes that cover that pixel (ties: the first listed)."""
    order = np.argsort(depth, kind="stable")
    pixel = (v * width + u).astype(np.int64)[order]
    _, first = np.unique(pixel, return_index=True)
    front = np.zeros(len(u), bool)
    front[order[first]] = True
    return front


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
    seen = _in_front(u, v, depth, width) & ~ArmParts.of(
        occluders, camera_pose_world, intrinsics, width, height).hidden(
        u, v, depth, camera_pose_world, intrinsics)
    detections = []
    for (entity_id, _, _), u_entity, v_entity, seen_entity in zip(
            shapes, *(np.split(a, np.cumsum(counts)[:-1])
                      for a in (u, v, seen))):
        u_seen, v_seen = u_entity[seen_entity], v_entity[seen_entity]
        if len(u_seen) == 0:
            continue
        border = bool(np.any((u_seen == 0) | (v_seen == 0)
                             | (u_seen == width - 1) | (v_seen == height - 1)))
        detections.append(Detection(int(entity_id), int(len(u_seen)),
                                    (float(u_seen.mean()), float(v_seen.mean())),
                                    border))
    return tuple(detections)


def box_seen_whole(*, camera_pose_world, intrinsics, width, height, centre, size) -> bool:
    """Whether a box at ``centre`` (``size``: its extent), nothing in
    front of it, would be detected clear of the image border by the camera
    at ``camera_pose_world``: whether a view holds it whole, as the
    Triangulator needs its blob."""
    detections = project_entities(camera_pose_world=camera_pose_world, intrinsics=intrinsics, width=width,
                                  height=height, boxes=[(0, np.asarray(centre, float), size)])
    return bool(detections) and not detections[0].touches_border
