"""The compiled forward kinematics against numpy, within the tolerance of
a few sums of four products (the kernels sum in their own order, numpy's
BLAS in its own, with or without fused multiply-adds)."""

import math

import numpy as np
import pytest

from gazedrake.robot import chain_kernels
from gazedrake.robot import icub_kinematics as ik

ALL_ROWS = (ik.TORSO_ROWS + ik.arm_rows("right") + ik.arm_rows("left")
            + ik.eye_rows("right") + ik.eye_rows("left"))


RELATIVE = 1e-12
"""Relative tolerance of a product of a few 4 x 4 matrices of entries of
order 1 (each entry a sum of four products, rounded ~1e-16 each step)."""

ABSOLUTE = 1e-12
"""Absolute tolerance (m, or unitless for a rotation) where an entry
cancels to zero: a pose's translations are below a metre."""


def assert_close(got, expected):
    """Same shape, and equal within RELATIVE and ABSOLUTE."""
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=RELATIVE, atol=ABSOLUTE)


def _nested_dh_transform(row, q):
    """``dh_transform`` as numpy code first wrote it."""
    theta = q + row.offset
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(row.alpha), math.sin(row.alpha)
    return np.array([
        [ct, -st * ca, st * sa, row.a * ct],
        [st, ct * ca, -ct * sa, row.a * st],
        [0.0, sa, ca, row.d],
        [0.0, 0.0, 0.0, 1.0]])


def _numpy_chain_pose(base, rows, q):
    """``base * prod H_i`` by numpy products, as ``icub_kinematics`` first
    computed every chain."""
    pose = base
    for row, qi in zip(rows, q):
        pose = pose @ _nested_dh_transform(row, qi)
    return pose


def _matrices(rng, shape):
    """Random matrices with exact zeros of both signs and ones, as the
    rigid transforms have."""
    m = rng.standard_normal(shape)
    m[rng.random(shape) < 0.15] = 0.0
    m[rng.random(shape) < 0.15] = -0.0
    m[rng.random(shape) < 0.1] = 1.0
    return m


def _angles(rng, n):
    return [*rng.uniform(-4.0, 4.0, n), 0.0, -0.0, np.pi, -np.pi / 2]


@pytest.mark.parametrize("shapes", [((4, 4), (4, 4)), ((3, 3), (3, 3)),
                                    ((3, 3), (3, 4)), ((2, 3), (3, 2)), ((5, 3), (3, 1))])
def test_matmul_is_numpys_matmul(shapes):
    rng = np.random.default_rng(0)
    for _ in range(500):
        a, b = _matrices(rng, shapes[0]), _matrices(rng, shapes[1])
        assert_close(chain_kernels.matmul(a, b), a @ b)


def test_matmul_of_a_zero_matrix_is_zero_and_keeps_nan():
    zero, nan = np.zeros((4, 4)), np.full((4, 4), np.nan)
    np.testing.assert_array_equal(chain_kernels.matmul(zero, np.eye(4)), zero)
    assert np.isnan(chain_kernels.matmul(nan, np.eye(4))).all()


@pytest.mark.parametrize("n", [3, 5])
def test_sum_of_products_is_numpys_dot(n):
    rng = np.random.default_rng(n)
    for _ in range(1000):
        a, b = _matrices(rng, (2, n))
        assert_close(chain_kernels.sum_of_products(a, b), a @ b)
        assert_close(chain_kernels.sum_of_products(a, a), a @ a)


def test_dh_transform_and_dh_matrix_are_the_nested_numpy_one():
    rng = np.random.default_rng(2)
    for row in ALL_ROWS:
        for q in _angles(rng, 200):
            expected = _nested_dh_transform(row, q)
            assert_close(ik.dh_transform(row, q), expected)
            assert_close(chain_kernels.dh_matrix(
                row.a, row.d, math.cos(row.alpha), math.sin(row.alpha),
                q + row.offset), expected)


@pytest.mark.parametrize("side", ["right", "left"])
def test_chain_poses_are_the_numpy_products(side):
    """The palm, the eyes and a whole chain, at angles within the limits
    and beyond, zeros included."""
    rng = np.random.default_rng(3)
    arm, head = ik.arm_rows(side)[1:], ik.eye_rows(side)[1:]
    for trial in range(200):
        q_arm = rng.uniform(-3.0, 3.0, 7) if trial else np.zeros(7)
        assert_close(ik.palm_pose_root(side, q_arm), _numpy_chain_pose(
            ik.H0_ROOT, ik.TORSO_ROWS + ik.arm_rows(side),
            np.concatenate([np.zeros(3), q_arm])))
        q_head = rng.uniform(-1.5, 1.5, 5) if trial else np.zeros(5)
        assert_close(ik.eye_pose_root(side, q_head), _numpy_chain_pose(
            ik.neck_base_root(side), head, q_head))
        frames, last = chain_kernels.chain_frames(
            ik.H0_ROOT, ik.dh_table(arm), q_arm)
        assert_close(last, _numpy_chain_pose(ik.H0_ROOT, arm, q_arm))
        assert_close(frames[3], _numpy_chain_pose(ik.H0_ROOT, arm[:3],
                                                      q_arm[:3]))


def test_a_chain_needs_one_angle_per_joint():
    with pytest.raises(ValueError, match="6 angles for a chain of 5"):
        ik.eye_pose_root("right", np.zeros(6))
