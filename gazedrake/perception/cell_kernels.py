"""Compiled cell lookup of the observation model
(``ObservationModel.pair_cells``).

A reward decision looks up the model cell of every (candidate fixation,
particle) pair, about 10 x 500 per entity. The five features of a pair
separate into the gaze's direction and the entity's, so the lookup needs
C + P directions (numpy) and one loop over the C x P pairs that bins them
(here). No fast-math flags: every operation is the numpy expression's
own, in float64, so the cells are those of ``ObservationModel.cell_index``
(``tests/test_observation_model.py`` checks it, edge cases included).
Compiled once and cached on disk (``cache=True``).
"""

import numba
import numpy as np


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
