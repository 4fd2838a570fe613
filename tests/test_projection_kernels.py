"""The projection detector's compiled kernels against the numpy code they
replaced (``projection_reference``), over random inputs and the edge cases
(a segment of zero length, rays parallel to a segment or to a box face, an
origin inside a box, a zero range, a single pixel), and the box
silhouette's monotone-chain hull against Qhull's.

Numbers agree within a relative 1e-12 (a few three-term sums of order-one
terms; the kernels sum in index order, numpy's BLAS in an order of its
own). A pixel set agrees but for pixels on its very boundary: the test
that keeps a pixel compares a sum with a threshold, and a sum one rounding
off may fall either way, so each set is checked to lie between the
reference's own set with the threshold narrowed and widened by a rounding
slack (``assert_pixels_between``)."""

import dataclasses as dc

import numpy as np
import projection_reference as reference
import pytest
from conftest import camera_aimed_at

from gazedrake.control.arm_option_controller import HOME_POSTURE
from gazedrake.perception.detection import projection
from gazedrake.perception.detection import projection_kernels as kernels
from gazedrake.perception.detection.projection import ArmOccluder, ArmParts
from gazedrake.perception.estimation.triangulation import Intrinsics
from gazedrake.robot.humanoid_model import LINK_RADIUS, PALM_SIZE

INTRINSICS = Intrinsics(257.0, 257.0, 159.0, 119.0)
WIDTH, HEIGHT = 320, 240

RELATIVE = 1e-12
"""Relative tolerance of a kernel's numbers against numpy's."""

COSINE_SLACK = 1e-12
"""Rounding slack of a cone test: the cosine between two unit vectors."""

HULL_SLACK = 1e-7
"""Rounding slack (pixels) of a hull edge test: corners project to at most
1e5 pixels, whose sums round by about 1e-11 pixels."""

LENGTH_SLACK = 1e-9
"""Rounding slack (m) of a ray's distance to a link or entry into a palm."""


def assert_close(got, expected, atol=1e-12):
    """Same shape, and equal within RELATIVE (and ``atol`` near zero)."""
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=RELATIVE, atol=atol)


def _pixels(uv):
    return set(zip(np.asarray(uv[0]).tolist(), np.asarray(uv[1]).tolist()))


def assert_pixels_between(got, inner, outer):
    """``got`` (u, v) lists its pixels row by row, holds every pixel of
    ``inner`` and none that ``outer`` lacks."""
    u, v = np.asarray(got[0]), np.asarray(got[1])
    assert np.array_equal(np.lexsort((u, v)), np.arange(len(u)))
    assert _pixels(inner) <= _pixels(got) <= _pixels(outer)


def _unit(rows):
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def _random_rotations(rng, n):
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q


def _camera_pose(rng):
    pose = np.eye(4)
    pose[:3, :3] = _random_rotations(rng, 1)[0]
    pose[:3, 3] = rng.normal(0.0, 0.3, 3)
    return pose


@pytest.mark.parametrize("n", [1, 2, 3, 7, 500])
def test_a_camera_ray_is_the_numpy_one(n):
    rng = np.random.default_rng(n)
    for _ in range(max(1, 3000 // n)):
        pose = _camera_pose(rng)
        u, v = rng.integers(0, WIDTH, n).astype(float), rng.integers(0, HEIGHT, n).astype(float)
        expected = reference._rays(u, v, pose, INTRINSICS)
        got = [kernels._camera_ray(u[i], v[i], pose[:3, :3], *INTRINSICS) for i in range(n)]
        assert_close(got, expected)


def test_a_sphere_cone_is_the_numpy_one():
    rng = np.random.default_rng(14)
    in_front = 0
    for _ in range(20000):
        centre = rng.normal(0.0, 0.5, 3)
        radius = rng.uniform(0.003, 0.2)
        pose = _camera_pose(rng)
        expected = reference.sphere_cone(centre, radius, pose, INTRINSICS)
        got = projection._sphere_cone(centre, radius, pose, INTRINSICS)
        assert (got is None) == (expected is None)
        if expected is not None:
            u, v, half, axis, cos_cone = got
            assert_close([u, v, half, *axis, cos_cone], [*expected[:3], *expected[3], expected[4]])
        in_front += expected is not None
    assert 3000 < in_front < 17000


def test_a_sphere_silhouette_is_the_numpy_one():
    rng = np.random.default_rng(4)
    seen, cut = 0, 0
    for i in range(600):
        centre = np.array([rng.uniform(0.1, 0.8), rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2)])
        radius = rng.uniform(0.003, 0.04)
        pose = camera_aimed_at(centre + rng.normal(0.0, 0.05 if i % 2 else 0.2, 3))
        expected = reference.sphere_pixels(centre, radius, pose, INTRINSICS, WIDTH, HEIGHT)
        got = projection._sphere_pixels(centre, radius, pose, INTRINSICS, WIDTH, HEIGHT)
        assert_pixels_between(
            got, reference.sphere_pixels(centre, radius, pose, INTRINSICS, WIDTH, HEIGHT, -COSINE_SLACK),
            reference.sphere_pixels(centre, radius, pose, INTRINSICS, WIDTH, HEIGHT, COSINE_SLACK))
        seen += len(expected[0]) > 0
        cut += np.any((expected[0] == 0) | (expected[1] == 0) | (expected[0] == WIDTH - 1)
                      | (expected[1] == HEIGHT - 1))
    assert seen > 300 and cut > 30


def test_a_cone_edge_pixel_is_kept_just_inside_and_dropped_just_outside():
    """The cone's cosine set a slack below or above a pixel's own
    ray . axis: that pixel is kept or dropped; boxes of one pixel and of
    several."""
    rng = np.random.default_rng(6)
    tested = 0
    for n_side in [1, 1, 1, 2, 9] * 40:
        pose = _camera_pose(rng)
        lower = rng.uniform(-3.0, WIDTH - 10.0, 2)
        upper = lower + n_side - 1 + rng.uniform(0.0, 0.9, 2)
        axis = _unit(rng.normal(size=(1, 3)))[0]
        u, v = reference._pixel_box(lower, upper, WIDTH, HEIGHT)
        if len(u) == 0:
            continue
        pick = rng.integers(len(u))
        along = reference._rays(u, v, pose, INTRINSICS)[pick] @ axis
        for offset, kept in ((-10 * COSINE_SLACK, True), (10 * COSINE_SLACK, False)):
            got = kernels.sphere_silhouette(*lower, *upper, *axis, along + offset, pose[:3, :3], *INTRINSICS,
                                            WIDTH, HEIGHT)
            assert ((u[pick], v[pick]) in _pixels(got)) == kept
        tested += 1
    assert tested > 80


def _capsule_cases(rng, n=400):
    origin = rng.normal(0.0, 0.3, 3)
    rays = _unit(rng.normal(size=(n, 3)))
    a = rng.normal(0.0, 0.3, (n, 3))
    b = a + rng.normal(0.0, 0.1, (n, 3))
    b[:20] = a[:20]                                   # zero-length segments
    b[20:40] = a[20:40] + 0.1 * rays[20:40]           # parallel to the ray
    max_range = rng.uniform(0.0, 1.0, n)
    max_range[40:60] = 0.0
    return origin, rays, a, b, max_range


@pytest.mark.parametrize("seed", range(5))
def test_ray_capsule_distance_is_the_numpy_one(seed):
    """Distances within RELATIVE; the ray parameter too, but where the ray
    runs parallel to the segment, where any parameter along the overlap
    is a closest point and rounding picks one (distances still agree)."""
    origin, rays, a, b, max_range = _capsule_cases(np.random.default_rng(seed))
    expected_distance, expected_s = reference._ray_capsule_distance(origin, rays, a, b, max_range)
    got = np.array([kernels.ray_capsule_distance(origin, rays[i], a[i], b[i], max_range[i])
                    for i in range(len(rays))])
    assert_close(got[:, 0], expected_distance, atol=1e-9)
    parallel = np.zeros(len(rays), bool)
    parallel[20:40] = True
    assert_close(got[~parallel, 1], expected_s[~parallel], atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_ray_box_entry_is_the_numpy_one(seed):
    rng = np.random.default_rng(seed)
    n_rays, n_boxes = 200, 6
    origin = rng.normal(0.0, 0.05, 3)
    poses = np.tile(np.eye(4), (n_boxes, 1, 1))
    poses[1:, :3, :3] = _random_rotations(rng, n_boxes - 1)   # box 0 axis-aligned
    poses[:, :3, 3] = rng.normal(0.0, 0.2, (n_boxes, 3))
    poses[2, :3, 3] = origin                                  # origin inside box 2
    half_sizes = rng.uniform(0.01, 0.1, (n_boxes, 3))
    rays = _unit(rng.normal(size=(n_rays, 3)))
    rays[:30] = np.eye(3)[rng.integers(0, 3, 30)]             # parallel to box 0's faces
    expected = reference._ray_box_hit(origin, rays, poses, half_sizes)
    got = np.empty_like(expected)
    for k in range(n_boxes):
        local_origin = np.einsum("j,ji->i", origin - poses[k, :3, 3], poses[k, :3, :3])
        for p in range(n_rays):
            got[p, k] = kernels.ray_box_entry(local_origin, rays[p], poses[k, :3, :3], half_sizes[k])
    np.testing.assert_array_equal(np.isinf(got), np.isinf(expected))
    assert_close(got[np.isfinite(expected)], expected[np.isfinite(expected)])
    assert np.isfinite(expected).any() and np.isinf(expected).any()


def _grown(parts, slack):
    """``parts`` with every link's radius and palm's half size grown by
    ``slack`` (m; negative: shrunk)."""
    return dc.replace(parts, radii=parts.radii + slack, palm_half_sizes=parts.palm_half_sizes + slack)


def test_the_arm_hides_the_same_pixels_as_the_numpy_test():
    """Every pixel the numpy test hides with the parts shrunk by a
    rounding slack is hidden, and none it leaves seen with them grown."""
    rng = np.random.default_rng(11)
    arms = [(ArmOccluder(side, LINK_RADIUS["arm"], PALM_SIZE, (-PALM_SIZE[0] / 4, 0.0, 0.0)),
             HOME_POSTURE + rng.normal(0.0, 0.2, len(HOME_POSTURE))) for side in ("right", "left")]
    _, palm = arms[0][0].geometry(arms[0][1])
    hidden_pixels = 0
    for _ in range(30):
        pose = camera_aimed_at(palm[:3, 3] + rng.normal(0.0, 0.08, 3))
        parts = ArmParts.of(arms, pose, INTRINSICS, WIDTH, HEIGHT)
        u = rng.integers(0, WIDTH, 3000).astype(float)
        v = rng.integers(0, HEIGHT, 3000).astype(float)
        depth = rng.uniform(0.05, 0.8, 3000)
        got = parts.hidden(u, v, depth, pose, INTRINSICS)
        surely = reference.hidden(_grown(parts, -LENGTH_SLACK), u, v, depth, pose, INTRINSICS)
        maybe = reference.hidden(_grown(parts, LENGTH_SLACK), u, v, depth, pose, INTRINSICS)
        assert np.all(got[surely]) and not np.any(got[~maybe])
        hidden_pixels += int(got.sum())
        for i in np.flatnonzero(surely)[:20]:   # a single pixel's ray
            assert parts.hidden(u[i:i + 1], v[i:i + 1], depth[i:i + 1], pose, INTRINSICS)[0]
    assert hidden_pixels > 1000   # the views did put the arms in front of many pixels


@pytest.mark.parametrize("n_pixels", [1, 2])
def test_a_ray_grazing_a_link_hides_its_pixel_just_inside_and_not_outside(n_pixels):
    """A link whose radius is the ray's own distance from it, a slack more
    or less: the pixel is hidden or seen."""
    rng = np.random.default_rng(n_pixels)
    for _ in range(150):
        pose = _camera_pose(rng)
        u = rng.integers(0, WIDTH, n_pixels).astype(float)
        v = rng.integers(0, HEIGHT, n_pixels).astype(float)
        rays = reference._rays(u, v, pose, INTRINSICS)
        a = pose[:3, 3] + 0.3 * rays[0] + rng.normal(0.0, 0.02, 3)
        b = a + rng.normal(0.0, 0.05, 3)
        distance, _ = reference._ray_capsule_distance(pose[:3, 3], rays[:1], a[None], b[None], np.array([5.0]))
        depth = np.full(n_pixels, 5.0)
        for slack, hidden in ((LENGTH_SLACK, True), (-LENGTH_SLACK, False)):
            parts = ArmParts(starts=a[None], ends=b[None], radii=distance + slack,
                             link_boxes=reference._NEVER_CULLED[None], link_nearest=np.array([-np.inf]),
                             palm_poses=np.empty((0, 4, 4)), palm_half_sizes=np.empty((0, 3)),
                             palm_boxes=np.empty((0, 4)), palm_nearest=np.empty(0))
            assert parts.hidden(u, v, depth, pose, INTRINSICS)[0] == hidden


@pytest.mark.parametrize("seed", range(3))
def test_a_point_segment_distance_is_the_numpy_one(seed):
    origin, _, a, b, _ = _capsule_cases(np.random.default_rng(seed))
    expected = reference._point_segment_distances(origin, a, b)
    got = [kernels._point_segment_distance(origin, a[i], b[i]) for i in range(len(a))]
    assert_close(got, expected)


def test_arm_parts_and_their_bounds_are_the_numpy_ones():
    """Views of two arms in random postures from cameras aimed near the
    palm, from far off it and from between the links (parts beside,
    behind and astride the camera plane, so culled, kept and unbounded).
    Pixel boxes within RELATIVE of their size in pixels (a box edge is a
    projected corner: a pixel's 1e-12)."""
    rng = np.random.default_rng(12)
    culled = unbounded = 0
    for i in range(120):
        arms = [(ArmOccluder(side, LINK_RADIUS["arm"], PALM_SIZE, (-PALM_SIZE[0] / 4, 0.0, 0.0)),
                 HOME_POSTURE + rng.normal(0.0, 0.4, len(HOME_POSTURE))) for side in ("right", "left")]
        segments, palm = arms[0][0].geometry(arms[0][1])
        pose = camera_aimed_at(palm[:3, 3] + rng.normal(0.0, 0.1 if i % 2 else 0.5, 3))
        if i % 3 == 0:   # the camera among the links
            pose[:3, 3] = segments[rng.integers(len(segments))][0] + rng.normal(0.0, 0.05, 3)
        expected = reference.arm_parts(arms, pose, INTRINSICS, WIDTH, HEIGHT)
        got = ArmParts.of(arms, pose, INTRINSICS, WIDTH, HEIGHT)
        for field in dc.fields(ArmParts):
            assert_close(getattr(got, field.name), getattr(expected, field.name), atol=1e-9)
        culled += 2 * len(segments) + 2 - len(expected.radii) - len(expected.palm_nearest)
        unbounded += int(np.isinf(expected.link_boxes).any(axis=1).sum())
    assert culled > 100 and unbounded > 20


def test_visible_blobs_are_the_numpy_ones():
    """Overlapping discs, some at the same depth (the first listed wins),
    some cut by the border, some wholly hidden or behind another. A blob's
    pixels are whole numbers, so counts and border are exact and the means
    within RELATIVE."""
    rng = np.random.default_rng(13)
    overlaps = 0
    for _ in range(300):
        n = rng.integers(1, 6)
        pixels = []
        for _ in range(n):
            centre, radius = rng.uniform([-10, -10], [WIDTH + 10, HEIGHT + 10]), rng.uniform(0.5, 25)
            box_u, box_v = reference._pixel_box(centre - radius, centre + radius, WIDTH, HEIGHT)
            inside = (box_u - centre[0])**2 + (box_v - centre[1])**2 <= radius**2
            pixels.append((box_u[inside], box_v[inside]))
        counts = np.array([len(u) for u, _ in pixels])
        if counts.sum() == 0:
            continue
        u = np.concatenate([u for u, _ in pixels])
        v = np.concatenate([v for _, v in pixels])
        depth = np.repeat(rng.choice([0.3, 0.5, rng.uniform(0.2, 0.9)], n), counts)
        hidden = rng.uniform(size=len(u)) < rng.choice([0.0, 0.3, 1.0])
        expected = reference.visible_blobs(u, v, depth, counts, hidden, WIDTH, HEIGHT)
        seen, u_mean, v_mean, border = kernels.visible_blobs(u, v, depth, counts, hidden, WIDTH, HEIGHT)
        assert seen.tolist() == [blob[0] for blob in expected]
        assert border.tolist() == [blob[3] for blob in expected]
        assert_close(u_mean, [blob[1] for blob in expected])
        assert_close(v_mean, [blob[2] for blob in expected])
        overlaps += len(np.unique(v * WIDTH + u)) < len(u)
    assert overlaps > 15


def test_no_part_in_view_hides_nothing_and_casts_no_ray():
    parts = ArmParts.of((), np.eye(4), INTRINSICS, WIDTH, HEIGHT)
    u = np.arange(10.0)
    assert not projection.ArmParts.hidden(parts, u, u, np.ones(10), np.eye(4), INTRINSICS).any()


def _qhull_box_silhouettes(seed, count, aim_spread):
    """For ``count`` random boxes on the table seen from a camera aimed
    near each (``aim_spread`` m off its centre): checks the silhouette
    against the Qhull one of the reference and yields that one."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        centre = np.array([rng.uniform(0.15, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.1)])
        size = rng.uniform(0.02, 0.15, 3)
        pose = camera_aimed_at(centre + rng.normal(0.0, aim_spread, 3))
        got = projection._box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT)
        assert_pixels_between(got, reference.box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT, -HULL_SLACK),
                              reference.box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT, HULL_SLACK))
        yield reference.box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT)


def test_a_box_silhouette_is_the_one_qhull_gives():
    nonempty = sum(len(u) > 0 for u, _ in _qhull_box_silhouettes(3, 300, 0.05))
    assert nonempty > 250


def test_the_hull_equations_are_the_python_chains():
    """Random point sets, some with repeated points and points on an edge
    (kept out of the hull's corners) or on a vertical line."""
    rng = np.random.default_rng(15)
    for i in range(2000):
        points = rng.uniform(-50.0, 400.0, (rng.integers(3, 9), 2))
        if i % 3 == 0:
            points[1] = points[0]
        if i % 4 == 0:
            points[2] = 0.5 * (points[0] + points[-1])
        if i % 5 == 0:
            points[:2, 0] = points[2, 0]
        assert_close(kernels.hull_equations(points), reference._hull_equations(points), atol=1e-9)


def test_a_box_corners_pixels_are_the_numpy_ones():
    rng = np.random.default_rng(17)
    behind = 0
    for _ in range(1000):
        centre, size, pose = rng.normal(0.0, 0.4, 3), rng.uniform(0.02, 0.3, 3), _camera_pose(rng)
        uv, depth = reference._project(reference._box_corners(centre, size), pose, INTRINSICS)
        got, in_front = kernels.box_corner_pixels(centre, size, projection._CUBE, pose[:3, 3], pose[:3, :3],
                                                  *INTRINSICS)
        assert in_front == (not np.any(depth <= 1e-3))
        if in_front:
            assert_close(got, uv, atol=1e-9)
        behind += not in_front
    assert 100 < behind < 900


@pytest.mark.parametrize("spread", [0.05, 0.3])
def test_a_box_silhouette_is_the_numpy_ones_to_the_pixel(spread):
    rng = np.random.default_rng(16)
    for _ in range(400):
        centre = np.array([rng.uniform(0.1, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.15, 0.1)])
        size = rng.uniform(0.02, 0.2, 3)
        pose = camera_aimed_at(centre + rng.normal(0.0, spread, 3))
        got = projection._box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT)
        assert_pixels_between(
            got, reference.box_pixels_by_chain(centre, size, pose, INTRINSICS, WIDTH, HEIGHT, -HULL_SLACK),
            reference.box_pixels_by_chain(centre, size, pose, INTRINSICS, WIDTH, HEIGHT, HULL_SLACK))


def test_a_box_cut_by_the_image_border_keeps_the_pixels_inside():
    cut = sum(np.any((u == 0) | (v == 0) | (u == WIDTH - 1) | (v == HEIGHT - 1))
              for u, v in _qhull_box_silhouettes(8, 200, 0.25))
    assert cut > 30
