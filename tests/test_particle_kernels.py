"""The particle filter's compiled steps (``particle_kernels``, through
``particle_filter``'s functions) against the numpy code they replaced
(``particle_reference``) and the same draws from the generator, over
random inputs and the edge cases (zero and degenerate weights, non-finite
log-likelihoods, unexplained rows, uniform offsets at 0 and just below 1,
clouds of one repeated point, collinear clouds, coordinates of a million
metres, rows of one to 5,000 particles).

Tolerances: a weight is a sum of up to 5,000 positive terms away from its
exact value by at most that many roundings, so relative 1e-12 (and 1e-15
absolute, far below any weight that matters); a resampled index is the
numpy one but where a point lies within that rounding of a cumulative
weight's edge (``assert_same_picks``)."""

import math

import numpy as np
import particle_reference as reference
import pytest

from gazedrake.perception.memory import particle_kernels
from gazedrake.perception.memory.particle_filter import (
    effective_sample_size,
    repeat_weight,
    reweight,
    roughen,
    systematic_resample,
)

LENGTHS = (1, 3, 7, 8, 9, 17, 128, 129, 500, 1000, 4999)


RELATIVE = 1e-12
ABSOLUTE = 1e-15


def _assert_close(got, expected, atol=ABSOLUTE):
    """Same shape, NaN where numpy has NaN, and equal within the module's
    tolerances."""
    assert np.shape(got) == np.shape(expected)
    np.testing.assert_allclose(got, expected, rtol=RELATIVE, atol=atol)


def assert_same_picks(got, expected, weights, offsets):
    """Resampled indices (..., P) the numpy ones, except where the point
    (U + j) / P lies within RELATIVE of the normalised cumulative weight
    between the two picks (a boundary either sum may put it across)."""
    assert np.shape(got) == np.shape(expected)
    weights = np.reshape(weights, (-1, np.shape(weights)[-1]))
    got, expected = np.reshape(got, weights.shape), np.reshape(expected, weights.shape)
    cumulative = np.cumsum(weights, axis=1)
    cumulative /= cumulative[:, -1:]
    for row, j in zip(*np.nonzero(got != expected)):
        point = (np.ravel(offsets)[row] + j) / weights.shape[1]
        edge = cumulative[row, min(got[row, j], expected[row, j])]
        assert abs(edge - point) <= RELATIVE, (row, j, got[row, j], expected[row, j])


def _weights(rng, shape):
    """Random weights, a tenth zero, some tiny, one row one-hot."""
    w = rng.uniform(0.0, 1.0, shape) ** rng.uniform(1.0, 30.0)
    w[rng.uniform(size=shape) < 0.1] = 0.0
    w[rng.uniform(size=shape) < 0.05] = 1e-300
    flat = w.reshape(-1, shape[-1])
    flat[0] = 0.0
    flat[0, -1] = 1.0
    flat[flat.sum(axis=1) == 0, 0] = 1.0
    return w / w.sum(axis=-1, keepdims=True)


def _log_likelihoods(rng, shape):
    ll = rng.normal(0.0, 300.0, shape) - rng.uniform(0.0, 600.0)
    odd = rng.uniform(size=shape)
    ll[odd < 0.05] = -np.inf
    ll[(odd >= 0.05) & (odd < 0.07)] = np.nan
    ll[(odd >= 0.07) & (odd < 0.08)] = np.inf
    rows = ll.reshape(-1, shape[-1])
    rows[-1] = -800.0                                    # an unexplained row
    return ll


@pytest.mark.parametrize("n", LENGTHS)
def test_row_sum_is_the_sum_within_its_rounding(n):
    """Within n roundings of the exactly rounded sum (``math.fsum``) times
    the sum of magnitudes: the bound of a running sum."""
    rng = np.random.default_rng(n)
    for scale in (1e-300, 1.0, 1e300):
        values = rng.normal(0.0, scale, n) * 10.0 ** rng.integers(-8, 8, n)
        with np.errstate(over="ignore"):
            magnitude = np.abs(values).sum()
            if not np.isfinite(magnitude):
                continue
        exact = math.fsum(values)
        assert abs(particle_kernels._row_sum(values) - exact) <= n * np.finfo(float).eps * magnitude


@pytest.mark.parametrize("n", LENGTHS)
@pytest.mark.parametrize("shape", [(), (4,), (2, 3)])
def test_reweight_and_effective_sample_size_are_the_numpy_ones(n, shape):
    rng = np.random.default_rng(n + len(shape))
    weights = _weights(rng, shape + (n,))
    ll = _log_likelihoods(rng, shape + (n,))
    got, got_explained = reweight(weights, ll)
    with np.errstate(invalid="ignore"):
        expected, expected_explained = reference.reweight(weights, ll)
    _assert_close(got, expected)
    np.testing.assert_array_equal(got_explained, expected_explained)
    _assert_close(effective_sample_size(got), reference.effective_sample_size(expected))
    _assert_close(effective_sample_size(weights), reference.effective_sample_size(weights))


def test_reweight_broadcasts_one_weight_row_against_many_likelihood_rows():
    rng = np.random.default_rng(3)
    weights, ll = _weights(rng, (50,)), _log_likelihoods(rng, (4, 50))
    got = reweight(weights, ll)
    with np.errstate(invalid="ignore"):
        expected = reference.reweight(weights, ll)
    _assert_close(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])


class _FixedUniforms:
    """A generator stand-in whose ``random`` returns given offsets."""

    def __init__(self, values):
        self.values = np.asarray(values, dtype=float)

    def random(self, shape):
        return self.values.reshape(shape)


@pytest.mark.parametrize("n", LENGTHS)
def test_systematic_resample_is_the_numpy_one(n):
    rng = np.random.default_rng(100 + n)
    weights = _weights(rng, (6, n))
    weights[1, :] = 0.0
    weights[1, 0] = 1e-310                                # a subnormal total
    weights[2] = rng.uniform(size=n) * 1e300              # unnormalised, large
    seed = int(rng.integers(1 << 30))
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    offsets = np.random.default_rng(seed).random(6)
    assert_same_picks(systematic_resample(weights, a), reference.systematic_resample(weights, b), weights, offsets)
    assert a.bit_generator.state == b.bit_generator.state
    below_one = np.nextafter(1.0, 0.0)
    offsets = [0.0, below_one, 0.5, below_one, 0.0, 1e-17]
    assert_same_picks(systematic_resample(weights, _FixedUniforms(offsets)),
                      reference.systematic_resample(weights, _FixedUniforms(offsets)), weights, offsets)


def test_systematic_resample_keeps_its_shape_and_refuses_bad_weights():
    rng = np.random.default_rng(5)
    weights = _weights(rng, (2, 3, 40))
    seed = 11
    assert_same_picks(systematic_resample(weights, np.random.default_rng(seed)),
                      reference.systematic_resample(weights, np.random.default_rng(seed)), weights,
                      np.random.default_rng(seed).random(weights.shape[:-1]))
    for bad in (np.array([0.5, np.nan, 0.5]), np.array([0.5, -0.1, 0.6]), np.zeros(3),
                np.array([[0.5, 0.5], [0.0, 0.0]]), np.array([1.0, np.inf])):
        with pytest.raises(ValueError, match="finite and non-negative"):
            systematic_resample(bad, np.random.default_rng(0))


def _clouds(rng, n):
    """Clouds (R, n, 2): spread, copies of few points, one point, a line, far away."""
    spread = rng.normal(0.0, 0.01, (n, 2)) + [0.3, -0.1]
    copies = spread[rng.integers(0, max(n // 10, 1), n)]
    one_point = np.broadcast_to([0.25, 0.05], (n, 2))
    t = rng.normal(0.0, 0.02, n)
    line = np.column_stack([0.3 + t, 0.1 - 2.0 * t])
    far = rng.normal(0.0, 1.0, (n, 2)) + 1e6
    return np.stack([spread, copies, one_point, line, far])


@pytest.mark.parametrize("n", LENGTHS)
def test_roughen_is_the_numpy_one_with_the_same_draws(n):
    rng = np.random.default_rng(200 + n)
    clouds = _clouds(rng, n)
    for particles in (clouds, clouds[0], clouds[None, 1:3]):
        seed = int(rng.integers(1 << 30))
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        # metres; a collinear cloud's Cholesky factor loses digits to cancellation
        _assert_close(roughen(particles, a), reference.roughen(particles, b), atol=1e-12)
        assert a.bit_generator.state == b.bit_generator.state


def test_roughen_refuses_a_cloud_without_a_positive_definite_covariance_as_numpy_did():
    collinear = np.column_stack([np.array([-1e7, 1e7, 0.0]), np.array([-1e7, 1e7, 0.0])])
    with pytest.raises(np.linalg.LinAlgError):
        reference.roughen(collinear, np.random.default_rng(0))
    with pytest.raises(np.linalg.LinAlgError, match="positive definite"):
        roughen(collinear, np.random.default_rng(0))


def test_repeat_weight_is_the_numpy_one():
    rng = np.random.default_rng(7)
    counts = np.concatenate([rng.integers(-1, 40, 3000).astype(float), [0.0, 1.0, 1.5, 2.0, np.inf, np.nan]])
    shared = np.concatenate([rng.uniform(0.0, 1.0, 3000), [0.0, 1.0, 0.0, 1.0, 0.0, 0.5]])
    shared[:300] = 0.0
    shared[300:600] = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = reference.repeat_weight(counts, shared)
    _assert_close(repeat_weight(counts, shared), expected)
    _assert_close(repeat_weight(counts.reshape(6, -1), 0.3), reference.repeat_weight(counts.reshape(6, -1), 0.3))
    _assert_close(repeat_weight(3, shared[:5]), reference.repeat_weight(3, shared[:5]))
    _assert_close(repeat_weight(2, 0.25), reference.repeat_weight(2, 0.25))
