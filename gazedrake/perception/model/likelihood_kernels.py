"""Compiled queries of the observation model: the cell of each (fixation,
entity) pair (``ObservationModel.cell_index``) and the log-likelihood of
an observation in it (``ObservationModel.log_likelihood``).

The particle filter asks both for every particle of every entity seen,
500 per sighting: as numpy expressions that is some forty passes over
small arrays, each paying numpy's call overhead; here it is one loop of
plain float64 arithmetic (no fast-math flags; a division by zero follows
numpy's rules, ``error_model="numpy"``). ``tests/test_likelihood_kernels.py``
checks cells and log-likelihoods against the numpy code they replaced,
edge cases included, within stated tolerances. Compiled once and cached on
disk.
"""

import math

import numba
import numpy as np


def padded_edges(bin_edges) -> tuple:
    """The five features' interior bin edges as five tuples of one length
    W, padded with NaN (at or below no value): the form the kernels bin
    with. Tuples, not an array, so that each W compiles to comparisons in
    straight-line code (a loop of run-time length over an array row takes
    as long as the features themselves). W is at least 1: numba types no
    empty tuple here."""
    interior = [tuple(float(e) for e in np.asarray(edges, dtype=float)[1:-1]) for edges in bin_edges]
    width = max(1, *(len(e) for e in interior))
    return tuple(e + (math.nan,) * (width - len(e)) for e in interior)


@numba.njit(cache=True, error_model="numpy")
def _bin(value, edges):
    """Number of ``edges`` (one feature's row of ``padded_edges``) at or
    below ``value``; a NaN is at or above none."""
    count = 0
    for edge in edges:
        count += value >= edge
    return count


@numba.njit(cache=True, error_model="numpy")
def _gazes(eye, fixations, edges, strides):
    """Per fixation (F, 3): its gaze direction's x, y (from the eye), its
    elevation phi_g and the part of the flat cell its own two features
    (theta_g, phi_g) make; computed once for all the entities it is paired with."""
    gazes = np.empty((fixations.shape[0], 4))
    for f in range(fixations.shape[0]):
        gx, gy, gz = fixations[f, 0] - eye[0], fixations[f, 1] - eye[1], fixations[f, 2] - eye[2]
        horizontal_g = math.sqrt(gx * gx + gy * gy)
        theta_g = math.atan2(gy, gx)
        phi_g = math.atan2(gz, horizontal_g)
        gazes[f, 0] = gx
        gazes[f, 1] = gy
        gazes[f, 2] = phi_g
        gazes[f, 3] = strides[0] * _bin(theta_g, edges[0]) + strides[1] * _bin(phi_g, edges[1])
    return gazes


@numba.njit(cache=True, error_model="numpy")
def _cell(eye, gazes, f, x, y, z, edges, strides):
    """Flat model cell of an entity at (x, y, z) seen with the gaze ``f``
    of ``_gazes``: the entity's three features of
    ``observation_model.spherical_features`` binned, added to the gaze's
    part. (Rows are indexed, not sliced: a slice per call costs more than
    the arithmetic.)"""
    gx, gy, phi_g = gazes[f, 0], gazes[f, 1], gazes[f, 2]
    ox, oy, oz = x - eye[0], y - eye[1], z - eye[2]
    horizontal_o = math.sqrt(ox * ox + oy * oy)
    theta_o = math.atan2(gx * oy - gy * ox, gx * ox + gy * oy)
    if theta_o == -np.pi:
        theta_o = np.pi
    phi_o = math.atan2(oz, horizontal_o) - phi_g
    r_o = math.sqrt(horizontal_o * horizontal_o + oz * oz)
    return int(gazes[f, 3]) + (strides[2] * _bin(theta_o, edges[2]) + strides[3] * _bin(phi_o, edges[3])
                               + strides[4] * _bin(r_o, edges[4]))


@numba.njit(cache=True, error_model="numpy")
def _check_finite(fixations, positions):
    """ValueError unless every fixation and position coordinate is finite
    (a NaN feature would fall silently into the first bin)."""
    if not np.all(np.isfinite(fixations)):
        raise ValueError("fixations must be finite")
    if not np.all(np.isfinite(positions)):
        raise ValueError("positions (heights included) must be finite")


@numba.njit(cache=True, error_model="numpy")
def _broadcast_size(a, b):
    """Rows of queries broadcast from arrays of a and b rows (each 1 or
    the larger, which the caller has checked)."""
    if a == 0 or b == 0:
        return 0
    return max(a, b)


@numba.njit(cache=True, error_model="numpy")
def cells(eye, fixations, positions, edges, strides):
    """Flat model cell (N,) of each (fixation, position) pair, fixations
    (F, 3) and positions (M, 3) broadcast against each other (F or M is 1,
    or they are equal; N the larger), all finite (else ValueError).
    ``edges`` are the ``padded_edges``, ``strides`` (5,) turn the five
    bins into the C-order cell."""
    _check_finite(fixations, positions)
    gazes = _gazes(eye, fixations, edges, strides)
    n = _broadcast_size(fixations.shape[0], positions.shape[0])
    f_step = 1 if fixations.shape[0] > 1 else 0
    p_step = 1 if positions.shape[0] > 1 else 0
    out = np.empty(n, dtype=np.intp)
    for i in range(n):
        p = i * p_step
        out[i] = _cell(eye, gazes, i * f_step, positions[p, 0], positions[p, 1], positions[p, 2], edges, strides)
    return out


@numba.njit(cache=True, error_model="numpy")
def _log_density(observed_x, observed_y, x, y, table, cell):
    """log N(observation - (x, y); mean, cov) with the Gaussian of row
    ``cell`` of ``table`` (see ``log_likelihoods``)."""
    z0 = (observed_x - x - table[cell, 0]) / table[cell, 2]
    z1 = (observed_y - y - table[cell, 1] - table[cell, 3] * z0) / table[cell, 4]
    return table[cell, 5] - 0.5 * (z0 * z0 + z1 * z1)


@numba.njit(cache=True, error_model="numpy")
def log_likelihoods(eye, observations, fixations, positions, table, edges, strides):
    """log N(observation - position_xy; mean, cov) (N,) of each query in
    its cell, ``observations`` (O, 2), ``fixations`` (F, 3) and
    ``positions`` (M, 3) broadcast against each other as in ``cells``.
    ``table`` rows are the cells' mean x, mean y, Cholesky factor l11, l21,
    l22 and log normaliser; ``edges`` and ``strides`` are those of ``cells``.
    """
    _check_finite(fixations, positions)
    n = _broadcast_size(observations.shape[0], _broadcast_size(fixations.shape[0], positions.shape[0]))
    o_step = 1 if observations.shape[0] > 1 else 0
    f_step = 1 if fixations.shape[0] > 1 else 0
    p_step = 1 if positions.shape[0] > 1 else 0
    gazes = _gazes(eye, fixations, edges, strides)
    out = np.empty(n)
    for i in range(n):
        p, o = i * p_step, i * o_step
        x, y = positions[p, 0], positions[p, 1]
        cell = _cell(eye, gazes, i * f_step, x, y, positions[p, 2], edges, strides)
        out[i] = _log_density(observations[o, 0], observations[o, 1], x, y, table, cell)
    return out


@numba.njit(cache=True, error_model="numpy")
def log_likelihoods_in_cells(observations, positions, table, cells):
    """``log_likelihoods`` of queries whose cells (N,) were looked up
    before (``cells``), ``observations`` (O, 2) and ``positions`` (M, 3)
    each one row or N. ValueError for other counts or a cell that is not
    a row of ``table``."""
    if observations.shape[0] not in (1, cells.size) or positions.shape[0] not in (1, cells.size):
        raise ValueError("need one cell per query")
    for cell in cells:
        if not 0 <= cell < table.shape[0]:
            raise ValueError("cells must be cells of the model")
    out = np.empty(cells.size)
    o_step = 1 if observations.shape[0] > 1 else 0
    p_step = 1 if positions.shape[0] > 1 else 0
    for i in range(cells.size):
        p, o = i * p_step, i * o_step
        out[i] = _log_density(observations[o, 0], observations[o, 1], positions[p, 0], positions[p, 1],
                              table, cells[i])
    return out
