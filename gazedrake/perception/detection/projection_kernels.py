"""Compiled per-pixel loops of the projection detector: the silhouettes of
spheres and boxes (``projection._sphere_pixels``, ``_box_pixels``) and the
arm test (``projection.ArmParts.hidden``).

A silhouette is a pixel box's pixels tested one by one (a sphere's by its
camera ray against the tangent cone, a box's against its hull's edges);
which of them an arm hides is, per pixel, a few box tests and then a ray
test against each link (a capsule) and palm (a box) it may meet. As numpy
expressions these were a dozen passes over arrays of a few thousand pixels
(or pixel-part pairs) each, with their temporaries; here each pixel is one
loop of plain float64 arithmetic (no fast-math flags; a three-term dot
product is summed in index order, :func:`_dot3`).
``tests/test_projection_kernels.py`` checks each kernel against the numpy
code it replaced (``tests/projection_reference.py``): numbers within a
relative 1e-12, and pixel sets the same but for pixels whose test lies
within rounding of its threshold (a pixel on a cone's or an edge's very
boundary may fall either way).
"""

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _dot3(x0, x1, x2, y0, y1, y2):
    """x . y of two 3-vectors given by their components, summed in order."""
    return x0 * y0 + x1 * y1 + x2 * y2


@numba.njit(cache=True)
def _camera_ray(u, v, rotation, fx, fy, cx, cy):
    """Unit world direction of the camera ray through pixel (u, v): the
    camera-frame direction (x, y, 1) turned by ``rotation``, normalised."""
    x, y = (u - cx) / fx, (v - cy) / fy
    r0 = _dot3(x, y, 1.0, rotation[0, 0], rotation[0, 1], rotation[0, 2])
    r1 = _dot3(x, y, 1.0, rotation[1, 0], rotation[1, 1], rotation[1, 2])
    r2 = _dot3(x, y, 1.0, rotation[2, 0], rotation[2, 1], rotation[2, 2])
    norm = math.sqrt(_dot3(r0, r1, r2, r0, r1, r2))
    return r0 / norm, r1 / norm, r2 / norm


@numba.njit(cache=True)
def _pixel_range(low, high, size):
    """First and last pixel centre in [low, high] and in [0, size - 1]
    (the numpy code's ceil and floor, clipped, along one axis; first >
    last where none)."""
    first = max(math.ceil(low), 0.0)
    last = min(math.floor(high), size - 1.0)
    if last < first:
        return 0, -1
    return int(first), int(last)


@numba.njit(cache=True)
def sphere_silhouette(lower_u, lower_v, upper_u, upper_v, axis_x, axis_y, axis_z, cos_cone, rotation, fx, fy, cx,
                      cy, width, height):
    """Pixels (u, v) of the box [lower, upper] in the image whose camera
    ray lies inside the cone about the unit axis (world) of half-angle cosine
    ``cos_cone``: a sphere's silhouette (``projection_reference.sphere_pixels``)."""
    u0, u1 = _pixel_range(lower_u, upper_u, width)
    v0, v1 = _pixel_range(lower_v, upper_v, height)
    n_box = max(u1 - u0 + 1, 0) * max(v1 - v0 + 1, 0)
    u_out, v_out = np.empty(n_box), np.empty(n_box)
    n = 0
    for v in range(v0, v1 + 1):
        for u in range(u0, u1 + 1):
            r0, r1, r2 = _camera_ray(float(u), float(v), rotation, fx, fy, cx, cy)
            if _dot3(r0, r1, r2, axis_x, axis_y, axis_z) >= cos_cone:
                u_out[n], v_out[n] = u, v
                n += 1
    return u_out[:n], v_out[:n]


@numba.njit(cache=True)
def hull_silhouette(lower_u, lower_v, upper_u, upper_v, equations, width, height):
    """Pixels (u, v) of the box [lower, upper] in the image inside the
    convex polygon of edges ``equations`` (rows n_u, n_v, offset: inside
    where n . x + offset <= 1e-9), as the numpy code tested them
    (``projection_reference.box_pixels``)."""
    u0, u1 = _pixel_range(lower_u, upper_u, width)
    v0, v1 = _pixel_range(lower_v, upper_v, height)
    n_box = max(u1 - u0 + 1, 0) * max(v1 - v0 + 1, 0)
    u_out, v_out = np.empty(n_box), np.empty(n_box)
    n = 0
    for v in range(v0, v1 + 1):
        for u in range(u0, u1 + 1):
            inside = True
            for e in range(len(equations)):
                if not (equations[e, 0] * u + equations[e, 1] * v + equations[e, 2] <= 1e-9):
                    inside = False
                    break
            if inside:
                u_out[n], v_out[n] = u, v
                n += 1
    return u_out[:n], v_out[:n]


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
def ray_capsule_distance(origin, ray, a, b, max_range):
    """Smallest distance between the ray from ``origin`` (up to
    ``max_range``) and the segment a-b, with the ray parameter there:
    the numpy ``_ray_capsule_distance`` (``tests/projection_reference``)
    for one pair. The vectors are
    kept as scalar components: this runs for every candidate (pixel, link)
    pair, and temporary arrays would be allocated for each."""
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    w0, w1, w2 = origin[0] - a[0], origin[1] - a[1], origin[2] - a[2]
    r0, r1, r2 = ray[0], ray[1], ray[2]
    dd, rd = _dot3(d0, d1, d2, d0, d1, d2), _dot3(r0, r1, r2, d0, d1, d2)
    wd, wr = _dot3(w0, w1, w2, d0, d1, d2), _dot3(r0, r1, r2, w0, w1, w2)
    denom = max(dd - rd * rd, 1e-12)
    s = _clip((rd * wd - dd * wr) / denom, 0.0, max_range)
    t = _clip((wd + s * rd) / max(dd, 1e-12), 0.0, 1.0)
    s = _clip(t * rd - wr, 0.0, max_range)
    c0, c1, c2 = w0 + s * r0 - t * d0, w1 + s * r1 - t * d1, w2 + s * r2 - t * d2
    return math.sqrt(_dot3(c0, c1, c2, c0, c1, c2)), s


@numba.njit(cache=True, error_model="numpy")
def ray_box_entry(local_origin, ray, rotation, half_size):
    """Entry distance of the ray into an oriented box, +inf where it misses:
    the numpy ``_ray_box_hit`` (``tests/projection_reference``) for one
    pair. ``local_origin`` is the ray's
    origin in the box frame; NaNs of a ray parallel to a face are skipped
    as ``np.nanmax``/``np.nanmin`` skip them."""
    near, far = np.nan, np.nan
    for i in range(3):
        local_ray = _dot3(ray[0], ray[1], ray[2], rotation[0, i], rotation[1, i], rotation[2, i])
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
def hidden_pixels(u, v, depth, origin, rotation, fx, fy, cx, cy, starts, ends, radii, link_boxes, link_nearest,
                  palm_poses, palm_half_sizes, palm_boxes, palm_nearest):
    """(P,) whether each pixel (u, v) of an entity at ``depth`` is hidden:
    its camera ray (from ``origin``, camera axes ``rotation``) meets a link
    or a palm nearer than the entity. Only the parts whose pixel box holds
    the pixel and that can be nearer are tested, and only the pixels some
    part may hide cast a ray (``_camera_ray``)."""
    candidates = np.flatnonzero(may_be_hidden(u, v, depth, link_boxes, link_nearest, palm_boxes, palm_nearest))
    palm_origins = np.empty((len(palm_nearest), 3))
    for k in range(len(palm_nearest)):
        offset = origin - palm_poses[k, :3, 3]
        for i in range(3):
            palm_origins[k, i] = _dot3(offset[0], offset[1], offset[2], palm_poses[k, 0, i], palm_poses[k, 1, i],
                                       palm_poses[k, 2, i])
    hidden = np.zeros(len(u), np.bool_)
    ray = np.empty(3)
    for p in candidates:
        ray[0], ray[1], ray[2] = _camera_ray(u[p], v[p], rotation, fx, fy, cx, cy)
        for c in range(len(link_nearest)):
            if _in_box(u[p], v[p], depth[p], link_boxes[c], link_nearest[c]):
                distance, s = ray_capsule_distance(origin, ray, starts[c], ends[c], depth[p])
                if distance <= radii[c] and s < depth[p]:
                    hidden[p] = True
                    break
        if hidden[p]:
            continue
        for k in range(len(palm_nearest)):
            if _in_box(u[p], v[p], depth[p], palm_boxes[k], palm_nearest[k]):
                if ray_box_entry(palm_origins[k], ray, palm_poses[k, :3, :3], palm_half_sizes[k]) < depth[p]:
                    hidden[p] = True
                    break
    return hidden


@numba.njit(cache=True)
def _view_planes(fx, fy, cx, cy, width, height):
    """(5, 3) unit normals, camera frame, of the planes through the camera
    centre a pixel beyond each image edge (u < -1, u > width, v < -1,
    v > height) and of the camera plane (behind): a point beyond one
    (positive dot) is outside the view."""
    planes = np.array([[-fx, 0.0, -(cx + 1.0)], [fx, 0.0, -(width - cx)], [0.0, -fy, -(cy + 1.0)],
                       [0.0, fy, -(height - cy)], [0.0, 0.0, -1.0]])
    for i in range(5):
        norm = math.sqrt(_dot3(planes[i, 0], planes[i, 1], planes[i, 2], planes[i, 0], planes[i, 1],
                               planes[i, 2]))
        planes[i] /= norm
    return planes


@numba.njit(cache=True)
def _corner_bounds(corners, origin, rotation, planes, margin, fx, fy, cx, cy):
    """For a convex part's corners (M, 3) (world), grown by ``margin``:
    whether they lie wholly beyond one view plane by more than the margin
    (then no pixel's ray meets the part), and the pixel box (u0, v0, u1, v1)
    their projections span, a pixel wider each side, unbounded where a
    corner is near or behind the camera."""
    beyond = np.ones(5, np.bool_)
    box = np.array([np.inf, np.inf, -np.inf, -np.inf])
    near_camera = False
    for m in range(corners.shape[0]):
        d0, d1, d2 = corners[m, 0] - origin[0], corners[m, 1] - origin[1], corners[m, 2] - origin[2]
        x = _dot3(d0, d1, d2, rotation[0, 0], rotation[1, 0], rotation[2, 0])
        y = _dot3(d0, d1, d2, rotation[0, 1], rotation[1, 1], rotation[2, 1])
        z = _dot3(d0, d1, d2, rotation[0, 2], rotation[1, 2], rotation[2, 2])
        for i in range(5):
            beyond[i] &= _dot3(x, y, z, planes[i, 0], planes[i, 1], planes[i, 2]) > margin
        if z <= 1e-3:
            near_camera = True
            continue
        u, v = fx * x / z + cx, fy * y / z + cy
        box[0], box[1] = min(box[0], u), min(box[1], v)
        box[2], box[3] = max(box[2], u), max(box[3], v)
    if near_camera:
        box[:] = np.array([-np.inf, -np.inf, np.inf, np.inf])
    else:
        box[0], box[1], box[2], box[3] = box[0] - 1.0, box[1] - 1.0, box[2] + 1.0, box[3] + 1.0
    return beyond.any(), box


@numba.njit(cache=True)
def arm_part_bounds(starts, ends, radii, palm_poses, palm_half_sizes, cube, origin, rotation, fx, fy, cx, cy, width,
                    height):
    """The culling bounds of links (capsules a-b of ``radii``) and palms
    (boxes: 4 x 4 poses, half sizes) seen from a camera at ``origin`` with
    axes ``rotation``: per part, whether it lies wholly outside the view,
    its pixel box, and the nearest a camera ray can meet it (a link: the
    distance to its segment less its radius; a palm: to its centre less
    its half diagonal). A link's box spans the camera-axis-aligned cubes
    (``cube``: the corners of [-1, 1]^3) about its end spheres, a palm's
    its corners (``projection.ArmParts.of``)."""
    planes = _view_planes(fx, fy, cx, cy, width, height)
    n_links, n_palms = len(radii), len(palm_half_sizes)
    link_outside, link_boxes, link_nearest = np.zeros(n_links, np.bool_), np.empty((n_links, 4)), np.empty(n_links)
    corners = np.empty((16, 3))
    for c in range(n_links):
        a, b, radius = starts[c], ends[c], radii[c]
        link_outside[c], _ = _corner_bounds(np.stack((a, b)), origin, rotation, planes, radius, fx, fy, cx, cy)
        for k in range(8):
            s0, s1, s2 = radius * cube[k, 0], radius * cube[k, 1], radius * cube[k, 2]
            for j in range(3):
                offset = _dot3(s0, s1, s2, rotation[j, 0], rotation[j, 1], rotation[j, 2])
                corners[k, j], corners[8 + k, j] = a[j] + offset, b[j] + offset
        _, link_boxes[c] = _corner_bounds(corners, origin, rotation, planes, 0.0, fx, fy, cx, cy)
        link_nearest[c] = _point_segment_distance(origin, a, b) - radius
    palm_outside, palm_boxes, palm_nearest = np.zeros(n_palms, np.bool_), np.empty((n_palms, 4)), np.empty(n_palms)
    for p in range(n_palms):
        pose, half = palm_poses[p], palm_half_sizes[p]
        for k in range(8):
            s0, s1, s2 = cube[k, 0] * half[0], cube[k, 1] * half[1], cube[k, 2] * half[2]
            for j in range(3):
                corners[k, j] = pose[j, 3] + _dot3(s0, s1, s2, pose[j, 0], pose[j, 1], pose[j, 2])
        palm_outside[p], palm_boxes[p] = _corner_bounds(corners[:8], origin, rotation, planes, 0.0, fx, fy, cx, cy)
        w0, w1, w2 = pose[0, 3] - origin[0], pose[1, 3] - origin[1], pose[2, 3] - origin[2]
        palm_nearest[p] = (math.sqrt(_dot3(w0, w1, w2, w0, w1, w2))
                           - math.sqrt(_dot3(half[0], half[1], half[2], half[0], half[1], half[2])))
    return link_outside, link_boxes, link_nearest, palm_outside, palm_boxes, palm_nearest


@numba.njit(cache=True)
def _point_segment_distance(point, a, b):
    """Distance from ``point`` to the segment a-b."""
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    w0, w1, w2 = point[0] - a[0], point[1] - a[1], point[2] - a[2]
    t = _clip(_dot3(w0, w1, w2, d0, d1, d2) / max(_dot3(d0, d1, d2, d0, d1, d2), 1e-12), 0.0, 1.0)
    c0, c1, c2 = point[0] - (a[0] + t * d0), point[1] - (a[1] + t * d1), point[2] - (a[2] + t * d2)
    return math.sqrt(_dot3(c0, c1, c2, c0, c1, c2))


@numba.njit(cache=True)
def visible_blobs(u, v, depth, counts, hidden, width, height):
    """Per entity (its ``counts[e]`` silhouette pixels (u, v) consecutive,
    at ``depth`` per pixel): the number of its pixels seen, their mean u
    and v, and whether one lies on the image border. A pixel is seen where
    no part hides it and no silhouette nearer covers it (ties: the first
    listed), as the numpy code's stable sort by depth found it; a blob's
    pixels are whole numbers, so their sum is exact in any order and the
    means are numpy's."""
    u_min, v_min = int(u.min()), int(v.min())
    span = int(u.max()) - u_min + 1
    nearest = np.full(span * (int(v.max()) - v_min + 1), -1, np.int64)
    for i in range(len(u)):
        pixel = (int(v[i]) - v_min) * span + int(u[i]) - u_min
        if nearest[pixel] < 0 or depth[i] < depth[nearest[pixel]]:
            nearest[pixel] = i
    n_entities = len(counts)
    seen, u_mean, v_mean = np.zeros(n_entities, np.int64), np.zeros(n_entities), np.zeros(n_entities)
    border = np.zeros(n_entities, np.bool_)
    i = 0
    for e in range(n_entities):
        u_sum, v_sum = 0.0, 0.0
        for _ in range(counts[e]):
            pixel = (int(v[i]) - v_min) * span + int(u[i]) - u_min
            if nearest[pixel] == i and not hidden[i]:
                seen[e] += 1
                u_sum += u[i]
                v_sum += v[i]
                border[e] |= (u[i] == 0) | (v[i] == 0) | (u[i] == width - 1) | (v[i] == height - 1)
            i += 1
        if seen[e]:
            u_mean[e], v_mean[e] = u_sum / seen[e], v_sum / seen[e]
    return seen, u_mean, v_mean, border


@numba.njit(cache=True)
def _cross(o_u, o_v, a_u, a_v, b_u, b_v):
    """z of (a - o) x (b - o): positive where o, a, b turn counter-clockwise."""
    return (a_u - o_u) * (b_v - o_v) - (a_v - o_v) * (b_u - o_u)


@numba.njit(cache=True)
def _half_hull(points, order, step):
    """One chain of Andrew's monotone chain over the sorted ``points``
    ((N, 2), visited in ``order`` of ``step`` +1 or -1): the indices of its
    corners, its last point included."""
    chain = np.empty(len(points), np.int64)
    n = 0
    for i in order[::step]:
        while n >= 2 and _cross(points[chain[n - 2], 0], points[chain[n - 2], 1], points[chain[n - 1], 0],
                                points[chain[n - 1], 1], points[i, 0], points[i, 1]) <= 0:
            n -= 1
        chain[n] = i
        n += 1
    return chain[:n]


@numba.njit(cache=True)
def hull_equations(points):
    """(E, 3) edges (n_u, n_v, offset) of the convex hull of a few 2-D
    points, n the outward unit normal: a point x is inside where
    n . x + offset <= 0 (the form of ``scipy.spatial.ConvexHull``'s
    ``equations``), by Andrew's monotone chain over the distinct points in
    lexicographic order, counter-clockwise, as the numpy code had it."""
    order = np.empty(len(points), np.int64)
    n = 0
    for i in range(len(points)):                     # insertion sort, duplicates dropped
        j = n
        while j > 0 and (points[order[j - 1], 0] > points[i, 0]
                         or (points[order[j - 1], 0] == points[i, 0] and points[order[j - 1], 1] > points[i, 1])):
            j -= 1
        if j > 0 and points[order[j - 1], 0] == points[i, 0] and points[order[j - 1], 1] == points[i, 1]:
            continue
        order[j + 1:n + 1] = order[j:n].copy()
        order[j] = i
        n += 1
    order = order[:n]
    lower, upper = _half_hull(points, order, 1), _half_hull(points, order, -1)
    corners = np.concatenate((lower[:-1], upper[:-1]))
    equations = np.empty((len(corners), 3))
    for e in range(len(corners)):
        c_u, c_v = points[corners[e], 0], points[corners[e], 1]
        following = corners[(e + 1) % len(corners)]
        n_u, n_v = points[following, 1] - c_v, -(points[following, 0] - c_u)
        norm = math.sqrt(n_u * n_u + n_v * n_v)
        n_u, n_v = n_u / norm, n_v / norm
        equations[e, 0], equations[e, 1], equations[e, 2] = n_u, n_v, -(n_u * c_u + n_v * c_v)
    return equations


@numba.njit(cache=True, error_model="numpy")
def box_corner_pixels(centre, size, cube, origin, rotation, fx, fy, cx, cy):
    """(8, 2) pixels (u, v) of an axis-aligned box's corners (centre,
    size: extent; ``cube``: the corners of [-1, 1]^3) and whether all lie
    in front of the camera (depth over 1 mm), projected as the numpy code
    did, ``(corners - origin) @ rotation`` (a corner in the camera plane: inf or NaN, as numpy's division
    gives)."""
    uv = np.empty((len(cube), 2))
    in_front = True
    for k in range(len(cube)):
        d0 = (centre[0] + 0.5 * cube[k, 0] * size[0]) - origin[0]
        d1 = (centre[1] + 0.5 * cube[k, 1] * size[1]) - origin[1]
        d2 = (centre[2] + 0.5 * cube[k, 2] * size[2]) - origin[2]
        depth = _dot3(d0, d1, d2, rotation[0, 2], rotation[1, 2], rotation[2, 2])
        in_front &= depth > 1e-3
        uv[k, 0] = fx * _dot3(d0, d1, d2, rotation[0, 0], rotation[1, 0], rotation[2, 0]) / depth + cx
        uv[k, 1] = fy * _dot3(d0, d1, d2, rotation[0, 1], rotation[1, 1], rotation[2, 1]) / depth + cy
    return uv, in_front


@numba.njit(cache=True)
def box_silhouette(centre, size, cube, origin, rotation, fx, fy, cx, cy, width, height):
    """Pixels (u, v) of an axis-aligned box's silhouette: the convex hull
    of its projected corners (``box_corner_pixels``), none where a corner
    is near or behind the camera."""
    uv, in_front = box_corner_pixels(centre, size, cube, origin, rotation, fx, fy, cx, cy)
    if not in_front:
        return np.empty(0), np.empty(0)
    lower_u, lower_v, upper_u, upper_v = uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()
    if upper_u < 0 or upper_v < 0 or lower_u > width - 1 or lower_v > height - 1:   # wholly outside the image
        return np.empty(0), np.empty(0)
    return hull_silhouette(lower_u, lower_v, upper_u, upper_v, hull_equations(uv), width, height)
