"""The projection detector's per-pixel work as plain numpy (the code that
``perception.projection_kernels`` replaced), the reference its compiled
loops are checked against."""

import numpy as np

from gazedrake.perception.detection import projection
from gazedrake.perception.detection import projection_kernels as kernels
from gazedrake.perception.detection.projection import _CUBE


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


def _rays(u, v, camera_pose_world, intrinsics):
    """Unit world directions of the camera rays through pixels (u, v)."""
    local = np.stack([(u - intrinsics.cx) / intrinsics.fx,
                      (v - intrinsics.cy) / intrinsics.fy,
                      np.ones_like(u)], axis=1)
    rays = local @ np.asarray(camera_pose_world)[:3, :3].T
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def _ray_capsule_distance(origin, rays, a, b, max_range):
    """Smallest distance between each ray (from ``origin``, up to its
    ``max_range``) and the segment a-b of the same row ((N, 3) rays and
    ends), with the ray parameter there."""
    d = b - a
    w = origin - a
    dd, rd = np.einsum("ij,ij->i", d, d), np.einsum("ij,ij->i", rays, d)
    wd, wr = np.einsum("ij,ij->i", w, d), np.einsum("ij,ij->i", rays, w)
    # closest points of origin + s r (s in [0, R]) and a + t d (t in [0, 1])
    denom = np.maximum(dd - rd**2, 1e-12)
    s = np.clip((rd * wd - dd * wr) / denom, 0.0, max_range)
    t = np.clip((wd + s * rd) / np.maximum(dd, 1e-12), 0.0, 1.0)
    s = np.clip(t * rd - wr, 0.0, max_range)
    closest = w + s[:, None] * rays - t[:, None] * d  # origin + s r - (a + t d)
    return np.sqrt(np.einsum("ij,ij->i", closest, closest)), s


def _ray_box_hit(origin, rays, poses, half_sizes):
    """Entry distance of each ray (P) into each oriented box (K poses
    4x4, the boxes centred on them), +inf where it misses; (P, K)."""
    rotations = poses[:, :3, :3]
    local_origin = np.einsum("kj,kji->ki", origin - poses[:, :3, 3],
                             rotations)
    local_rays = np.einsum("pj,kji->pki", rays, rotations)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half_sizes - local_origin) / local_rays
        t2 = (half_sizes - local_origin) / local_rays
    near = np.nanmax(np.minimum(t1, t2), axis=2)
    far = np.nanmin(np.maximum(t1, t2), axis=2)
    return np.where((far >= near) & (far > 0), np.maximum(near, 0), np.inf)



def _candidates(u, v, depth, boxes, nearest) -> np.ndarray:
    """(P, C): pixel p lies in part c's pixel box and beyond its nearest
    point."""
    return ((u[:, None] >= boxes[:, 0]) & (v[:, None] >= boxes[:, 1])
            & (u[:, None] <= boxes[:, 2]) & (v[:, None] <= boxes[:, 3])
            & (depth[:, None] > nearest))


def hidden(parts, u, v, depth, camera_pose_world, intrinsics):
    """``ArmParts.hidden`` in numpy: a (pixels x parts) candidate matrix,
    then every candidate pair's ray test at once."""
    links = _candidates(u, v, depth, parts.link_boxes, parts.link_nearest)
    palms = _candidates(u, v, depth, parts.palm_boxes, parts.palm_nearest)
    hidden = np.zeros(len(u), bool)
    rows = np.flatnonzero(links.any(axis=1) | palms.any(axis=1))
    if len(rows) == 0:
        return hidden
    origin = np.asarray(camera_pose_world)[:3, 3]
    rays = _rays(u[rows], v[rows], camera_pose_world, intrinsics)
    reach = depth[rows]
    pixel, link = np.nonzero(links[rows])
    distance, s = _ray_capsule_distance(origin, rays[pixel], parts.starts[link], parts.ends[link], reach[pixel])
    hit = (distance <= parts.radii[link]) & (s < reach[pixel])
    hidden[rows[pixel[hit]]] = True
    near_palm = np.flatnonzero(palms[rows].any(axis=1))
    entry = _ray_box_hit(origin, rays[near_palm], parts.palm_poses, parts.palm_half_sizes)
    hidden[rows[near_palm]] |= (palms[rows[near_palm]] & (entry < reach[near_palm, None])).any(axis=1)
    return hidden


def _pixel_box(lower_uv, upper_uv, width, height):
    """The pixel centres of the box [lower, upper] clipped to the image, as
    flat (u, v) arrays."""
    u0, v0 = np.maximum(np.ceil(lower_uv), 0).astype(int)
    u1, v1 = np.minimum(np.floor(upper_uv), [width - 1, height - 1]
                        ).astype(int)
    if u1 < u0 or v1 < v0:
        return np.empty(0), np.empty(0)
    v, u = np.mgrid[v0:v1 + 1, u0:u1 + 1]
    return u.ravel().astype(float), v.ravel().astype(float)


def sphere_cone(centre, radius, camera_pose_world, intrinsics):
    """``projection._sphere_cone`` in numpy: projected centre, pixel box
    half side, cone axis and cosine (None: not wholly in front)."""
    uv, depth = _project(centre[None], camera_pose_world, intrinsics)
    offset = centre - camera_pose_world[:3, 3]
    distance = np.linalg.norm(offset)
    if depth[0] <= radius or distance <= radius:
        return None
    radius_px = intrinsics.fy * radius / np.sqrt(distance**2 - radius**2)
    stretch = (distance / depth[0]) ** 2
    half = radius_px * stretch + 1.0
    cos_cone = np.sqrt(1.0 - (radius / distance) ** 2)
    return uv[0, 0], uv[0, 1], half, tuple(offset / distance), cos_cone


def sphere_pixels(centre, radius, camera_pose_world, intrinsics, width,
                  height, slack=0.0):
    """``projection._sphere_pixels`` in numpy: the rays of the whole pixel
    box, then one matrix product with the cone's axis; ``slack`` widens
    (positive) or narrows the cone's cosine test."""
    cone = sphere_cone(centre, radius, camera_pose_world, intrinsics)
    if cone is None:
        return np.empty(0), np.empty(0)
    u_centre, v_centre, half, axis, cos_cone = cone
    u, v = _pixel_box(np.array([u_centre, v_centre]) - half, np.array([u_centre, v_centre]) + half, width, height)
    if len(u) == 0:
        return u, v
    rays = _rays(u, v, camera_pose_world, intrinsics)
    inside = rays @ np.array(axis) >= cos_cone - slack
    return u[inside], v[inside]


def box_pixels(centre, size, camera_pose_world, intrinsics, width, height, slack=0.0):
    """``projection._box_pixels`` in numpy, with the hull from Qhull
    (``scipy.spatial.ConvexHull``), as before the monotone chain and the
    compiled pixel test; ``slack`` (pixels) grows (positive) or shrinks
    the hull."""
    from scipy.spatial import ConvexHull

    uv, depth = _project(_box_corners(centre, size), camera_pose_world, intrinsics)
    if np.any(depth <= 1e-3):
        return np.empty(0), np.empty(0)
    u, v = _pixel_box(uv.min(axis=0), uv.max(axis=0), width, height)
    if len(u) == 0:
        return u, v
    equations = ConvexHull(uv).equations
    inside = np.all(equations[:, 0, None] * u + equations[:, 1, None] * v + equations[:, 2, None] <= 1e-9 + slack,
                    axis=0)
    return u[inside], v[inside]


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


def arm_parts(occluders, camera_pose_world, intrinsics, width, height):
    """``ArmParts.of`` in numpy: the parts of every (ArmOccluder, q_arm)
    in ``occluders`` that can appear in the image, with their bounds."""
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
    return projection.ArmParts(
        starts=links[0], ends=links[1], radii=links[2],
        link_boxes=links[3], link_nearest=links[4],
        palm_poses=np.reshape(palms[0], (-1, 4, 4)),
        palm_half_sizes=np.reshape(palms[1], (-1, 3)),
        palm_boxes=np.reshape(palms[2], (-1, 4)),
        palm_nearest=np.asarray(palms[3], float))


def _in_front(u, v, depth, width) -> np.ndarray:
    """Whether each silhouette pixel (u, v) at ``depth`` is the nearest of
    all the silhouettes that cover that pixel (ties: the first listed)."""
    order = np.argsort(depth, kind="stable")
    pixel = (v * width + u).astype(np.int64)[order]
    _, first = np.unique(pixel, return_index=True)
    front = np.zeros(len(u), bool)
    front[order[first]] = True
    return front


def visible_blobs(u, v, depth, counts, hidden, width, height):
    """``projection_kernels.visible_blobs`` in numpy (the per-entity loop
    ``project_entities`` had): seen pixel counts, mean u and v, border."""
    seen = _in_front(u, v, depth, width) & ~hidden
    blobs = []
    for u_entity, v_entity, seen_entity in zip(*(np.split(a, np.cumsum(counts)[:-1]) for a in (u, v, seen))):
        u_seen, v_seen = u_entity[seen_entity], v_entity[seen_entity]
        if len(u_seen) == 0:
            blobs.append((0, 0.0, 0.0, False))
            continue
        border = bool(np.any((u_seen == 0) | (v_seen == 0) | (u_seen == width - 1) | (v_seen == height - 1)))
        blobs.append((len(u_seen), float(u_seen.mean()), float(v_seen.mean()), border))
    return blobs


def _box_corners(centre, size):
    return np.asarray(centre, float) + 0.5 * _CUBE * np.asarray(size, float)


def box_pixels_by_chain(centre, size, camera_pose_world, intrinsics, width,
                        height, slack=0.0):
    """``projection._box_pixels`` as numpy and Python had it: the corners
    projected by numpy, the monotone chain in Python
    (``_hull_equations``), the pixel test compiled; ``slack`` (pixels)
    grows (positive) or shrinks the hull."""
    uv, depth = _project(_box_corners(centre, size), camera_pose_world,
                         intrinsics)
    if np.any(depth <= 1e-3):
        return np.empty(0), np.empty(0)
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    if u1 < 0 or v1 < 0 or u0 > width - 1 or v0 > height - 1:   # wholly outside the image
        return np.empty(0), np.empty(0)
    equations = _hull_equations(uv)
    equations[:, 2] -= slack
    return kernels.hull_silhouette(u0 - abs(slack), v0 - abs(slack), u1 + abs(slack), v1 + abs(slack), equations,
                                   width, height)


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
