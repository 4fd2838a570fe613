"""The compiled cell lookup of every (fixation, position) pair against the
numpy directions it replaced (directions to a relative 1e-12; cells the
same, the test inputs lying off the bin edges by far more)."""

import numpy as np
import pytest

from gazedrake.perception.model import cell_kernels
from gazedrake.perception.model.observation_model import ObservationModel

EYE = np.array([0.063, -0.034, 0.341])


def reference_directions(eye, points):
    """Azimuth, elevation and distance from ``eye`` as numpy computed them."""
    ox, oy, oz = (np.atleast_2d(points) - eye).T
    horizontal = np.sqrt(ox * ox + oy * oy)
    return np.arctan2(oy, ox), np.arctan2(oz, horizontal), np.sqrt(horizontal * horizontal + oz * oz)


def reference_pair_cells(model, fixations, positions):
    """The numpy directions binned by the compiled ``cell_kernels.pair_cells``."""
    gaze_theta, gaze_phi, _ = reference_directions(model.eye_position, fixations)
    entity_theta, entity_phi, entity_r = reference_directions(model.eye_position, positions)
    interior, offsets, strides = model._packed_edges
    return cell_kernels.pair_cells(gaze_theta, gaze_phi, entity_theta, entity_phi, entity_r,
                                   interior, offsets, strides)


def _points(rng, n):
    """Points about the table, some behind, beside and level with the eye."""
    points = np.column_stack([rng.uniform(-0.3, 0.9, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-0.1, 0.5, n)])
    points[::7, 2] = EYE[2]
    points[1::11, 1] = EYE[1]
    return points


@pytest.mark.parametrize("seed", range(20))
def test_directions_are_the_numpy_ones(seed):
    points = _points(np.random.default_rng(seed), 2000)
    theta, phi, r = np.empty(2000), np.empty(2000), np.empty(2000)
    cell_kernels._directions(EYE, points, theta, phi, r)
    for mine, expected in zip((theta, phi, r), reference_directions(EYE, points)):
        np.testing.assert_allclose(mine, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(10))
def test_point_pair_cells_are_the_numpy_directions_binned(seed):
    rng = np.random.default_rng(seed)
    model = ObservationModel.synthetic(EYE)
    fixations, positions = _points(rng, 12), _points(rng, 300)
    interior, offsets, strides = model._packed_edges
    cells = cell_kernels.point_pair_cells(EYE, fixations, positions, interior, offsets, strides)
    np.testing.assert_array_equal(cells, reference_pair_cells(model, fixations, positions))


def test_a_position_not_finite_is_refused():
    model = ObservationModel.synthetic(EYE)
    interior, offsets, strides = model._packed_edges
    with pytest.raises(ValueError, match="finite"):
        cell_kernels.point_pair_cells(EYE, np.array([[0.4, 0.0, 0.0]]), np.array([[0.4, 0.0, 0.0], [np.inf, 0, 0]]),
                                      interior, offsets, strides)
