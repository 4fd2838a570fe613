"""Tests of the value of information of a fixation (eqs. 4-8) and the search value."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazedrake.arm_model.qmdp import SuccessModel, location_probability, option_values, particle_mass_within
from gazedrake.decision import gaze_values as gv
from gazedrake.messages import ArmOutlook
from gazedrake.perception.memory.particle_filter import EntityBelief, reweight
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.task_model import ArmPosition, ArmState, HandStatus, Option, TableStatus

EYE = np.array([0.063, -0.034, 0.341])
OBJECT_Z = 0.02
SENSITIVITY = 0.01
SUCCESS = SuccessModel(SENSITIVITY)
GAMMA, CYCLE = 0.9, 0.75
ABOUT_TO_GRASP = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
IDLE = ArmState(ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.EMPTY)
GRASPER = ArmOutlook("right", ABOUT_TO_GRASP, entity_id=3)
SEARCHER = ArmOutlook("left", IDLE, needs_search=True)
CENTRE = np.array([0.4, -0.15])
AT_CENTRE = np.append(CENTRE, OBJECT_Z)


def _belief(spread, centre=CENTRE, n=500, seed=0, weights=None):
    rng = np.random.default_rng(seed)
    particles = np.asarray(centre) + spread * rng.standard_normal((n, 2))
    weights = np.full(n, 1 / n) if weights is None else np.asarray(weights) / np.sum(weights)
    return EntityBelief(3, "object", OBJECT_Z, particles, weights, 0.0, 0.0)


def _skewed_model():
    """Anisotropic, correlated, biased cells: observations that test the sampler properly."""
    base = ObservationModel.synthetic(EYE)
    scale = np.sqrt(base.covs[:, 0, 0])[:, None, None]
    shape = np.array([[1.5, 0.6], [0.6, 0.8]])
    return ObservationModel(base.bin_edges, base.means + [0.004, -0.003], scale**2 * shape, base.counts, EYE)


# --- current value (eqs. 2-3) -------------------------------------------------

def test_location_probability_is_the_mass_near_the_belief_mean():
    b = _belief(0.01)
    assert location_probability(b, SUCCESS) == pytest.approx(
        particle_mass_within(b.particles, b.weights, b.mean, SENSITIVITY))


def test_current_value_follows_qmdp(q):
    certain, vague = _belief(0.001), _belief(0.03)
    assert gv.current_value(q, GRASPER, certain, SUCCESS) == pytest.approx(q[ABOUT_TO_GRASP.index].max())
    p = location_probability(vague, SUCCESS)
    assert gv.current_value(q, GRASPER, vague, SUCCESS) == pytest.approx(
        option_values(q, ABOUT_TO_GRASP, p).max())
    assert gv.current_value(q, GRASPER, vague, SUCCESS) == pytest.approx(
        q[ABOUT_TO_GRASP.index, Option.MOVE_TO_OBJECT])  # too unsure to grasp
    ungated = ArmOutlook("right", ABOUT_TO_GRASP)
    assert gv.current_value(q, ungated, None, SUCCESS) == pytest.approx(q[ABOUT_TO_GRASP.index].max())


def test_an_arm_that_needs_search_has_no_gating_entity():
    with pytest.raises(ValueError):
        ArmOutlook("left", IDLE, entity_id=2, needs_search=True)


# --- imaginary observations and posteriors (eq. 8) ---------------------------

def test_imaginary_observations_follow_the_observation_model():
    model = _skewed_model()
    point = _belief(0.0)  # every particle at CENTRE
    fixation = np.array([[0.45, -0.05, 0.0]])  # CENTRE lies in the periphery
    obs = gv.imaginary_observations(point, fixation, model, 20_000, np.random.default_rng(1))
    assert obs.shape == (1, 20_000, 2)
    mean, cov = model.gaussians(fixation, AT_CENTRE[None])
    sample = obs[0]
    standard_error = np.sqrt(np.diag(cov[0]) / len(sample))
    np.testing.assert_array_less(np.abs(sample.mean(axis=0) - (CENTRE + mean[0])), 5 * standard_error)
    np.testing.assert_allclose(np.cov(sample, rowvar=False), cov[0], rtol=0.05)


def test_imaginary_observations_pick_particles_by_weight():
    centres = np.array([[0.4, -0.15], [0.4, 0.15]])
    b = EntityBelief(3, "object", OBJECT_Z, centres, np.array([0.8, 0.2]), 0.0, 0.0)
    sharp = ObservationModel.synthetic(EYE, foveal_std=0.001, peripheral_std=0.001)
    obs = gv.imaginary_observations(b, np.array([[0.4, 0.0, 0.0]]), sharp, 10_000, np.random.default_rng(2))
    near_first = np.mean(np.linalg.norm(obs[0] - centres[0], axis=1) < 0.05)
    assert near_first == pytest.approx(0.8, abs=4 * np.sqrt(0.8 * 0.2 / 10_000))


def test_each_fixation_and_entity_pair_is_in_the_cell_the_model_looks_up(model):
    rng = np.random.default_rng(3)
    fixations = np.column_stack([rng.uniform(0.2, 0.8, 40), rng.uniform(-0.5, 0.5, 40), rng.uniform(0, 0.05, 40)])
    positions = np.column_stack([rng.uniform(-0.2, 0.9, 300), rng.uniform(-0.8, 0.8, 300), np.full(300, OBJECT_Z)])
    expected = model.cell_index(np.repeat(fixations, 300, axis=0), np.tile(positions, (40, 1)))
    np.testing.assert_array_equal(model.pair_cells(fixations, positions), expected.reshape(40, 300))


def test_imagined_posterior_equals_bayes_rule():
    model = _skewed_model()
    rng = np.random.default_rng(4)
    b = _belief(0.015, n=60, weights=rng.uniform(0.1, 1.0, 60))
    fixations = np.array([[0.4, -0.15, 0.02], [0.5, 0.0, 0.0], [0.3, -0.3, 0.0]])
    obs = gv.imaginary_observations(b, fixations, model, 4, rng)
    imagined = gv.imagined_beliefs(b, fixations, obs, model)
    for c, fixation in enumerate(fixations):
        for m in range(4):
            ll = model.log_likelihood(obs[c, m], fixation, np.column_stack([b.particles, np.full(60, OBJECT_Z)]))
            expected, explained = reweight(b.weights, ll)
            assert explained
            np.testing.assert_allclose(imagined.weights[c, m], expected, rtol=2e-3, atol=1e-7)
            np.testing.assert_allclose(imagined.means[c, m], expected @ b.particles, atol=1e-6)
            assert gv.imagined_location_probability(imagined, SUCCESS)[c, m] == pytest.approx(
                particle_mass_within(b.particles, expected, imagined.means[c, m], SENSITIVITY), abs=1e-4)


def test_zero_weight_particles_drop_out_of_the_posterior(model):
    weights = np.ones(100)
    weights[:50] = 0.0
    b = _belief(0.01, n=100, weights=weights)
    fixation = AT_CENTRE[None]
    observations = gv.imaginary_observations(b, fixation, model, 3, np.random.default_rng(5))
    imagined = gv.imagined_beliefs(b, fixation, observations, model)
    assert imagined.particles.shape == (50, 2)
    np.testing.assert_array_equal(imagined.particles, b.particles[50:])


# --- V^p -----------------------------------------------------------------------

def test_looking_at_an_uncertain_target_is_worth_more_than_not_looking(q, model):
    b = _belief(0.015)
    fixations = np.array([AT_CENTRE, [0.3, 0.4, 0.0]])
    current = gv.current_value(q, GRASPER, b, SUCCESS)
    values = gv.fixation_values(q, GRASPER, b, fixations, model, 20, SUCCESS, np.random.default_rng(6),
                                np.array([True, False]))
    assert values[0] > current + 0.2
    assert values[1] == current  # out of view: the belief does not change


def test_a_certain_target_gains_nothing(q, model):
    b = _belief(0.001)
    fixations = np.array([AT_CENTRE, [0.45, -0.05, 0.0]])
    current = gv.current_value(q, GRASPER, b, SUCCESS)
    values = gv.fixation_values(q, GRASPER, b, fixations, model, 20, SUCCESS, np.random.default_rng(7),
                                np.ones(2, bool))
    np.testing.assert_allclose(values, current, atol=1e-5)


def test_an_ungated_arm_gets_its_current_value_everywhere(q, model):
    ungated = ArmOutlook("right", ABOUT_TO_GRASP)
    values = gv.fixation_values(q, ungated, None, AT_CENTRE[None], model, 20, SUCCESS,
                                np.random.default_rng(8), np.array([True]))
    assert values.tolist() == [pytest.approx(q[ABOUT_TO_GRASP.index].max())]


def test_the_fovea_is_worth_more_than_the_periphery(q, model):
    b = _belief(0.012)
    fixations = np.array([AT_CENTRE, [0.45, 0.05, 0.0]])
    values = gv.fixation_values(q, GRASPER, b, fixations, model, 200, SUCCESS, np.random.default_rng(9),
                                np.ones(2, bool))
    assert values[0] > values[1]


@settings(max_examples=25, deadline=None)
@given(st.floats(0.002, 0.04), st.floats(0.3, 0.6), st.floats(-0.3, 0.3), st.integers(0, 2**31))
def test_a_look_at_the_target_never_loses_value(q, model, spread, x, y, seed):
    """E_omega[max_o V(p_omega)] >= max_o V(p) (value of information is not negative), up to
    the Monte Carlo noise of 20 observations: 1e-3 reward units (the
    worst seen over 600 seeded draws was -2.5e-4)."""
    b = _belief(spread, centre=(x, y), seed=seed % 1000)
    current = gv.current_value(q, GRASPER, b, SUCCESS)
    value = gv.fixation_values(q, GRASPER, b, b.position3[None], model, 20, SUCCESS,
                               np.random.default_rng(seed), np.array([True]))[0]
    assert value > current - 1e-3


def test_uncertainty_reduction(model):
    vague, point = _belief(0.02), _belief(0.0)
    fixations = np.array([AT_CENTRE, [0.45, 0.05, 0.0], [0.3, 0.4, 0.0]])
    in_view = np.array([True, True, False])
    reduction = gv.uncertainty_reduction(vague, fixations, model, 50, np.random.default_rng(10), in_view)
    assert reduction[0] > reduction[1] > 0.0 and reduction[2] == 0.0
    assert reduction[0] <= np.trace(vague.covariance)
    np.testing.assert_allclose(
        gv.uncertainty_reduction(point, fixations, model, 50, np.random.default_rng(10), in_view), 0.0, atol=1e-12)


# --- gains (eqs. 4-7) ------------------------------------------------------------

def test_gain_and_arm_selection():
    right = gv.ArmGain("right", -2.0, np.array([-2.0, -1.5, -1.9]))
    left = gv.ArmGain("left", -1.0, np.array([-1.0, -0.8, -0.7]))
    assert (right.best, right.gain) == (1, pytest.approx(0.5))
    assert (left.best, left.gain) == (2, pytest.approx(0.3))
    assert gv.select_arm([right, left]) == 0
    assert gv.select_arm([left, right]) == 1


# --- search value ------------------------------------------------------------------

def test_new_entity_probability_counts_expected_objects():
    """k objects expected since the view was seen, each on the arm's side
    with probability 1/2: at least one is there with 1 - 2^-k."""
    p = gv.new_entity_probability(np.array([0.0, 1.0, 2.0, 3.0, np.inf]))
    np.testing.assert_allclose(p, [0.0, 0.5, 0.75, 0.875, 1.0])
    with pytest.raises(ValueError):
        gv.new_entity_probability(np.array([-1.0]))


def test_unknown_value_is_one_search_cycle_later(q):
    known = q[ArmState(ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE).index].max()
    assert gv.known_value(q, IDLE) == pytest.approx(known)
    assert gv.unknown_value(q, IDLE, GAMMA, CYCLE) == pytest.approx(-1.0 + GAMMA**CYCLE * known)


def test_search_value_only_for_arms_that_need_search(q):
    staleness = np.array([0.0, 0.5, 1.0, 5.0, np.inf])
    covers = np.ones(5, bool)
    searching = gv.search_value(q, SEARCHER, staleness, covers, gv.NEW_OBJECT_RATE, CYCLE, GAMMA)
    assert searching[0] == 0.0 and np.all(np.diff(searching) > 0)
    worth = gv.known_value(q, IDLE) - gv.unknown_value(q, IDLE, GAMMA, CYCLE)
    assert worth > 0 and searching[-1] == pytest.approx(worth)
    np.testing.assert_array_equal(gv.search_value(q, GRASPER, staleness, covers, gv.NEW_OBJECT_RATE, CYCLE, GAMMA), 0.0)
    partial = np.array([True, True, False, True, False])
    missed = gv.search_value(q, SEARCHER, staleness, partial, gv.NEW_OBJECT_RATE, CYCLE, GAMMA)
    assert missed[2] == 0.0 and missed[4] == 0.0 and missed[3] == searching[3]


def test_the_model_finds_the_same_cells_for_broadcast_features_as_row_by_row(model):
    rng = np.random.default_rng(12)
    gaze = rng.uniform(-1.3, 1.3, (7, 1, 2))
    pair = rng.uniform(-1.0, 1.0, (7, 30, 2))
    distance = rng.uniform(0.3, 1.0, 30)
    columns = [gaze[..., 0], gaze[..., 1], pair[..., 0], pair[..., 1], distance]
    rows = np.stack(np.broadcast_arrays(*columns), axis=-1).reshape(-1, 5)
    np.testing.assert_array_equal(model.broadcast_cells(columns), model.feature_cells(rows).reshape(7, 30))
