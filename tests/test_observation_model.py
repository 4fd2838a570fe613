"""Tests of the learnt observation model: features, fitting, lookup, sampling, likelihood, files."""

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from gazedrake.perception.model.observation_model import (
    COVARIANCE_FLOOR,
    DEFAULT_STD,
    FORMAT_VERSION,
    ObservationModel,
    default_bin_edges,
    spherical_features,
)

EYE = np.array([0.06, -0.034, 0.34])
TABLE_Z = -0.063  # object centre height on the iCub_SIM table

# A small grid (2 x 2 x 3 x 2 x 2 = 48 cells) keeps fitting tests fast.
SMALL_EDGES = (
    np.array([-1.0, 0.0, 1.0]),
    np.array([-1.2, -0.8, -0.4]),
    np.array([-0.6, -0.05, 0.05, 0.6]),
    np.array([-0.5, 0.0, 0.5]),
    np.array([0.3, 0.6, 0.9]),
)
SMALL_SHAPE = (2, 2, 3, 2, 2)


def _cell_centres(edges):
    """Feature row (C, 5) at the centre of every cell, in flat C order."""
    mids = [0.5 * (e[:-1] + e[1:]) for e in edges]
    grids = np.meshgrid(*mids, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def _random_gaussians(rng, n_cells):
    means = rng.normal(0.0, 0.01, (n_cells, 2))
    a = rng.normal(0.0, 0.006, (n_cells, 2, 2))
    covs = a @ np.swapaxes(a, 1, 2) + 1e-5 * np.eye(2)
    return means, covs


def _draw(rng, edges, means, covs, per_cell):
    """Synthetic training set: ``per_cell`` points at each cell centre with offsets from its Gaussian."""
    centres = _cell_centres(edges)
    cells = np.repeat(np.arange(len(centres)), per_cell)
    chol = np.linalg.cholesky(covs)
    z = rng.standard_normal((cells.size, 2))
    offsets = means[cells] + np.einsum("nij,nj->ni", chol[cells], z)
    return centres[cells], offsets


@pytest.fixture
def fitted():
    rng = np.random.default_rng(1)
    means, covs = _random_gaussians(rng, math.prod(SMALL_SHAPE))
    features, offsets = _draw(rng, SMALL_EDGES, means, covs, per_cell=2000)
    return ObservationModel.fit_features(features, offsets, EYE, SMALL_EDGES), means, covs


def test_features_signs_and_distance():
    fixation = np.array([0.45, -0.034, TABLE_Z])
    left = np.array([0.45, 0.10, TABLE_Z])
    right = np.array([0.45, -0.15, TABLE_Z])
    nearer = np.array([0.30, -0.034, TABLE_Z])  # nearer on the table = lower in view
    f = spherical_features(EYE, fixation, np.stack([left, right, nearer, fixation]))
    assert f.shape == (4, 5)
    assert f[0, 2] > 0 and f[1, 2] < 0 and abs(f[2, 2]) < 1e-12
    assert f[2, 3] < 0
    np.testing.assert_allclose(f[3, 2:4], 0.0, atol=1e-12)
    np.testing.assert_allclose(f[:, 4], np.linalg.norm(np.stack([left, right, nearer, fixation]) - EYE, axis=1))
    d = fixation - EYE
    np.testing.assert_allclose(f[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(f[:, 1], math.atan2(d[2], math.hypot(d[0], d[1])))
    assert f[0, 1] < 0  # looking down at the table


def test_features_azimuth_wraps_across_pi():
    eye = np.zeros(3)
    fixation = np.array([-1.0, 1e-3, 0.0])  # azimuth just below pi
    entity = np.array([-1.0, -1e-3, 0.0])  # azimuth just above -pi: left when facing -x
    theta_o = spherical_features(eye, fixation, entity)[0, 2]
    assert theta_o == pytest.approx(2e-3, rel=1e-3)
    behind = spherical_features(eye, np.array([1.0, 0.0, 0.0]), np.array([-1.0, -0.0, 0.0]))[0, 2]
    assert behind == pytest.approx(math.pi)


def test_features_broadcast_either_way():
    fixations = np.array([[0.4, 0.0, TABLE_Z], [0.5, 0.1, TABLE_Z]])
    entity = np.array([0.45, 0.05, TABLE_Z])
    many = spherical_features(EYE, fixations, entity)
    one_by_one = np.concatenate([spherical_features(EYE, f, entity) for f in fixations])
    np.testing.assert_allclose(many, one_by_one)


def test_default_grid_has_405_cells():
    model = ObservationModel.synthetic(EYE)
    assert model.shape == (3, 3, 5, 3, 3) and model.n_cells == 405
    assert len(default_bin_edges()) == 5


def test_fit_recovers_cell_gaussians(fitted):
    model, means, covs = fitted
    n = 2000
    std_err_mean = np.sqrt(np.diagonal(covs, axis1=1, axis2=2) / n)
    assert np.all(np.abs(model.means - means) < 4.5 * std_err_mean)
    # Var of a sample covariance entry: (s_ii s_jj + s_ij^2) / (n - 1).
    var_cov = (np.einsum("cii,cjj->cij", covs, covs) + covs**2) / (n - 1)
    assert np.all(np.abs(model.covs - covs) < 4.5 * np.sqrt(var_cov))
    np.testing.assert_array_equal(model.counts, n)


def test_fit_from_geometry_matches_fit_from_features():
    rng = np.random.default_rng(2)
    truths = np.column_stack([rng.uniform(0.3, 0.65, 3000), rng.uniform(-0.3, 0.3, 3000), np.full(3000, TABLE_Z)])
    fixations = np.column_stack([rng.uniform(0.3, 0.65, 3000), rng.uniform(-0.3, 0.3, 3000), np.full(3000, TABLE_Z)])
    estimates = truths[:, :2] + rng.normal(0.0, 0.005, (3000, 2))
    a = ObservationModel.fit(EYE, fixations, truths, estimates, metadata="scenario: x")
    features = spherical_features(EYE, fixations, truths)
    b = ObservationModel.fit_features(features, estimates - truths[:, :2], EYE)
    np.testing.assert_allclose(a.means, b.means)
    np.testing.assert_allclose(a.covs, b.covs)
    np.testing.assert_array_equal(a.counts, b.counts)
    assert a.counts.sum() == 3000 and a.metadata == "scenario: x"


def test_sparse_cells_borrow_nearest_populated_cell():
    rng = np.random.default_rng(3)
    centres = _cell_centres(SMALL_EDGES)
    populated = [0, 47]  # opposite corners of the grid
    features = np.repeat(centres[populated], [50, 80], axis=0)
    offsets = np.concatenate([rng.normal(0.01, 0.002, (50, 2)), rng.normal(-0.02, 0.004, (80, 2))])
    sparse = np.concatenate([features, centres[[1, 2, 46]]])  # a few stragglers below min_count
    offsets = np.concatenate([offsets, np.full((3, 2), 9.0)])
    model = ObservationModel.fit_features(sparse, offsets, EYE, SMALL_EDGES, min_count=20)
    assert np.all(np.isfinite(model.means)) and np.all(np.isfinite(model.covs))
    near_first = np.ravel_multi_index((0, 0, 0, 0, 1), SMALL_SHAPE)  # one bin from cell 0
    near_last = np.ravel_multi_index((1, 1, 2, 1, 0), SMALL_SHAPE)  # one bin from cell 47
    np.testing.assert_array_equal(model.means[near_first], model.means[0])
    np.testing.assert_array_equal(model.means[near_last], model.means[47])
    np.testing.assert_array_equal(model.covs[2], model.covs[0])
    assert abs(model.means[0, 0] - 0.01) < 0.002 and abs(model.means[47, 0] + 0.02) < 0.002
    # Squared index distance 3 to both corners: the cell with more data (47, 80 points) wins the tie.
    for tie in [(0, 0, 1, 1, 1), (0, 1, 1, 1, 0)]:
        np.testing.assert_array_equal(model.means[np.ravel_multi_index(tie, SMALL_SHAPE)], model.means[47])


def test_no_populated_cell_gives_broad_default():
    model = ObservationModel.fit_features(np.zeros((5, 5)), np.ones((5, 2)), EYE, SMALL_EDGES, min_count=20)
    np.testing.assert_array_equal(model.means, 0.0)
    np.testing.assert_allclose(model.covs, np.broadcast_to(DEFAULT_STD**2 * np.eye(2), model.covs.shape))


def test_degenerate_cell_is_floored_positive_definite():
    features = np.tile(_cell_centres(SMALL_EDGES)[:1], (30, 1))
    t = np.linspace(-0.01, 0.01, 30)
    offsets = np.column_stack([t, 2 * t])  # collinear: singular sample covariance
    model = ObservationModel.fit_features(features, offsets, EYE, SMALL_EDGES)
    eigenvalues = np.linalg.eigvalsh(model.covs)
    assert np.all(eigenvalues >= COVARIANCE_FLOOR * (1 - 1e-9))
    ll = model.log_likelihood(np.array([0.41, 0.0]), np.array([0.4, 0.0, TABLE_Z]), np.array([[0.4, 0.0, TABLE_Z]]))
    assert np.all(np.isfinite(ll))


def test_out_of_range_features_clamp_to_edge_cells(fitted):
    model = fitted[0]
    low = np.array([[-9.0, -9.0, -9.0, -9.0, -9.0]])
    high = np.array([[9.0, 9.0, 9.0, 9.0, 9.0]])
    assert model.feature_cells(low)[0] == 0
    assert model.feature_cells(high)[0] == model.n_cells - 1
    mixed = np.array([[9.0, -9.0, 0.0, 9.0, -9.0]])
    assert model.feature_cells(mixed)[0] == np.ravel_multi_index((1, 0, 1, 1, 0), SMALL_SHAPE)
    centres = _cell_centres(SMALL_EDGES)
    np.testing.assert_array_equal(model.feature_cells(centres), np.arange(model.n_cells))


def test_out_of_range_training_data_lands_in_edge_cells():
    features = np.array([[-5.0, -5.0, -5.0, -5.0, -5.0]] * 25 + [[5.0] * 5] * 25)
    offsets = np.concatenate([np.full((25, 2), 0.001), np.full((25, 2), -0.002)])
    model = ObservationModel.fit_features(features, offsets, EYE, SMALL_EDGES)
    assert model.counts[0] == 25 and model.counts[-1] == 25
    np.testing.assert_allclose(model.means[0], 0.001)
    np.testing.assert_allclose(model.means[-1], -0.002)


def test_cell_index_and_gaussians_follow_geometry(fitted):
    model = fitted[0]
    rng = np.random.default_rng(4)
    fixations = np.column_stack([rng.uniform(0.3, 0.6, 50), rng.uniform(-0.3, 0.3, 50), np.full(50, TABLE_Z)])
    positions = fixations + np.column_stack([rng.normal(0, 0.1, (50, 2)), np.zeros(50)])
    cells = model.cell_index(fixations, positions)
    np.testing.assert_array_equal(cells, model.feature_cells(spherical_features(EYE, fixations, positions)))
    means, covs = model.gaussians(fixations, positions)
    np.testing.assert_array_equal(means, model.means[cells])
    np.testing.assert_array_equal(covs, model.covs[cells])


def _pair_cells_by_cell_index(model, fixations, positions):
    """The cells of every pair from ``cell_index`` on the repeated pairs."""
    n_fixations, n_positions = len(fixations), len(positions)
    cells = model.cell_index(np.repeat(fixations, n_positions, axis=0), np.tile(positions, (n_fixations, 1)))
    return cells.reshape(n_fixations, n_positions)


def test_each_pair_is_in_the_models_cell_also_behind_the_eye_on_the_gaze_line_and_at_the_fixation():
    model = ObservationModel.synthetic(EYE)
    rng = np.random.default_rng(0)
    fixations = np.column_stack([rng.uniform(0.2, 0.7, 30), rng.uniform(-0.4, 0.4, 30), rng.uniform(0.0, 0.03, 30)])
    positions = np.column_stack([rng.uniform(-0.2, 0.9, 400), rng.uniform(-0.8, 0.8, 400), np.full(400, 0.02)])
    # Edge cases: an entity straight behind the eye (azimuth difference of pi), one on the gaze line,
    # and one exactly at a fixation.
    behind = np.array([[EYE[0] - 0.3, EYE[1], 0.02], [0.5, EYE[1], 0.02], fixations[0]])
    positions = np.vstack([positions, behind])
    np.testing.assert_array_equal(model.pair_cells(fixations, positions),
                                  _pair_cells_by_cell_index(model, fixations, positions))


def test_a_non_finite_fixation_has_no_pair_cell():
    model = ObservationModel.synthetic(EYE)
    with pytest.raises(ValueError):
        model.pair_cells(np.array([[np.nan, 0.0, 0.0]]), np.array([[0.4, 0.0, 0.02]]))


def test_sample_follows_cell_gaussian(fitted):
    model = fitted[0]
    rng = np.random.default_rng(5)
    fixation = np.array([0.45, 0.0, TABLE_Z])
    positions = np.tile([0.40, 0.12, TABLE_Z], (200_000, 1))
    samples = model.sample(fixation, positions, rng)
    mean, cov = model.gaussians(fixation, positions[:1])
    n = len(samples)
    std_err = np.sqrt(np.diag(cov[0]) / n)
    assert np.all(np.abs(samples.mean(axis=0) - positions[0, :2] - mean[0]) < 4.5 * std_err)
    np.testing.assert_allclose(np.cov(samples.T), cov[0], rtol=0.02, atol=0.02 * np.abs(cov[0]).max())


def test_log_likelihood_matches_scipy(fitted):
    model = fitted[0]
    rng = np.random.default_rng(6)
    fixations = np.column_stack([rng.uniform(0.3, 0.6, 40), rng.uniform(-0.3, 0.3, 40), np.full(40, TABLE_Z)])
    positions = np.column_stack([rng.uniform(0.3, 0.6, 40), rng.uniform(-0.3, 0.3, 40), np.full(40, TABLE_Z)])
    observations = positions[:, :2] + rng.normal(0, 0.01, (40, 2))
    means, covs = model.gaussians(fixations, positions)
    expected = [
        multivariate_normal(m, c).logpdf(o - p[:2])
        for m, c, o, p in zip(means, covs, observations, positions)
    ]
    ll = model.log_likelihood(observations, fixations, positions)
    np.testing.assert_allclose(ll, expected, rtol=1e-10)
    np.testing.assert_allclose(model.likelihood(observations, fixations, positions), np.exp(expected), rtol=1e-9)
    # One observation against many hypotheses broadcasts.
    single = model.log_likelihood(observations[0], fixations[0], positions)
    expected_single = [
        multivariate_normal(m, c).logpdf(observations[0] - p[:2])
        for m, c, p in zip(*model.gaussians(fixations[0], positions), positions)
    ]
    np.testing.assert_allclose(single, expected_single, rtol=1e-10)


def test_far_observation_is_minus_inf_not_nan(fitted):
    model = fitted[0]
    ll = model.log_likelihood(np.array([1e300, -1e300]), np.array([0.4, 0.0, TABLE_Z]), np.array([[0.4, 0.0, TABLE_Z]]))
    assert ll[0] == -np.inf


def test_synthetic_model_is_sharp_in_the_fovea():
    model = ObservationModel.synthetic(EYE, foveal_std=0.003, peripheral_std=0.02)
    fixation = np.array([0.45, 0.0, TABLE_Z])
    _, fovea = model.gaussians(fixation, fixation)
    _, periphery = model.gaussians(fixation, np.array([0.45, 0.35, TABLE_Z]))
    np.testing.assert_allclose(fovea[0], 0.003**2 * np.eye(2))
    assert periphery[0, 0, 0] > fovea[0, 0, 0]
    assert np.sqrt(model.covs[:, 0, 0]).max() == pytest.approx(0.02)


def test_save_load_round_trip(tmp_path, fitted):
    model = fitted[0]
    model.metadata = "random_seed: 7\nobservation_noise: 1.0\n"
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = ObservationModel.load(path)
    for a, b in zip(loaded.bin_edges, model.bin_edges):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(loaded.means, model.means)
    np.testing.assert_array_equal(loaded.covs, model.covs)
    np.testing.assert_array_equal(loaded.counts, model.counts)
    np.testing.assert_array_equal(loaded.eye_position, model.eye_position)
    assert loaded.metadata == model.metadata
    with np.load(path) as data:
        assert int(data["format_version"]) == FORMAT_VERSION


@pytest.mark.parametrize("version", [1, 2, FORMAT_VERSION + 1])
def test_load_refuses_other_versions(tmp_path, fitted, version):
    """Only the current format is read: every file in models/ is version
    3, the readers of versions 1 and 2 are gone."""
    path = tmp_path / "model.npz"
    fitted[0].save(path)
    with np.load(path) as data:
        contents = dict(data)
    contents["format_version"] = np.int64(version)
    np.savez(path, **contents)
    with pytest.raises(ValueError, match="format"):
        ObservationModel.load(path)


def test_bad_inputs_are_rejected():
    with pytest.raises(ValueError):
        ObservationModel.fit_features(np.full((3, 5), np.nan), np.zeros((3, 2)), EYE, SMALL_EDGES)
    with pytest.raises(ValueError):
        ObservationModel.fit_features(np.zeros((3, 5)), np.zeros((3, 2)), EYE, SMALL_EDGES[:4])
    with pytest.raises(ValueError):
        ObservationModel.fit_features(np.zeros((3, 5)), np.zeros((3, 2)), EYE, SMALL_EDGES, min_count=1)
