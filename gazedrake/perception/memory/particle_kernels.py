"""Compiled steps of the particle filter (``particle_filter``): repeat
weights, reweighting, the effective sample size, systematic resampling and
roughening.

Each is a handful of passes over a few rows of 500 particles; as numpy
expressions that is tens of calls per sighting, whose overhead is most of
the filter's time. Here each step is one loop. No fast-math flags: every
operation is the numpy expression's own, in the same order and in float64,
and with numpy's rules for a division by zero (``error_model="numpy"``),
so the results are the same to the bit (``tests/test_particle_kernels.py``
checks each kernel against the numpy code it replaced). Where numpy's order
is its own, it is reproduced: a sum over a row is numpy's pairwise
summation (``_pairwise_sum``), a mean or an ``einsum`` over particles is a
running sum, the Cholesky factor is LAPACK's (the off-diagonal times the
reciprocal of the pivot). The random draws stay with the caller, so the
generator gives the same numbers in the same order. Compiled once and
cached on disk.
"""

import math

import numba
import numpy as np

LinAlgError = np.linalg.LinAlgError
"""What ``np.linalg.cholesky`` raised for a covariance that is not
positive definite; ``roughened`` raises it too."""

_PAIRWISE_BLOCK = 128
"""numpy's PW_BLOCKSIZE: rows up to this long are summed in eight running sums."""


@numba.njit(cache=True, error_model="numpy")
def _block_sum(values, start, n):
    """numpy's sum of a block of at most _PAIRWISE_BLOCK values: a running
    sum below eight, else eight interleaved running sums added as a tree,
    then the rest one by one."""
    if n < 8:
        total = 0.0
        for i in range(start, start + n):
            total += values[i]
        return total
    r = values[start:start + 8].copy()
    i = 8
    while i < n - n % 8:
        for k in range(8):
            r[k] += values[start + i + k]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += values[start + i]
        i += 1
    return total


@numba.njit(cache=True, error_model="numpy")
def _pairwise_sum(values, start, n):
    """Sum of ``values[start:start + n]`` in numpy's pairwise order (its
    ``pairwise_sum``, the order of ``np.sum`` over a contiguous row):
    blocks (``_block_sum``) of a range halved, at a multiple of eight, until
    they are short enough, their sums added as the halving paired them.
    The recursion runs on an explicit stack (numba's cache does not keep
    recursive functions reliably)."""
    if n <= _PAIRWISE_BLOCK:
        return _block_sum(values, start, n)
    depth = 64
    starts = np.empty(depth, dtype=np.intp)
    counts = np.empty(depth, dtype=np.intp)
    stage = np.zeros(depth, dtype=np.intp)  # halves begun: 1 summing the first, 2 the second
    halves = np.empty((depth, 2))
    top = 0
    starts[0], counts[0] = start, n
    while True:
        m = counts[top]
        if m > _PAIRWISE_BLOCK and stage[top] < 2:
            half = m // 2
            half -= half % 8
            stage[top] += 1
            child = top + 1
            starts[child] = starts[top] if stage[top] == 1 else starts[top] + half
            counts[child] = half if stage[top] == 1 else m - half
            stage[child] = 0
            top = child
            continue
        if m > _PAIRWISE_BLOCK:
            total = halves[top, 0] + halves[top, 1]
        else:
            total = _block_sum(values, starts[top], m)
        if top == 0:
            return total
        top -= 1
        halves[top, stage[top] - 1] = total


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
        total = _pairwise_sum(posterior[r], 0, n)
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
        sizes[r] = 1.0 / _pairwise_sum(squares, 0, n)
    return sizes


@numba.njit(cache=True, error_model="numpy")
def systematic_indices(weights, uniforms):
    """Particle indices (R, P) of systematic resampling, one uniform offset
    U of ``uniforms`` (R,) per row of ``weights`` (R, P): point j = (U + j)
    / P picks the particle whose interval of the normalised cumulative
    weights holds it. As the numpy code did, which searched every row's
    points at once in one array, both cumulative weights and points are
    shifted by the row number before they are compared (the same rounding).
    ValueError unless the weights are finite and non-negative with a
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
    shifted = np.empty(n)
    for r in range(n_rows):
        running = 0.0
        for i in range(n):
            running += weights[r, i]
            shifted[i] = running
        for i in range(n):
            shifted[i] = shifted[i] / running + r
        picked = 0
        for j in range(n):
            point = (uniforms[r] + j) / n + r
            while picked < n and shifted[picked] <= point:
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
        cxy = cxy / n + 0.0
        cyy = cyy / n + 1e-12
        if not cxx > 0:
            raise LinAlgError("roughening needs a positive definite covariance")
        l11 = math.sqrt(cxx)
        l21 = cxy * (1.0 / l11)
        pivot = cyy - l21 * l21
        if not pivot > 0:
            raise LinAlgError("roughening needs a positive definite covariance")
        l22 = math.sqrt(pivot)
        for p in range(n):
            z0 = normals[r, p, 0]
            z1 = normals[r, p, 1]
            out[r, p, 0] = a * particles[r, p, 0] + (1.0 - a) * mean_x + h * (l11 * z0 + 0.0 * z1)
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
