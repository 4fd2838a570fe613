"""The particle filter's compiled steps (``particle_kernels``, through
``particle_filter``'s functions) against the numpy code they replaced
(``particle_reference``): the same numbers to the bit and the same draws
from the generator, over random inputs and the edge cases (zero and
degenerate weights, non-finite log-likelihoods, unexplained rows, uniform
offsets at 0 and just below 1, clouds of one repeated point, collinear
clouds, coordinates of a million metres, row lengths either side of
numpy's pairwise-summation block)."""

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


def _bits(a):
    a = np.asarray(a)
    return a.view(np.int64) if a.dtype == float else a


def _assert_bits(got, expected):
    assert np.shape(got) == np.shape(expected)
    np.testing.assert_array_equal(_bits(got), _bits(expected))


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
def test_pairwise_sum_is_numpys(n):
    rng = np.random.default_rng(n)
    for scale in (1e-300, 1.0, 1e300):
        values = rng.normal(0.0, scale, n) * 10.0 ** rng.integers(-8, 8, n)
        with np.errstate(over="ignore"):  # sums near 1e308 may overflow, in both alike
            expected = np.sum(values)
        assert _bits(particle_kernels._pairwise_sum(values, 0, n)) == _bits(expected)


@pytest.mark.parametrize("n", LENGTHS)
@pytest.mark.parametrize("shape", [(), (4,), (2, 3)])
def test_reweight_and_effective_sample_size_are_the_numpy_ones(n, shape):
    rng = np.random.default_rng(n + len(shape))
    weights = _weights(rng, shape + (n,))
    ll = _log_likelihoods(rng, shape + (n,))
    got, got_explained = reweight(weights, ll)
    with np.errstate(invalid="ignore"):
        expected, expected_explained = reference.reweight(weights, ll)
    _assert_bits(got, expected)
    _assert_bits(got_explained, expected_explained)
    _assert_bits(effective_sample_size(got), reference.effective_sample_size(expected))
    _assert_bits(effective_sample_size(weights), reference.effective_sample_size(weights))


def test_reweight_broadcasts_one_weight_row_against_many_likelihood_rows():
    rng = np.random.default_rng(3)
    weights, ll = _weights(rng, (50,)), _log_likelihoods(rng, (4, 50))
    got = reweight(weights, ll)
    with np.errstate(invalid="ignore"):
        expected = reference.reweight(weights, ll)
    _assert_bits(got[0], expected[0])
    _assert_bits(got[1], expected[1])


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
    _assert_bits(systematic_resample(weights, a), reference.systematic_resample(weights, b))
    assert a.bit_generator.state == b.bit_generator.state
    below_one = np.nextafter(1.0, 0.0)
    offsets = [0.0, below_one, 0.5, below_one, 0.0, 1e-17]
    _assert_bits(systematic_resample(weights, _FixedUniforms(offsets)),
                 reference.systematic_resample(weights, _FixedUniforms(offsets)))


def test_systematic_resample_keeps_its_shape_and_refuses_bad_weights():
    rng = np.random.default_rng(5)
    weights = _weights(rng, (2, 3, 40))
    seed = 11
    _assert_bits(systematic_resample(weights, np.random.default_rng(seed)),
                 reference.systematic_resample(weights, np.random.default_rng(seed)))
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
        _assert_bits(roughen(particles, a), reference.roughen(particles, b))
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
    _assert_bits(repeat_weight(counts, shared), expected)
    _assert_bits(repeat_weight(counts.reshape(6, -1), 0.3), reference.repeat_weight(counts.reshape(6, -1), 0.3))
    _assert_bits(repeat_weight(3, shared[:5]), reference.repeat_weight(3, shared[:5]))
    _assert_bits(repeat_weight(2, 0.25), reference.repeat_weight(2, 0.25))
