"""Compiled inner loops of the projection detector's arm test
(``projection.ArmParts.hidden``).

Which silhouette pixels an arm hides is, per pixel, a few box tests and
then a ray test against each link (a capsule) and palm (a box) it may
meet. As numpy expressions that is a (pixels x parts) candidate matrix and
a dozen passes over the candidate pairs; here each pixel is one loop over
the parts. Every operation is the numpy expression's own, in the same
order and in float64, with no fast-math flags, so the results are the same
to the bit (``tests/test_projection_kernels.py`` checks each kernel
against the numpy code it replaced, over random inputs and edge cases).
The ray directions stay a numpy call (``projection._rays``): they are one
matrix product, which numpy hands to BLAS.
"""

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _in_box(u, v, depth, box, nearest) -> bool:
    """Pixel (u, v) at ``depth`` lies in the pixel box (u0, v0, u1, v1) and
    beyond the part's nearest point."""
    return (u >= box[0]) & (v >= box[1]) & (u <= box[2]) & (v <= box[3]) & (depth > nearest)


@numba.njit(cache=True)
def may_be_hidden(u, v, depth, link_boxes, link_nearest, palm_boxes, palm_nearest):
    """(P,) whether any link's or palm's pixel box holds pixel p and the
    part can be nearer than the pixel's entity."""
    out = np.zeros(len(u), np.bool_)
    for p in range(len(u)):
        for c in range(len(link_nearest)):
            if _in_box(u[p], v[p], depth[p], link_boxes[c], link_nearest[c]):
                out[p] = True
                break
        if out[p]:
            continue
        for c in range(len(palm_nearest)):
            if _in_box(u[p], v[p], depth[p], palm_boxes[c], palm_nearest[c]):
                out[p] = True
                break
    return out


@numba.njit(cache=True)
def _clip(x, low, high):
    """``np.clip`` of one value (a NaN stays NaN)."""
    if x < low:
        x = low
    if x > high:
        x = high
    return x


@numba.njit(cache=True)
def _dot(x, y):
    """x . y for 3-vectors, summed in the order numpy's ``einsum("ij,ij->i")``
    sums a row of three (its SIMD pairs: (x0 y0 + x2 y2) + x1 y1), so the
    distances are the numpy code's to the bit."""
    return (x[0] * y[0] + x[2] * y[2]) + x[1] * y[1]


@numba.njit(cache=True)
def ray_capsule_distance(origin, ray, a, b, max_range):
    """Smallest distance between the ray from ``origin`` (up to
    ``max_range``) and the segment a-b, with the ray parameter there:
    ``projection._ray_capsule_distance`` for one pair."""
    d = b - a
    w = origin - a
    dd, rd, wd, wr = _dot(d, d), _dot(ray, d), _dot(w, d), _dot(ray, w)
    denom = max(dd - rd * rd, 1e-12)
    s = _clip((rd * wd - dd * wr) / denom, 0.0, max_range)
    t = _clip((wd + s * rd) / max(dd, 1e-12), 0.0, 1.0)
    s = _clip(t * rd - wr, 0.0, max_range)
    closest = w + s * ray - t * d
    return math.sqrt(_dot(closest, closest)), s


@numba.njit(cache=True, error_model="numpy")
def ray_box_entry(local_origin, ray, rotation, half_size):
    """Entry distance of the ray into an oriented box, +inf where it misses:
    ``projection._ray_box_hit`` for one pair. ``local_origin`` is the ray's
    origin in the box frame; NaNs of a ray parallel to a face are skipped
    as ``np.nanmax``/``np.nanmin`` skip them."""
    near, far = np.nan, np.nan
    for i in range(3):
        local_ray = ray[0] * rotation[0, i] + ray[1] * rotation[1, i] + ray[2] * rotation[2, i]
        t1 = (-half_size[i] - local_origin[i]) / local_ray
        t2 = (half_size[i] - local_origin[i]) / local_ray
        low = np.nan if (t1 != t1 or t2 != t2) else min(t1, t2)
        high = np.nan if (t1 != t1 or t2 != t2) else max(t1, t2)
        if low == low and not (near >= low):
            near = low
        if high == high and not (far <= high):
            far = high
    if far >= near and far > 0:
        return max(near, 0.0)
    return np.inf


@numba.njit(cache=True)
def rays_hit_parts(origin, rays, u, v, depth, starts, ends, radii, link_boxes, link_nearest, palm_poses,
                   palm_half_sizes, palm_boxes, palm_nearest):
    """(P,) whether each pixel's ray meets a link or a palm nearer than its
    entity, testing only the parts whose pixel box holds it and that can
    be nearer."""
    palm_origins = np.empty((len(palm_nearest), 3))
    for k in range(len(palm_nearest)):
        offset = origin - palm_poses[k, :3, 3]
        for i in range(3):
            palm_origins[k, i] = (offset[0] * palm_poses[k, 0, i] + offset[1] * palm_poses[k, 1, i]
                                  + offset[2] * palm_poses[k, 2, i])
    hidden = np.zeros(len(u), np.bool_)
    for p in range(len(u)):
        for c in range(len(link_nearest)):
            if _in_box(u[p], v[p], depth[p], link_boxes[c], link_nearest[c]):
                distance, s = ray_capsule_distance(origin, rays[p], starts[c], ends[c], depth[p])
                if distance <= radii[c] and s < depth[p]:
                    hidden[p] = True
                    break
        if hidden[p]:
            continue
        for k in range(len(palm_nearest)):
            if _in_box(u[p], v[p], depth[p], palm_boxes[k], palm_nearest[k]):
                if ray_box_entry(palm_origins[k], rays[p], palm_poses[k, :3, :3], palm_half_sizes[k]) < depth[p]:
                    hidden[p] = True
                    break
    return hidden
