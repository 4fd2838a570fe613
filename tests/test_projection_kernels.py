"""The projection detector's compiled arm test against the numpy code it
replaced (``projection_reference``): the same numbers to the bit, over
random inputs and the edge cases (a segment of zero length, rays parallel
to a segment or to a box face, an origin inside a box, a zero range), and
the box silhouette's monotone-chain hull against Qhull's."""

import numpy as np
import projection_reference as reference
import pytest
from conftest import camera_aimed_at

from gazedrake.control.arm_option_controller import HOME_POSTURE
from gazedrake.perception import projection
from gazedrake.perception import projection_kernels as kernels
from gazedrake.perception.projection import ArmOccluder, ArmParts
from gazedrake.perception.triangulation import Intrinsics
from gazedrake.robot.humanoid_model import LINK_RADIUS, PALM_SIZE

INTRINSICS = Intrinsics(257.0, 257.0, 159.0, 119.0)
WIDTH, HEIGHT = 320, 240


def _unit(rows):
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def _random_rotations(rng, n):
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q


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
def test_ray_capsule_distance_is_the_numpy_one_to_the_bit(seed):
    origin, rays, a, b, max_range = _capsule_cases(np.random.default_rng(seed))
    expected_distance, expected_s = reference._ray_capsule_distance(origin, rays, a, b, max_range)
    got = np.array([kernels.ray_capsule_distance(origin, rays[i], a[i], b[i], max_range[i])
                    for i in range(len(rays))])
    np.testing.assert_array_equal(got[:, 0], expected_distance)
    np.testing.assert_array_equal(got[:, 1], expected_s)


@pytest.mark.parametrize("seed", range(5))
def test_ray_box_entry_is_the_numpy_one_to_the_bit(seed):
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
    np.testing.assert_array_equal(got, expected)
    assert np.isfinite(expected).any() and np.isinf(expected).any()




def test_the_arm_hides_the_same_pixels_as_the_numpy_test():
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
        expected = reference.hidden(parts, u, v, depth, pose, INTRINSICS)
        np.testing.assert_array_equal(parts.hidden(u, v, depth, pose, INTRINSICS), expected)
        hidden_pixels += int(expected.sum())
    assert hidden_pixels > 1000   # the views did put the arms in front of many pixels


def test_no_part_in_view_hides_nothing_and_casts_no_ray():
    parts = ArmParts.of((), np.eye(4), INTRINSICS, WIDTH, HEIGHT)
    u = np.arange(10.0)
    assert not projection.ArmParts.hidden(parts, u, u, np.ones(10), np.eye(4), INTRINSICS).any()


def test_a_box_silhouette_is_the_one_qhull_gives():
    rng = np.random.default_rng(3)
    nonempty = 0
    for _ in range(300):
        centre = np.array([rng.uniform(0.15, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.1)])
        size = rng.uniform(0.02, 0.15, 3)
        pose = camera_aimed_at(centre + rng.normal(0.0, 0.05, 3))
        expected = reference.box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT)
        got = projection._box_pixels(centre, size, pose, INTRINSICS, WIDTH, HEIGHT)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
        nonempty += len(expected[0]) > 0
    assert nonempty > 250
