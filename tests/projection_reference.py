"""The projection detector's arm test as plain numpy (the code that
``perception.projection_kernels`` replaced), the reference its compiled
loops are checked against."""

import numpy as np

from gazedrake.perception.projection import _rays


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


def sphere_pixels(centre, radius, camera_pose_world, intrinsics, width,
                  height):
    """``projection._sphere_pixels`` in numpy: the rays of the whole pixel
    box, then one matrix product with the cone's axis."""
    from gazedrake.perception.projection import _project

    uv, depth = _project(centre[None], camera_pose_world, intrinsics)
    offset = centre - camera_pose_world[:3, 3]
    distance = np.linalg.norm(offset)
    if depth[0] <= radius or distance <= radius:
        return np.empty(0), np.empty(0)
    radius_px = intrinsics.fy * radius / np.sqrt(distance**2 - radius**2)
    stretch = (distance / depth[0]) ** 2
    half = radius_px * stretch + 1.0
    u, v = _pixel_box(uv[0] - half, uv[0] + half, width, height)
    if len(u) == 0:
        return u, v
    cos_cone = np.sqrt(1.0 - (radius / distance) ** 2)
    rays = _rays(u, v, camera_pose_world, intrinsics)
    inside = rays @ (offset / distance) >= cos_cone
    return u[inside], v[inside]


def box_pixels(centre, size, camera_pose_world, intrinsics, width, height):
    """``projection._box_pixels`` in numpy, with the hull from Qhull
    (``scipy.spatial.ConvexHull``), as before the monotone chain and the
    compiled pixel test."""
    from scipy.spatial import ConvexHull

    from gazedrake.perception.projection import _box_corners, _project

    uv, depth = _project(_box_corners(centre, size), camera_pose_world, intrinsics)
    if np.any(depth <= 1e-3):
        return np.empty(0), np.empty(0)
    u, v = _pixel_box(uv.min(axis=0), uv.max(axis=0), width, height)
    if len(u) == 0:
        return u, v
    equations = ConvexHull(uv).equations
    inside = np.all(equations[:, 0, None] * u + equations[:, 1, None] * v + equations[:, 2, None] <= 1e-9, axis=0)
    return u[inside], v[inside]
