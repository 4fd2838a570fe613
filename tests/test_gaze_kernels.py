"""The compiled gaze solve against the numpy code it replaced
(``gaze_reference``), within tolerances that follow from each step: a
residual and its Jacobian are a chain product and a few sums (1e-12); a
least-squares solve is as good as its matrix's condition allows; a whole
solve stops once a step moves no joint by 1e-5 rad, and Gauss-Newton's
last steps shrink fast, so two solves that differ only in rounding end
within 1e-6 rad of each other."""

import gaze_reference as reference
import numpy as np
import pytest
from test_chain_kernels import assert_close

from gazedrake.robot import gaze_geometry, gaze_kernels

LOWER, UPPER = gaze_geometry.LOWER, gaze_geometry.UPPER


def _least_squares_cases(rng, n=3000):
    """Tall systems of 1-4 unknowns, full-rank, rank-deficient, with
    zero rows and a zero right-hand side."""
    for case in range(n):
        a = rng.standard_normal((5, 1 + case % 4))
        b = rng.standard_normal(5)
        if case % 5 == 0:
            a[2], b[2] = 0.0, 0.0
        if case % 7 == 0 and a.shape[1] > 1:
            a[:, 1] = 2.0 * a[:, 0]
        if case % 11 == 0:
            b[:] = 0.0
        yield a, b


def test_least_squares_is_numpys_lstsq():
    """Full-rank and rank-deficient systems alike: the minimum-norm
    solution (a rank-deficient one has many least-squares solutions),
    to 1e-9 relative to the solution's size (the cases' condition numbers
    stay below 1e4)."""
    rng = np.random.default_rng(0)
    for a, b in _least_squares_cases(rng):
        expected = np.linalg.lstsq(a, b, rcond=None)[0]
        got = gaze_kernels.least_squares(a, b)
        assert got.shape == expected.shape
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * (1.0 + np.abs(expected).max()))


def test_least_squares_of_a_wide_or_zero_system_is_the_minimum_norm_one():
    a = np.array([[1.0, 1.0]])
    np.testing.assert_allclose(gaze_kernels.least_squares(a, np.array([2.0])), [1.0, 1.0], rtol=1e-14)
    np.testing.assert_array_equal(gaze_kernels.least_squares(np.zeros((5, 3)), np.ones(5)), np.zeros(3))


def _targets(rng, n):
    """Points all around the head (behind the eye included), close to it
    and out of reach of the joint limits."""
    return [*rng.normal(0.0, 1.0, (n, 3)), *rng.normal(0.0, 0.1, (n // 4, 3)),
            np.array([1.0, 0.0, 0.3]), np.array([-1.0, 0.0, 0.3]),
            np.array([0.3, 0.0, -2.0]), np.array([0.05, 0.9, 0.4])]


def _head_angles(rng):
    """Head angles within the limits, beyond them, or on them."""
    q = rng.uniform(LOWER - 0.2, UPPER + 0.2)
    return np.clip(q, LOWER, UPPER) if rng.random() < 0.3 else q


def _residual(x, target):
    free = gaze_geometry.FREE
    return gaze_kernels.pointing_residual(
        x, target, gaze_geometry._EYE_BASE["right"],
        gaze_geometry._EYE_ROWS["right"], free, gaze_geometry.EYE_COST)


def test_analytic_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    target = np.array([0.35, -0.1, 0.02])
    for _ in range(5):
        x = rng.uniform(-0.3, 0.3, 4)
        r, jacobian = _residual(x, target)
        step = 1e-7
        numeric = np.column_stack([
            (_residual(x + step * e, target)[0]
             - r) / step for e in np.eye(4)])
        np.testing.assert_allclose(jacobian, numeric, atol=1e-5)


@pytest.mark.parametrize("seed", range(3))
def test_pointing_residual_is_the_numpy_one(seed):
    rng = np.random.default_rng(seed)
    targets = _targets(rng, 400)
    behind = 0
    for target in targets:
        x = _head_angles(rng)[gaze_geometry.FREE]
        expected_r, expected_jacobian = reference._residual_and_jacobian(x, target)
        r, jacobian = _residual(x, target)
        assert_close(r, expected_r)
        assert_close(jacobian, expected_jacobian)
        behind += expected_r[2] != 0.0
    assert 0 < behind < len(targets)


@pytest.mark.parametrize("seed", range(3))
def test_solve_head_angles_is_the_numpy_solve(seed):
    """From rest and from random postures; the unreachable targets make
    the active set hold joints on their bounds."""
    rng = np.random.default_rng(10 + seed)
    on_bound = 0
    for target in _targets(rng, 200):
        q_start = _head_angles(rng) if rng.random() < 0.8 else None
        expected = reference.solve_head_angles(target, q_start)
        got = gaze_geometry.solve_head_angles(target, q_start)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
        on_bound += np.any((expected == LOWER) | (expected == UPPER))
    assert on_bound > 0


def test_a_solve_that_lapack_refuses_raises_as_numpy_does():
    with pytest.raises(np.linalg.LinAlgError):
        reference.solve_head_angles(np.full(3, np.nan))
    with pytest.raises(np.linalg.LinAlgError):
        gaze_geometry.solve_head_angles(np.full(3, np.nan))
