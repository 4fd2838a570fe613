"""The compiled imagined-posterior kernels against the plain numpy expressions they replace (to 1e-12)."""

import dataclasses

import numpy as np
import pytest

from gazedrake.arm_model.qmdp import SuccessModel
from gazedrake.decision import gaze_values as gv
from gazedrake.perception.estimation.triangulation import pose_keys
from gazedrake.perception.model.observation_model import ObservationModel

EYE = np.array([0.063, -0.034, 0.341])
TOLERANCE = 1e-12


def _skewed_model():
    """Anisotropic, correlated, biased cells with a pose-shared fraction."""
    base = ObservationModel.synthetic(EYE)
    scale = np.sqrt(base.covs[:, 0, 0])[:, None, None]
    shape = np.array([[1.5, 0.6], [0.6, 0.8]])
    shared = np.linspace(0.0, 0.6, base.n_cells)
    return ObservationModel(base.bin_edges, base.means + [0.004, -0.003], scale**2 * shape, base.counts, EYE,
                            shared_fractions=shared)


def _belief(rng, n, kind="object", spread=0.015, zero_weights=0):
    centre = np.array([rng.uniform(0.25, 0.55), rng.uniform(-0.3, 0.3)])
    particles = centre + spread * rng.standard_normal((n, 2))
    weights = rng.uniform(0.1, 1.0, n)
    weights[:zero_weights] = 0.0
    height = 0.015 if kind == "container" else 0.02
    return gv.EntityBelief(3, kind, height, particles, weights / weights.sum(), 0.0, 0.0)


def _fixations(rng, n):
    return np.column_stack([rng.uniform(0.2, 0.7, n), rng.uniform(-0.4, 0.4, n), rng.uniform(0.0, 0.03, n)])


def reference_pair_cells(model, fixations, positions):
    """The cells of every pair from the model's own lookup on the repeated pairs."""
    n_fixations, n_positions = len(fixations), len(positions)
    cells = model.cell_index(np.repeat(fixations, n_positions, axis=0), np.tile(positions, (n_fixations, 1)))
    return cells.reshape(n_fixations, n_positions)


def reference_imagined_beliefs(belief, fixations, observations, model):
    """The quadratic-expansion posterior of the numpy implementation, in float64 throughout."""
    keep = belief.weights > 0
    origin = belief.mean
    particles = belief.particles[keep]
    positions = np.column_stack([particles, np.full(len(particles), belief.height)])
    table = model.cell_precisions.take(reference_pair_cells(model, fixations, positions), axis=0)
    predicted = particles[None] + table[..., :2] - origin
    lxx, lxy, lyy = np.moveaxis(table[..., 2:5], -1, 0)
    log_det = table[..., 5]
    repeat = gv.repeat_weights(belief, fixations, model)[:, keep]
    lxx, lxy, lyy = repeat * lxx, repeat * lxy, repeat * lyy
    lin_x = lxx * predicted[..., 0] + lxy * predicted[..., 1]
    lin_y = lxy * predicted[..., 0] + lyy * predicted[..., 1]
    constant = (-0.5 * (predicted[..., 0] * lin_x + predicted[..., 1] * lin_y) - 0.5 * log_det + np.log(repeat)
                + np.log(belief.weights[keep]))
    coefficients = np.stack([-0.5 * lxx, -lxy, -0.5 * lyy, lin_x, lin_y, constant], axis=1)
    ox, oy = np.moveaxis(observations - origin, -1, 0)
    features = np.stack([ox * ox, ox * oy, oy * oy, ox, oy, np.ones_like(ox)], axis=-1)
    weights = features @ coefficients
    weights -= weights.max(axis=-1, keepdims=True)
    weights = np.exp(weights)
    weights /= weights.sum(axis=-1, keepdims=True)
    means = weights @ (particles - origin) + origin
    return gv.ImaginedBeliefs(particles, weights, means)


def reference_location_probability(imagined, success, kind):
    """Posterior-weighted ``SuccessModel.probability`` of each particle's offset from each mean."""
    offsets = imagined.particles[None, None] - imagined.means[..., None, :]
    return np.clip(np.einsum("cmp,cmp->cm", imagined.weights, success.probability(offsets, kind)), 0.0, 1.0)


@pytest.mark.parametrize("n_particles, n_fixations, n_observations, zero_weights, spread", [
    (500, 10, 20, 0, 0.015), (300, 4, 7, 120, 0.04), (1, 1, 1, 0, 0.0), (50, 3, 5, 0, 0.0005), (80, 2, 3, 79, 0.01),
])
def test_imagined_beliefs_are_the_posterior_of_each_imaginary_observation(n_particles, n_fixations, n_observations,
                                                                        zero_weights, spread):
    model = _skewed_model()
    rng = np.random.default_rng(n_particles + n_fixations)
    belief = _belief(rng, n_particles, spread=spread, zero_weights=zero_weights)
    fixations = _fixations(rng, n_fixations)
    # Seen twice from the first fixation's pose before: its likelihood carries a repeat weight.
    belief = dataclasses.replace(belief, pose_sightings=((int(pose_keys(fixations[:1])[0]), 2),))
    observations = gv.imaginary_observations(belief, fixations, model, n_observations, rng)
    observations[0, 0] += 0.3  # far from every particle: all log weights very negative
    imagined = gv.imagined_beliefs(belief, fixations, observations, model)
    expected = reference_imagined_beliefs(belief, fixations, observations, model)
    assert imagined.weights.dtype == np.float64
    np.testing.assert_array_equal(imagined.particles, expected.particles)
    np.testing.assert_allclose(imagined.weights, expected.weights, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(imagined.means, expected.means, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(imagined.weights.sum(axis=-1), 1.0, rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("kind", ["object", "container"])
@pytest.mark.parametrize("reach_error_std", [0.0, 0.003, 0.02])
@pytest.mark.parametrize("release_offset", [(0.0, 0.0), (0.0, -0.02)])
def test_location_probability_matches_the_success_model(kind, reach_error_std, release_offset):
    model = _skewed_model()
    rng = np.random.default_rng(7)
    success = SuccessModel(0.01, reach_error_std, container_half_size=0.05, release_offset=release_offset)
    for spread in (0.002, 0.015, 0.06):  # inside the palm or footprint, across it, far beyond it
        belief = _belief(rng, 400, kind=kind, spread=spread)
        fixations = _fixations(rng, 5)
        observations = gv.imaginary_observations(belief, fixations, model, 9, rng)
        imagined = gv.imagined_beliefs(belief, fixations, observations, model)
        np.testing.assert_allclose(gv.imagined_location_probability(imagined, success, kind),
                                   reference_location_probability(imagined, success, kind), rtol=0, atol=TOLERANCE)


def test_location_probability_at_the_edges_of_the_radial_table():
    success = SuccessModel(0.01, 0.003)
    grid, _ = success._radial_table
    # Particles at squared distances 0, on grid nodes, between nodes, at the grid's end and beyond it.
    squared = np.concatenate([[0.0], grid[[1, 7, 1000]], 0.5 * (grid[10] + grid[11]) + [0.0], grid[-1:],
                              [grid[-1] * 1.0001, 1.0]])
    particles = np.column_stack([np.sqrt(squared), np.zeros(squared.size)])
    weights = np.full((1, 1, squared.size), 1.0 / squared.size)
    imagined = gv.ImaginedBeliefs(particles, weights, np.zeros((1, 1, 2)))
    np.testing.assert_allclose(gv.imagined_location_probability(imagined, success, "object"),
                               reference_location_probability(imagined, success, "object"), rtol=0, atol=TOLERANCE)


def test_box_probability_saturates_where_the_normal_cdf_does():
    """The container's per-axis probability skips erfc beyond +-8.5 sigma; check it on both sides of that band."""
    success = SuccessModel(0.01, 0.003, container_half_size=0.05)
    h, sigma = 0.05, 0.003
    offsets = np.array([0.0, h - 8.6 * sigma, h - 8.4 * sigma, h, h + 8.4 * sigma, h + 8.6 * sigma, 1.0])
    offsets = np.concatenate([offsets, -offsets])
    particles = np.column_stack([offsets, np.zeros(offsets.size)])
    for p in range(offsets.size):
        weights = np.zeros((1, 1, offsets.size))
        weights[0, 0, p] = 1.0
        imagined = gv.ImaginedBeliefs(particles, weights, np.zeros((1, 1, 2)))
        np.testing.assert_allclose(gv.imagined_location_probability(imagined, success, "container"),
                                   reference_location_probability(imagined, success, "container"), rtol=0,
                                   atol=TOLERANCE)


def test_imaginary_observations_are_the_model_samples_bit_for_bit():
    """Drawn from the pair cells, the observations of a first sighting are those ``model.sample`` gives on the
    same draws."""
    model = _skewed_model()
    belief = _belief(np.random.default_rng(8), 300, zero_weights=40)
    fixations = _fixations(np.random.default_rng(9), 6)
    observations = gv.imaginary_observations(belief, fixations, model, 11, np.random.default_rng(10))
    rng = np.random.default_rng(10)
    picks = gv._draw_particles(belief.weights, (6, 11), rng)
    positions = np.column_stack([belief.particles[picks.ravel()], np.full(picks.size, belief.height)])
    expected = model.sample(np.repeat(fixations, 11, axis=0), positions, rng).reshape(6, 11, 2)
    np.testing.assert_array_equal(observations, expected)


def test_best_value_is_the_maximum_of_the_option_values_bit_for_bit(q):
    from gazedrake.arm_model.qmdp import option_values
    from gazedrake.task_model import ArmPosition, ArmState, HandStatus, TableStatus

    masses = np.concatenate([np.random.default_rng(11).uniform(0.0, 1.0, 200), [0.0, 1.0, 1e-300, 1 - 1e-16]])
    for position in ArmPosition:
        for hand in HandStatus:
            for table in TableStatus:
                state = ArmState(position, hand, table)
                expected = option_values(q, state, masses).max(axis=-1)
                np.testing.assert_array_equal(gv.best_value(q, state, masses.reshape(2, -1)), expected.reshape(2, -1))
                assert gv.best_value(q, state, 1.7) == option_values(q, state, 1.0).max()
    with pytest.raises(ValueError):
        gv.best_value(q, state, np.nan)


def test_best_value_takes_each_q_table_as_it_is(q):
    """best_value keeps the constants of each Q row it has seen: a table with other values
    in the same state gets its own."""
    from gazedrake.arm_model.qmdp import option_values
    from gazedrake.task_model import ArmPosition, ArmState, HandStatus, TableStatus

    state = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
    other = q.copy()
    other[state.index] = other[state.index][::-1] - 1.0
    masses = np.linspace(0.0, 1.0, 11)
    for table in (q, other, q):
        np.testing.assert_array_equal(gv.best_value(table, state, masses), option_values(table, state, masses).max(-1))
