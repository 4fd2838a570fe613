"""Compiled cell lookup of the observation model
(``ObservationModel.pair_cells``).

A reward decision looks up the model cell of every (candidate fixation,
particle) pair, about 10 x 500 per entity. The five features of a pair
separate into the gaze's direction and the entity's, so the lookup needs
C + P directions and one loop over the C x P pairs that bins them, both
here (``point_pair_cells``). Plain float64 arithmetic, no fast-math flags;
the cells are those of ``ObservationModel.cell_index``
(``tests/test_observation_model.py`` checks it, edge cases included;
``tests/test_cell_kernels.py`` checks the directions against the numpy
expressions they replaced, within a relative 1e-12). Compiled once and
cached on disk (``cache=True``).
"""

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _directions(eye, points, theta, phi, r):
    """Azimuth, elevation and distance of each point (N, 3) from ``eye``
    into ``theta``, ``phi``, ``r`` (N,): ``spherical_features``' theta_o,
    phi_o and r_o against a level gaze straight ahead (theta_g = phi_g =
    0), with the same operations."""
    for i in range(points.shape[0]):
        ox = points[i, 0] - eye[0]
        oy = points[i, 1] - eye[1]
        oz = points[i, 2] - eye[2]
        horizontal = math.sqrt(ox * ox + oy * oy)
        theta[i] = math.atan2(oy, ox)
        phi[i] = math.atan2(oz, horizontal)
        r[i] = math.sqrt(horizontal * horizontal + oz * oz)


@numba.njit(cache=True)
def _all_finite(values):
    for value in values:
        if not math.isfinite(value):
            return False
    return True


@numba.njit(cache=True)
def point_pair_cells(eye, fixations, positions, interior_edges, edge_offsets, strides):
    """Flat model cell (C, P) of every (fixation (C, 3), entity position (P, 3))
    pair seen from ``eye``: the directions of both from the eye
    (``_directions``), binned by ``pair_cells``. A feature that is not
    finite (a point at infinity, or a NaN) is a ValueError."""
    n_gaze, n_entity = fixations.shape[0], positions.shape[0]
    gaze_theta, gaze_phi, gaze_r = np.empty(n_gaze), np.empty(n_gaze), np.empty(n_gaze)
    entity_theta, entity_phi, entity_r = np.empty(n_entity), np.empty(n_entity), np.empty(n_entity)
    _directions(eye, fixations, gaze_theta, gaze_phi, gaze_r)
    _directions(eye, positions, entity_theta, entity_phi, entity_r)
    if not (_all_finite(gaze_theta) and _all_finite(gaze_phi) and _all_finite(entity_theta)
            and _all_finite(entity_phi) and _all_finite(entity_r)):
        raise ValueError("features must be finite")
    return pair_cells(gaze_theta, gaze_phi, entity_theta, entity_phi, entity_r, interior_edges, edge_offsets,
                      strides)


@numba.njit(cache=True)
def _bin(value, interior_edges, start, stop):
    """Number of the interior edges ``interior_edges[start:stop]`` at or below ``value``."""
    count = 0
    for e in range(start, stop):
        if value >= interior_edges[e]:
            count += 1
    return count


@numba.njit(cache=True)
def pair_cells(gaze_theta, gaze_phi, entity_theta, entity_phi, entity_r, interior_edges, edge_offsets, strides):
    """Flat model cell (C, P) of every (gaze, entity) pair from the gazes'
    azimuth and elevation (C,) and the entities' azimuth, elevation and
    distance (P,), all seen from the eye against a level gaze straight ahead.

    The five features are the gaze's own (theta_g, phi_g), the wrapped
    difference of azimuths, the difference of elevations and the distance,
    computed with the same operations as ``spherical_features`` (so the
    cells are ``ObservationModel.cell_index``'s). ``interior_edges`` holds the interior
    bin edges of the five features one after another, feature k's from
    ``edge_offsets[k]`` to ``edge_offsets[k + 1]``; a value's bin is the
    number of interior edges at or below it; ``strides`` (5,) turn bins into
    the flat C-order cell.
    """
    n_gaze, n_entity = gaze_theta.size, entity_theta.size
    cells = np.empty((n_gaze, n_entity), dtype=np.intp)
    two_pi = 2.0 * np.pi
    distance_part = np.empty(n_entity, dtype=np.intp)
    for p in range(n_entity):
        distance_part[p] = strides[4] * _bin(entity_r[p], interior_edges, edge_offsets[4], edge_offsets[5])
    for c in range(n_gaze):
        gaze_part = (strides[0] * _bin(gaze_theta[c], interior_edges, edge_offsets[0], edge_offsets[1])
                     + strides[1] * _bin(gaze_phi[c], interior_edges, edge_offsets[1], edge_offsets[2]))
        for p in range(n_entity):
            shifted = entity_theta[p] - gaze_theta[c] + np.pi
            if shifted < 0.0:
                shifted = shifted + two_pi
            elif shifted >= two_pi:
                shifted = shifted - two_pi
            theta = shifted - np.pi
            if theta == -np.pi:
                theta = np.pi
            phi = entity_phi[p] - gaze_phi[c]
            cells[c, p] = (gaze_part + distance_part[p]
                           + strides[2] * _bin(theta, interior_edges, edge_offsets[2], edge_offsets[3])
                           + strides[3] * _bin(phi, interior_edges, edge_offsets[3], edge_offsets[4]))
    return cells
