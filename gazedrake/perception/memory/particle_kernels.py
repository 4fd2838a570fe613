"""Compiled steps of the particle filter (``particle_filter``): repeat
weights, reweighting, the effective sample size, systematic resampling and
roughening.

Each is a handful of passes over a few rows of 500 particles; as numpy
expressions that is tens of calls per sighting, whose overhead is most of
the filter's time. Here each step is one loop of plain float64 arithmetic
(sums in order, no fast-math flags), with numpy's rules for a division by
zero (``error_model="numpy"``). ``tests/test_particle_kernels.py`` checks
each kernel against the numpy code it replaced (``particle_reference``)
within the tolerance of a sum of a few hundred terms. The random draws
stay with the caller, so the generator gives the same numbers in the same
order. Compiled once and cached on disk.
"""

import math

import numba
import numpy as np

LinAlgError = np.linalg.LinAlgError
"""What ``np.linalg.cholesky`` raised for a covariance that is not
positive definite; ``roughened`` raises it too."""

@numba.njit(cache=True, error_model="numpy")
def _row_sum(values):
    """Sum of a row, in order (a few hundred positive terms: a relative
    error of at most a few hundred roundings)."""
    total = 0.0
    for x in values:
        total += x
    return total


@numba.njit(cache=True, error_model="numpy")
def _row_max(values):
    """``np.max`` of a row: its largest value, NaN if it holds one."""
    largest = values[0]
    for x in values:
        if math.isnan(x):
            return x
        if x > largest:
            largest = x
    return largest


@numba.njit(cache=True, error_model="numpy")
def reweighted(weights, log_likelihoods, min_log_likelihood):
    """Posterior weights (R, P) of the rows of ``weights`` (R, P) given
    ``log_likelihoods`` (R, P), and which rows the observation is explained
    in (R,): a row is explained when some particle of positive weight has a
    finite log-likelihood of at least ``min_log_likelihood``; only explained
    rows take the likelihoods. Normalised in log space (minus the row's
    largest log-weight, exponentiated, divided by the row's sum)."""
    n_rows, n = weights.shape
    posterior = np.empty((n_rows, n))
    explained = np.empty(n_rows, dtype=np.bool_)
    log_w = np.empty(n)
    for r in range(n_rows):
        best = -np.inf
        for i in range(n):
            ll = log_likelihoods[r, i]
            if weights[r, i] > 0 and math.isfinite(ll) and ll > best:
                best = ll
        explained[r] = best >= min_log_likelihood
        for i in range(n):
            ll = log_likelihoods[r, i] if math.isfinite(log_likelihoods[r, i]) else -np.inf
            log_w[i] = np.log(weights[r, i]) + ll if explained[r] else np.log(weights[r, i])
        largest = _row_max(log_w)
        for i in range(n):
            posterior[r, i] = np.exp(log_w[i] - largest)
        total = _row_sum(posterior[r])
        for i in range(n):
            posterior[r, i] = posterior[r, i] / total
    return posterior, explained


@numba.njit(cache=True, error_model="numpy")
def effective_sample_sizes(weights):
    """1 / sum(w^2) (R,) of each row of ``weights`` (R, P)."""
    n_rows, n = weights.shape
    sizes = np.empty(n_rows)
    squares = np.empty(n)
    for r in range(n_rows):
        for i in range(n):
            squares[i] = weights[r, i] * weights[r, i]
        sizes[r] = 1.0 / _row_sum(squares)
    return sizes


@numba.njit(cache=True, error_model="numpy")
def systematic_indices(weights, uniforms):
    """Particle indices (R, P) of systematic resampling, one uniform offset
    U of ``uniforms`` (R,) per row of ``weights`` (R, P): point j = (U + j)
    / P picks the particle whose interval of the normalised cumulative
    weights holds it. ValueError unless the weights are finite and non-negative with a
    positive sum per row."""
    n_rows, n = weights.shape
    for r in range(n_rows):
        positive = False
        for i in range(n):
            w = weights[r, i]
            if not (math.isfinite(w) and w >= 0):
                raise ValueError("weights must be finite and non-negative, with a positive sum per row")
            positive = positive or w > 0
        if not positive:
            raise ValueError("weights must be finite and non-negative, with a positive sum per row")
    indices = np.empty((n_rows, n), dtype=np.intp)
    cumulative = np.empty(n)
    for r in range(n_rows):
        running = 0.0
        for i in range(n):
            running += weights[r, i]
            cumulative[i] = running
        for i in range(n):
            cumulative[i] = cumulative[i] / running
        picked = 0
        for j in range(n):
            point = (uniforms[r] + j) / n
            while picked < n and cumulative[picked] <= point:
                picked += 1
            indices[r, j] = min(picked, n - 1)
    return indices


@numba.njit(cache=True, error_model="numpy")
def roughened(particles, normals, h, a):
    """Rows of equal-weight particles (R, P, 2) shrunk towards their mean
    and spread by their covariance: a x + (1 - a) mean + h L z, L the
    Cholesky factor of the particles' (population) covariance plus 1e-12 I
    and z the standard normals (R, P, 2). LinAlgError (a ValueError) if a
    covariance is not positive definite, as ``np.linalg.cholesky``."""
    n_rows, n, _ = particles.shape
    out = np.empty_like(particles)
    for r in range(n_rows):
        sum_x = 0.0
        sum_y = 0.0
        for p in range(n):
            sum_x += particles[r, p, 0]
            sum_y += particles[r, p, 1]
        mean_x = sum_x / n
        mean_y = sum_y / n
        cxx = 0.0
        cxy = 0.0
        cyy = 0.0
        for p in range(n):
            dx = particles[r, p, 0] - mean_x
            dy = particles[r, p, 1] - mean_y
            cxx += dx * dx
            cxy += dx * dy
            cyy += dy * dy
        cxx = cxx / n + 1e-12
        cxy = cxy / n
        cyy = cyy / n + 1e-12
        if not cxx > 0:
            raise LinAlgError("roughening needs a positive definite covariance")
        l11 = math.sqrt(cxx)
        l21 = cxy / l11
        pivot = cyy - l21 * l21
        if not pivot > 0:
            raise LinAlgError("roughening needs a positive definite covariance")
        l22 = math.sqrt(pivot)
        for p in range(n):
            z0 = normals[r, p, 0]
            z1 = normals[r, p, 1]
            out[r, p, 0] = a * particles[r, p, 0] + (1.0 - a) * mean_x + h * l11 * z0
            out[r, p, 1] = a * particles[r, p, 1] + (1.0 - a) * mean_y + h * (l21 * z0 + l22 * z1)
    return out


@numba.njit(cache=True, error_model="numpy")
def _repeat_precision(count, shared):
    """Precision of ``count`` sightings from one pose, in units of one
    sighting's: 1 / (rho + (1 - rho) / max(count, 1))."""
    at_least_one = count if (count >= 1.0 or math.isnan(count)) else 1.0
    return 1.0 / (shared + (1.0 - shared) / at_least_one)


@numba.njit(cache=True, error_model="numpy")
def repeat_weights(counts, shared):
    """``particle_filter.repeat_weight`` (N,) of the n-th sightings
    ``counts`` (N,) with shared fractions ``shared`` (N,): 1 for n <= 1,
    else the difference of the precisions of n and n - 1 sightings."""
    weights = np.empty(counts.size)
    for i in range(counts.size):
        if counts[i] <= 1:
            weights[i] = 1.0
        else:
            weights[i] = _repeat_precision(counts[i], shared[i]) - _repeat_precision(counts[i] - 1, shared[i])
    return weights
