"""Compiled inner loops of the imagined posteriors (``gaze_values``, eq. 8).

A reward decision weighs, per arm, C candidate fixations x M imaginary
observations x P particles (about 10 x 20 x 500). As numpy expressions these
are some forty calls per arm on arrays of a few hundred to a hundred thousand
elements, each a full pass over memory plus the interpreter's dispatch; here
each stage is one loop nest that keeps a particle row in cache. All
arithmetic is float64. The exponential stays a numpy call between the log
weights and the normalisation, because numpy's vectorised ``exp`` is many
times faster than the scalar one a compiled loop calls.

Every kernel is checked against the plain numpy expression it replaces in
``tests/test_imagination_kernels.py`` (to 1e-12, random inputs and edge
cases). The functions are plain numba ``njit`` functions compiled once and
cached on disk (``cache=True``), so a fresh process loads them without
compiling.
"""

from __future__ import annotations

import math

import numba
import numpy as np

KIND_OBJECT, KIND_CONTAINER = 0, 1
"""``kind`` codes of :func:`success_masses`."""

_NDTR_SATURATION = 8.5
"""|z| beyond which ``ndtr(z)`` is 1.0 or 0.0 to within 1e-17 (see ``_box_axis_probability``)."""


_FAST = {"reassoc", "contract", "nsz", "arcp"}
"""LLVM flags that let the sums over particles vectorise (the order of
addition changes, by a few units in the last place; no NaN or infinity
assumptions, so a -inf log weight still works)."""


@numba.njit(cache=True, fastmath=_FAST)
def log_posteriors(observations_x, observations_y, cells, cell_table, particles, repeat, log_prior, out):
    """Log posterior weights (C, M, P) into ``out``, each row shifted so its maximum is 0.

    ``observations_x/y`` (C, M) and ``particles`` (P, 2) are table
    coordinates; ``cells`` (C, P) the model cell of each (fixation,
    particle); ``cell_table`` rows are (error mean x, y, precision xx, xy,
    yy, log det cov); ``repeat`` (C, P) the repeat weight w of each
    (fixation, particle), positive; ``log_prior`` (P,) the log prior
    weights. The log weight of particle g after observation omega at
    fixation c is

        log prior(g) - 0.5 w (omega - mu)^T Lambda (omega - mu) - 0.5 log det cov + log w,

    mu = g + cell mean, Lambda the cell precision: the log of
    ``weight(g) * N(omega; mu, cov / w)`` up to a constant per row.
    """
    n_fixations, n_observations = observations_x.shape
    n_particles = particles.shape[0]
    mu_x = np.empty(n_particles)
    mu_y = np.empty(n_particles)
    lxx = np.empty(n_particles)
    lxy = np.empty(n_particles)
    lyy = np.empty(n_particles)
    offset = np.empty(n_particles)
    for c in range(n_fixations):
        for p in range(n_particles):
            row = cells[c, p]
            mu_x[p] = particles[p, 0] + cell_table[row, 0]
            mu_y[p] = particles[p, 1] + cell_table[row, 1]
            w = repeat[c, p]
            lxx[p] = w * cell_table[row, 2]
            lxy[p] = w * cell_table[row, 3]
            lyy[p] = w * cell_table[row, 4]
            offset[p] = log_prior[p] - 0.5 * cell_table[row, 5] + math.log(w)
        for m in range(n_observations):
            ox, oy = observations_x[c, m], observations_y[c, m]
            row = out[c, m]
            for p in range(n_particles):
                dx = ox - mu_x[p]
                dy = oy - mu_y[p]
                row[p] = offset[p] - 0.5 * (lxx[p] * dx * dx + 2.0 * lxy[p] * dx * dy + lyy[p] * dy * dy)
            row_max = row[0]
            for p in range(1, n_particles):
                row_max = max(row_max, row[p])
            for p in range(n_particles):
                row[p] -= row_max


@numba.njit(cache=True, fastmath=_FAST)
def normalise_and_mean(weights, particles, means):
    """Scale each row of ``weights`` (C, M, P) to sum 1, in place, and write
    the posterior means (C, M, 2) of ``particles`` (P, 2) into ``means``."""
    n_fixations, n_observations, n_particles = weights.shape
    particles_x = np.ascontiguousarray(particles[:, 0])
    particles_y = np.ascontiguousarray(particles[:, 1])
    for c in range(n_fixations):
        for m in range(n_observations):
            row = weights[c, m]
            total = 0.0
            for p in range(n_particles):
                total += row[p]
            scale = 1.0 / total
            mean_x = 0.0
            mean_y = 0.0
            for p in range(n_particles):
                w = row[p] * scale
                row[p] = w
                mean_x += w * particles_x[p]
                mean_y += w * particles_y[p]
            means[c, m, 0] = mean_x
            means[c, m, 1] = mean_y


def radial_lines(grid: np.ndarray, values: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The piecewise-linear interpolant of ``values`` on the evenly spaced
    ``grid`` (from 0) as (scale, slopes, intercepts): squared distance x
    lies on line ``min(int(x * scale), last)``, whose value there is
    ``slope * x + intercept``. A last line of slope and intercept 0 stands
    for everything from the grid's end on (np.interp's ``right=0``; the
    table's end value, a reach error of 8 std away, is below 1e-14). Where
    rounding puts x in the neighbouring interval, the neighbour's line
    meets it at the shared node, so the value differs by rounding only."""
    slopes = np.diff(values) / np.diff(grid)
    intercepts = values[:-1] - slopes * grid[:-1]
    return ((grid.size - 1) / grid[-1], np.append(slopes, 0.0), np.append(intercepts, 0.0))


@numba.njit(cache=True)
def _ndtr(x):
    """Standard normal cdf, as cephes (scipy) evaluates it: erf near 0, erfc in the tails."""
    z = x * math.sqrt(0.5)
    if abs(z) < math.sqrt(0.5):
        return 0.5 + 0.5 * math.erf(z)
    if z > 0.0:
        return 1.0 - 0.5 * math.erfc(z)
    return 0.5 * math.erfc(-z)


@numba.njit(cache=True)
def _box_axis_probability(offset, half_size, inverse_std):
    """P(|offset + e| <= half_size), e ~ N(0, sigma^2): ndtr((h - d) / sigma) - ndtr((-h - d) / sigma).

    A term whose argument lies beyond +-8.5 is 1.0 or below 1e-17, so it
    is taken as 1 or 0 without evaluating erfc: well inside (both
    saturated) the result is 1.0 exactly, as scipy's is.
    """
    upper = (half_size - offset) * inverse_std
    lower = (-half_size - offset) * inverse_std
    if upper <= -_NDTR_SATURATION or lower >= _NDTR_SATURATION:
        return 0.0
    high = 1.0 if upper >= _NDTR_SATURATION else _ndtr(upper)
    low = 0.0 if lower <= -_NDTR_SATURATION else _ndtr(lower)
    return high - low


@numba.njit(cache=True, fastmath=_FAST)
def success_masses(weights, particles, means, kind, sensitivity, reach_error_std, half_size, radial_scale,
                   radial_slopes, radial_intercepts):
    """p_omega (C, M): the posterior weight of success of an option aimed at each posterior mean.

    ``weights`` (C, M, P) normalised, ``particles`` (P, 2), ``means`` (C, M,
    2). Objects (``kind`` KIND_OBJECT) succeed by ``qmdp.SuccessModel.grasp_probability``
    of the squared distance to the mean: within ``sensitivity`` without a
    reach error, else the tabulated radial probability as lines per
    interval of its grid (see ``radial_lines``). Containers by ``release_probability``:
    within ``half_size`` on both axes, smoothed by the reach error. Clipped
    into [0, 1].
    """
    n_fixations, n_observations, n_particles = weights.shape
    masses = np.empty((n_fixations, n_observations))
    squared_sensitivity = sensitivity * sensitivity
    last = radial_slopes.size - 1
    inverse_std = 1.0 / reach_error_std if reach_error_std > 0.0 else 0.0
    inner = half_size - _NDTR_SATURATION * reach_error_std
    particles_x = np.ascontiguousarray(particles[:, 0])
    particles_y = np.ascontiguousarray(particles[:, 1])
    for c in range(n_fixations):
        for m in range(n_observations):
            row = weights[c, m]
            mean_x, mean_y = means[c, m, 0], means[c, m, 1]
            mass = 0.0
            if kind == KIND_OBJECT and reach_error_std <= 0.0:
                for p in range(n_particles):
                    dx = particles_x[p] - mean_x
                    dy = particles_y[p] - mean_y
                    if dx * dx + dy * dy <= squared_sensitivity:
                        mass += row[p]
            elif kind == KIND_OBJECT:
                for p in range(n_particles):
                    dx = particles_x[p] - mean_x
                    dy = particles_y[p] - mean_y
                    squared = dx * dx + dy * dy
                    line = min(int(squared * radial_scale), last)
                    mass += row[p] * (radial_slopes[line] * squared + radial_intercepts[line])
            elif reach_error_std <= 0.0:
                for p in range(n_particles):
                    if abs(particles_x[p] - mean_x) <= half_size and abs(particles_y[p] - mean_y) <= half_size:
                        mass += row[p]
            else:
                # Particles well inside the footprint on both axes succeed with probability 1.0 (both
                # normal cdf terms saturate): one vectorised pass sums them; the others, few, are
                # evaluated one by one.
                outside = 0
                for p in range(n_particles):
                    if abs(particles_x[p] - mean_x) <= inner and abs(particles_y[p] - mean_y) <= inner:
                        mass += row[p]
                    else:
                        outside += 1
                if outside:
                    for p in range(n_particles):
                        dx = particles_x[p] - mean_x
                        dy = particles_y[p] - mean_y
                        if not (abs(dx) <= inner and abs(dy) <= inner):
                            mass += row[p] * (_box_axis_probability(dx, half_size, inverse_std)
                                              * _box_axis_probability(dy, half_size, inverse_std))
            masses[c, m] = min(max(mass, 0.0), 1.0)
    return masses
