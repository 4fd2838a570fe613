"""The observation model's compiled cell lookup and log-likelihood
(``likelihood_kernels``) against the numpy code they replaced
(``particle_reference``): the same cells, and log-likelihoods within a
relative 1e-12 (a few products, an ``atan2`` and a ``log``, whose last
bits differ between libm and numpy's own vectorised versions), over
random queries and the edge cases (an entity at the eye, a
gaze straight down, an entity right behind the gaze (theta_o = -pi wraps
to pi), features exactly on bin edges, coordinates whose squares
overflow, every broadcast of the query rows, grids of one cell and with
a feature of many edges)."""

import numpy as np
import particle_reference as reference
import pytest

from gazedrake.perception.model.observation_model import ObservationModel, default_bin_edges

EYE = np.array([0.06, -0.034, 0.34])

WIDE_EDGES = (
    np.linspace(-1.2, 1.2, 9),            # 7 interior edges: more than the straight-line four
    np.array([-1.3, -0.9, -0.4]),
    np.linspace(-0.9, 0.9, 8),
    np.array([-0.5, 0.5]),                # no interior edge
    np.array([0.2, 0.4, 0.6, 0.8, 1.0, 1.3]),
)


def _model(edges, seed=0):
    rng = np.random.default_rng(seed)
    base = ObservationModel.synthetic(EYE, bin_edges=edges)
    means = rng.normal(0.0, 0.01, (base.n_cells, 2))
    a = rng.normal(0.0, 0.01, (base.n_cells, 2, 2))
    return ObservationModel(edges, means, a @ np.swapaxes(a, 1, 2) + 1e-6 * np.eye(2), base.counts, EYE,
                            shared_fractions=rng.uniform(0.0, 1.0, base.n_cells))


ONE_CELL_EDGES = (np.array([-2.0, 2.0]),) * 4 + (np.array([0.0, 3.0]),)   # no interior edge at all

MODELS = {"default": _model(default_bin_edges()), "wide": _model(WIDE_EDGES, 1), "one_cell": _model(ONE_CELL_EDGES, 2)}


def _edge_positions(model):
    """Entities whose distance from the eye, or whose elevation against a
    level gaze, is exactly a bin edge, and the geometric special cases."""
    r_edges = model.bin_edges[4]
    on_distance = EYE + np.column_stack([r_edges, np.zeros_like(r_edges), np.zeros_like(r_edges)])
    specials = np.array([
        EYE,                                  # at the eye: every direction atan2(0, 0)
        EYE + [0.0, 0.0, -0.4],               # straight below the eye
        EYE + [-0.3, -0.0, 0.0],              # behind the eye
        EYE + [1e200, 1e200, 1e200],          # squares overflow to inf
        EYE + [-1e200, 3.0, -1e200],
        EYE + [1e-300, -1e-300, 1e-300],      # squares underflow to zero
    ])
    return np.concatenate([on_distance, specials])


def _positions(rng, n):
    return np.column_stack([rng.uniform(-0.2, 0.9, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-0.2, 0.2, n)])


def _fixations(rng, n):
    rows = _positions(rng, n)
    rows[:3] = [EYE + [0.0, 0.0, -0.5], EYE + [-0.4, -0.0, -0.1], EYE + [0.4, 0.0, -0.4]]
    return rows


def _assert_same(got, expected):
    """Same dtype and shape; integers (cells) equal, floats within a
    relative 1e-12 (NaN and infinities where numpy has them)."""
    assert got.dtype == expected.dtype and got.shape == expected.shape
    if got.dtype == float:
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)
    else:
        np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("seed", range(3))
def test_cells_are_the_numpy_ones_for_every_broadcast(name, seed):
    model, rng = MODELS[name], np.random.default_rng(seed)
    positions = np.concatenate([_positions(rng, 2000), _edge_positions(model)])
    fixations = _fixations(rng, positions.shape[0])
    for fix, pos in ((fixations, positions), (fixations[5], positions), (fixations[:1], positions),
                     (fixations, positions[7]), (fixations[0], positions[0]), (fixations[:1], positions[:0])):
        _assert_same(model.cell_index(fix, pos), reference.cell_index(model, fix, pos))


def test_an_entity_right_behind_the_gaze_wraps_to_plus_pi():
    """theta_o = atan2(-0.0, negative) = -pi becomes pi: the last theta_o bin, not the first.
    (Gaze along +y, entity along -y: the cross term is 0 * -0.3 - 0.3 * 0 = -0.0.)"""
    model = MODELS["default"]
    fixation = EYE + [0.0, 0.3, -0.3]
    behind = EYE + [0.0, -0.3, -0.3]
    got = model.cell_index(fixation, behind)
    _assert_same(got, reference.cell_index(model, fixation, behind))
    assert np.unravel_index(got[0], model.shape)[2] == model.shape[2] - 1


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("seed", range(3))
def test_log_likelihoods_are_the_numpy_ones_for_every_broadcast(name, seed):
    model, rng = MODELS[name], np.random.default_rng(10 + seed)
    positions = np.concatenate([_positions(rng, 2000), _edge_positions(model)])
    n = positions.shape[0]
    fixations = _fixations(rng, n)
    observations = positions[:, :2] + rng.normal(0.0, 0.02, (n, 2))
    observations[:5] = [[1e300, 0.0], [-1e300, 1e300], [0.0, 1e308], [0.3, 0.1], [np.inf, 0.0]]
    for obs, fix, pos in ((observations, fixations, positions), (observations[3], fixations[5], positions),
                          (observations, fixations[:1], positions), (observations[:1], fixations, positions),
                          (observations[8], fixations[8], positions[8]), (observations, fixations, positions[9]),
                          (observations[:0], fixations[:1], positions[:0])):
        _assert_same(model.log_likelihood(obs, fix, pos), reference.log_likelihood(model, obs, fix, pos))


def test_far_off_and_non_finite_observations_give_what_numpy_gave():
    model = MODELS["default"]
    position = np.array([[0.4, 0.0, 0.02]])
    observations = np.array([[1e300, 0.0], [np.nan, 0.0], [np.inf, 0.0], [0.0, -np.inf]])
    got = model.log_likelihood(observations, EYE + [0.3, 0, -0.3], position)
    assert got[0] == -np.inf and np.isnan(got[1])
    _assert_same(got, reference.log_likelihood(model, observations, EYE + [0.3, 0, -0.3], position))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_fixations_or_positions_are_refused(bad):
    model = MODELS["default"]
    point = np.array([[0.4, 0.0, 0.02], [0.4, 0.1, 0.02]])
    broken = point.copy()
    broken[1, 2] = bad
    with pytest.raises(ValueError, match="fixations must be finite"):
        model.cell_index(broken, point)
    with pytest.raises(ValueError, match="positions .* must be finite"):
        model.log_likelihood(point[:, :2], point, broken)


def test_query_rows_of_a_wrong_width_or_count_are_refused():
    model = MODELS["default"]
    with pytest.raises(ValueError, match="width"):
        model.cell_index(np.zeros((2, 2)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="broadcast"):
        model.cell_index(np.ones((2, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="broadcast"):
        model.log_likelihood(np.zeros((4, 2)), np.ones((1, 3)), np.ones((3, 3)))


def test_log_likelihood_in_given_cells_is_the_one_it_looks_up():
    model, rng = MODELS["default"], np.random.default_rng(4)
    positions = _positions(rng, 700)
    fixation = np.array([0.3, 0.05, 0.02])
    observations = positions[:, :2] + rng.normal(0.0, 0.02, (700, 2))
    cells = model.cell_index(fixation, positions)
    _assert_same(model.log_likelihood(observations, fixation, positions, cells=cells),
                 reference.log_likelihood(model, observations, fixation, positions))
    _assert_same(model.log_likelihood(observations[0], fixation, positions, cells=cells),
                 reference.log_likelihood(model, observations[0], fixation, positions))
    with pytest.raises(ValueError, match="one cell per query"):
        model.log_likelihood(observations, fixation, positions, cells=cells[:-1])
    with pytest.raises(ValueError, match="cells of the model"):
        model.log_likelihood(observations, fixation, positions, cells=np.full(700, model.n_cells))
