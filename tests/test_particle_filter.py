"""Tests of the particle-filter visual memory: birth, update, resampling, diffusion, hand-over."""

import math

import numpy as np
import pytest
from conftest import UNSEEN_DIFFUSION
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gazedrake.perception.memory.particle_filter import (
    EntityBelief,
    VisualMemory,
    birth,
    diffuse,
    effective_sample_size,
    excluded,
    in_region,
    repeat_weight,
    reweight,
    roughen,
    systematic_resample,
    update,
)
from gazedrake.perception.model.observation_model import ObservationModel, default_bin_edges

EYE = np.array([0.06, -0.034, 0.34])
TABLE_Z = -0.063
TRUTH = np.array([0.45, 0.05])
TRUTH3 = np.append(TRUTH, TABLE_Z)


@pytest.fixture
def model():
    """3 mm std in the fovea, 2 cm in the far periphery."""
    return ObservationModel.synthetic(EYE, foveal_std=0.003, peripheral_std=0.02)


def _sharp_everywhere():
    return ObservationModel.synthetic(EYE, foveal_std=0.003, peripheral_std=0.003)


def _spread(belief: EntityBelief) -> float:
    """Largest standard deviation of the particle cloud (m)."""
    return math.sqrt(np.linalg.eigvalsh(belief.covariance).max())


def _detection(model, rng, truth3=TRUTH3, fixation=TRUTH3, entity_id=1):
    return (entity_id, "object", model.sample(fixation, truth3, rng)[0], truth3[2])


def _pinned_memory(model, n_particles=4000, seed=0):
    """Memory holding one object with zero spread at TRUTH, last seen at t = 10 s."""
    memory = VisualMemory(model, n_particles, rng=np.random.default_rng(seed), **UNSEEN_DIFFUSION)
    memory.observe(9.0, TRUTH3, [_detection(model, np.random.default_rng(1))])
    memory.hold(1, TRUTH, 9.5)
    memory.release(1, TRUTH, 10.0)
    return memory


def test_birth_draws_particles_from_the_model(model):
    rng = np.random.default_rng(0)
    b = birth(7, "container", TRUTH, TABLE_Z, TRUTH3, model, 20_000, rng, time=2.5)
    assert (b.entity_id, b.kind, b.height, b.last_seen, b.last_diffused, b.held) == (
        7, "container", TABLE_Z, 2.5, 2.5, False)
    np.testing.assert_allclose(b.weights, 1 / 20_000)
    np.testing.assert_allclose(b.mean, TRUTH, atol=4.5 * 0.003 / math.sqrt(20_000))
    np.testing.assert_allclose(np.sqrt(np.diag(b.covariance)), 0.003, rtol=0.03)
    np.testing.assert_allclose(b.position3, TRUTH3, atol=1e-4)


def test_birth_and_update_undo_a_biased_model():
    """A model whose estimates read 1 cm too far forward puts the belief 1 cm back."""
    base = _sharp_everywhere()
    biased = ObservationModel(default_bin_edges(), np.tile([0.01, 0.0], (405, 1)), base.covs, base.counts, EYE)
    rng = np.random.default_rng(1)
    estimate = TRUTH + [0.01, 0.0]
    b = birth(1, "object", estimate, TABLE_Z, TRUTH3, biased, 5000, rng, 0.0)
    np.testing.assert_allclose(b.mean, TRUTH, atol=5e-4)
    for _ in range(5):
        b = update(b, biased.sample(TRUTH3, TRUTH3, rng)[0], TRUTH3, biased, rng)
    np.testing.assert_allclose(b.mean, TRUTH, atol=2e-3)


def test_repeated_foveal_observations_shrink_the_belief(model):
    rng = np.random.default_rng(2)
    memory = VisualMemory(model, 500, rng=rng, **UNSEEN_DIFFUSION)
    memory.observe(0.0, TRUTH3, [_detection(model, rng)])
    at_birth = _spread(memory[1])
    for k in range(1, 15):
        memory.observe(0.1 * k, TRUTH3, [_detection(model, rng)])
    b = memory[1]
    assert _spread(b) < 0.003 and _spread(b) < 0.5 * at_birth
    assert np.linalg.norm(b.mean - TRUTH) < 0.003
    assert b.last_seen == pytest.approx(1.4)


def test_update_is_pure(model):
    rng = np.random.default_rng(3)
    b = birth(1, "object", TRUTH, TABLE_Z, TRUTH3, model, 500, rng, 0.0)
    particles, weights = b.particles.copy(), b.weights.copy()
    new = update(b, TRUTH + 0.002, TRUTH3, model, rng)
    np.testing.assert_array_equal(b.particles, particles)
    np.testing.assert_array_equal(b.weights, weights)
    assert new is not b


def test_mean_and_position3_are_computed_once_read_only_and_per_belief(model):
    rng = np.random.default_rng(4)
    b = birth(1, "object", TRUTH, TABLE_Z, TRUTH3, model, 500, rng, 0.0)
    assert b.mean is b.mean and b.position3 is b.position3
    assert b.mean.tobytes() == (b.weights @ b.particles).tobytes()
    assert b.position3.tobytes() == np.append(b.weights @ b.particles, TABLE_Z).tobytes()
    with pytest.raises(ValueError):
        b.mean[0] = 0.0
    moved = update(b, TRUTH + 0.002, TRUTH3, model, rng)
    assert moved.mean.tobytes() == (moved.weights @ moved.particles).tobytes()
    assert not np.array_equal(moved.mean, b.mean)


def test_unexplained_observation_reseeds_around_it():
    model = _sharp_everywhere()
    rng = np.random.default_rng(4)
    b = birth(1, "object", TRUTH, TABLE_Z, TRUTH3, model, 500, rng, 0.0)
    far = TRUTH + [0.0, 0.3]  # 100 std away from every particle
    new = update(b, far, np.append(far, TABLE_Z), model, rng)
    assert np.all(np.isfinite(new.particles)) and np.all(np.isfinite(new.weights))
    np.testing.assert_allclose(new.weights, 1 / 500)
    np.testing.assert_allclose(new.mean, far, atol=1e-3)
    assert _spread(new) == pytest.approx(0.003, rel=0.15)


def test_reweight_normalises_tiny_likelihoods_in_log_space():
    weights = np.full(4, 0.25)
    ll = np.array([-600.0, -601.0, -650.0, -np.inf])
    posterior, explained = reweight(weights, ll)
    assert explained
    np.testing.assert_allclose(posterior[:2] / posterior[:2].sum(), [1 / (1 + math.exp(-1)), 1 / (1 + math.e)])
    assert posterior[3] == 0.0 and posterior.sum() == pytest.approx(1.0)
    posterior, explained = reweight(weights, np.array([-800.0, -900.0, np.nan, -np.inf]))
    assert not explained
    np.testing.assert_array_equal(posterior, weights)


def test_reweight_ignores_zero_weight_particles_when_judging_explanation():
    posterior, explained = reweight(np.array([0.0, 1.0]), np.array([0.0, -1000.0]))
    assert not explained
    np.testing.assert_array_equal(posterior, [0.0, 1.0])


def test_effective_sample_size():
    assert effective_sample_size(np.full(100, 0.01)) == pytest.approx(100)
    assert effective_sample_size(np.eye(5)[2]) == pytest.approx(1)
    np.testing.assert_allclose(effective_sample_size(np.array([[0.5, 0.5], [1.0, 0.0]])), [2.0, 1.0])


def test_systematic_resampling_keeps_weighted_mean_and_counts():
    rng = np.random.default_rng(5)
    n = 1000
    particles = rng.normal(0.0, 0.01, (n, 2))
    weights = rng.dirichlet(np.full(n, 0.3))
    weights[:50] = 0.0
    weights /= weights.sum()
    idx = systematic_resample(weights, rng)
    assert idx.shape == (n,)
    counts = np.bincount(idx, minlength=n)
    # Systematic resampling picks each particle floor(n w) or ceil(n w) times.
    assert np.all(counts >= np.floor(n * weights) - 1e-9) and np.all(counts <= np.ceil(n * weights) + 1e-9)
    assert counts[:50].sum() == 0
    # The resampled mean keeps the weighted mean within multinomial sampling error
    # (systematic resampling does better still).
    mean = weights @ particles
    sampling_error = np.sqrt(weights @ (particles - mean) ** 2 / n)
    assert np.all(np.abs(particles[idx].mean(axis=0) - mean) < 3 * sampling_error)


def test_systematic_resampling_is_independent_per_row():
    rng = np.random.default_rng(6)
    weights = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.5], [0.25, 0.25, 0.25, 0.25]])
    idx = systematic_resample(weights, rng)
    np.testing.assert_array_equal(idx[0], 0)
    np.testing.assert_array_equal(np.sort(idx[1]), [2, 2, 3, 3])
    np.testing.assert_array_equal(np.sort(idx[2]), [0, 1, 2, 3])


def test_update_resamples_when_weights_degenerate(model):
    rng = np.random.default_rng(7)
    b = birth(1, "object", TRUTH, TABLE_Z, TRUTH3, _sharp_everywhere(), 500, rng, 0.0)
    wide = EntityBelief(1, "object", TABLE_Z, TRUTH + rng.normal(0, 0.02, (500, 2)), b.weights, 0.0, 0.0)
    new = update(wide, TRUTH, TRUTH3, model, rng)
    np.testing.assert_allclose(new.weights, 1 / 500)  # ESS fell below P/2, so it resampled
    # Roughened after resampling: no duplicate copies are left.
    assert len(np.unique(new.particles, axis=0)) == 500


def test_roughening_keeps_mean_and_covariance_and_removes_copies():
    rng = np.random.default_rng(11)
    distinct = rng.normal([0.3, -0.1], [0.004, 0.002], (50, 2))
    copies = np.repeat(distinct, 10, axis=0)  # what resampling leaves
    rough = roughen(copies, rng)
    assert len(np.unique(rough, axis=0)) == 500
    np.testing.assert_allclose(rough.mean(axis=0), copies.mean(axis=0), atol=4e-4)
    np.testing.assert_allclose(np.cov(rough.T), np.cov(copies.T), rtol=0.3, atol=1e-7)


def test_repeated_sightings_from_one_pose_are_discounted():
    assert repeat_weight(1, 0.7) == 1.0
    assert repeat_weight(2, 0.0) == pytest.approx(1.0)
    assert repeat_weight(5, 1.0) == pytest.approx(0.0)
    weights = repeat_weight(np.arange(1, 200), 0.5)
    # The n sightings together never tell more than the shared error allows.
    assert weights.sum() < 1.0 / 0.5
    assert np.all(np.diff(weights) < 0)


def test_a_repeat_from_the_same_pose_sharpens_less_than_a_new_pose():
    rng = np.random.default_rng(12)
    model = ObservationModel.synthetic(EYE, foveal_std=0.004, peripheral_std=0.004)
    model = ObservationModel(model.bin_edges, model.means, model.covs, model.counts,
                             model.eye_position, shared_fractions=np.full(model.n_cells, 0.8))
    first = birth(1, "object", TRUTH, TABLE_Z, TRUTH3, model, 2000, rng, 0.0)
    again = update(first, TRUTH, TRUTH3, model, rng)
    other_pose = TRUTH3 + [0.01, 0.0, 0.0]
    elsewhere = update(first, TRUTH, other_pose, model, rng)
    assert np.trace(again.covariance) > 1.5 * np.trace(elsewhere.covariance)
    assert again.pose_sightings[-1][1] == 2


def test_diffuse_adds_isotropic_gaussian_noise(model):
    rng = np.random.default_rng(8)
    b = EntityBelief(1, "object", TABLE_Z, np.zeros((20_000, 2)), np.full(20_000, 1 / 20_000), 0.0, 0.0)
    cov = diffuse(b, 0.01, rng).covariance
    np.testing.assert_allclose(cov, 1e-4 * np.eye(2), atol=4e-6)


def test_unseen_for_3s_adds_1cm_noise_once_then_every_3s(model):
    memory = _pinned_memory(model)
    assert _spread(memory[1]) < 1e-9
    memory.advance_to(12.99)
    assert _spread(memory[1]) < 1e-9
    memory.advance_to(13.0)
    var_once = np.diag(memory[1].covariance)
    np.testing.assert_allclose(var_once, 1e-4, rtol=0.1)
    before = memory[1].particles
    memory.advance_to(15.9)
    np.testing.assert_array_equal(memory[1].particles, before)
    memory.advance_to(16.0)
    np.testing.assert_allclose(np.diag(memory[1].covariance), 2e-4, rtol=0.1)
    assert memory[1].last_seen == 10.0 and memory[1].last_diffused == pytest.approx(16.0)


def test_a_long_gap_applies_every_due_diffusion(model):
    memory = _pinned_memory(model)
    memory.advance_to(16.5)  # two intervals elapsed in one step
    np.testing.assert_allclose(np.diag(memory[1].covariance), 2e-4, rtol=0.1)
    assert memory[1].last_diffused == pytest.approx(16.0)


def test_seeing_an_entity_restarts_its_unseen_clock(model):
    rng = np.random.default_rng(9)
    memory = _pinned_memory(model)
    memory.observe(12.0, TRUTH3, [_detection(model, rng)])
    spread = _spread(memory[1])
    memory.advance_to(14.9)
    assert _spread(memory[1]) == spread
    memory.advance_to(15.0)
    assert _spread(memory[1]) > spread


def test_held_object_follows_the_palm_and_does_not_diffuse(model):
    rng = np.random.default_rng(10)
    memory = VisualMemory(model, 300, rng=rng, **UNSEEN_DIFFUSION)
    memory.observe(0.0, TRUTH3, [_detection(model, rng)])
    palm = np.array([0.30, 0.20])
    memory.hold(1, palm, 1.0)
    b = memory[1]
    assert b.held and b.last_seen == 1.0
    np.testing.assert_array_equal(b.particles, np.broadcast_to(palm, (300, 2)))
    np.testing.assert_allclose(b.weights, 1 / 300)
    memory.advance_to(20.0)
    np.testing.assert_array_equal(memory[1].particles, b.particles)
    memory.hold(1, palm + 0.05, 21.0)
    np.testing.assert_allclose(memory[1].mean, palm + 0.05)
    memory.observe(21.5, TRUTH3, [(1, "object", TRUTH, TABLE_Z)])  # seen in the hand: ignored
    np.testing.assert_allclose(memory[1].mean, palm + 0.05)
    memory.release(1, palm + 0.05, 22.0)
    assert not memory[1].held and memory[1].last_seen == 22.0
    memory.advance_to(25.0)
    assert _spread(memory[1]) > 0.005


def test_only_known_objects_can_be_held(model):
    rng = np.random.default_rng(11)
    memory = VisualMemory(model, 100, rng=rng, **UNSEEN_DIFFUSION)
    memory.observe(0.0, TRUTH3, [(5, "container", TRUTH, TABLE_Z)])
    with pytest.raises(ValueError, match="container"):
        memory.hold(5, TRUTH, 1.0)
    with pytest.raises(KeyError):
        memory.hold(6, TRUTH, 1.0)


def test_observe_births_and_updates_several_entities(model):
    rng = np.random.default_rng(12)
    memory = VisualMemory(model, 200, rng=rng, **UNSEEN_DIFFUSION)
    other3 = np.array([0.40, -0.10, TABLE_Z])
    memory.observe(0.0, TRUTH3, [_detection(model, rng, entity_id=3), _detection(model, rng, other3, entity_id=1)])
    assert [b.entity_id for b in memory.beliefs()] == [1, 3]
    for k in range(1, 6):
        memory.observe(0.1 * k, other3, [_detection(model, rng, other3, other3, 1),
                                         _detection(model, rng, TRUTH3, other3, 3)])
    np.testing.assert_allclose(memory[1].mean, other3[:2], atol=0.004)
    np.testing.assert_allclose(memory[3].mean, TRUTH, atol=0.02)
    assert {b.last_seen for b in memory.beliefs()} == {0.5}


def test_remove_and_empty_memory(model):
    rng = np.random.default_rng(13)
    memory = VisualMemory(model, 100, rng=rng, **UNSEEN_DIFFUSION)
    assert len(memory) == 0 and memory.beliefs() == []
    memory.advance_to(5.0)
    memory.observe(6.0, TRUTH3, [])
    assert memory.beliefs() == []
    memory.observe(7.0, TRUTH3, [_detection(model, rng)])
    assert 1 in memory
    memory.remove(1)
    assert 1 not in memory and memory.beliefs() == []
    with pytest.raises(KeyError):
        memory.remove(1)


def test_memory_rejects_bad_input(model):
    memory = VisualMemory(model, 100, rng=np.random.default_rng(14), **UNSEEN_DIFFUSION)
    memory.advance_to(5.0)
    with pytest.raises(ValueError, match="forward"):
        memory.advance_to(4.0)
    with pytest.raises(ValueError, match="duplicate"):
        memory.observe(6.0, TRUTH3, [(1, "object", TRUTH, TABLE_Z)] * 2)
    with pytest.raises(ValueError, match="finite"):
        memory.observe(6.0, TRUTH3, [(1, "object", np.array([np.nan, 0.0]), TABLE_Z)])
    with pytest.raises(ValueError, match="kind"):
        memory.observe(6.0, TRUTH3, [(2, "cup", TRUTH, TABLE_Z)])


def test_memory_is_reproducible_from_its_generator(model):
    def run(seed):
        rng = np.random.default_rng(seed)
        memory = VisualMemory(model, 100, rng=rng, **UNSEEN_DIFFUSION)
        for k in range(5):
            memory.observe(2.0 * k, TRUTH3, [(1, "object", TRUTH + 0.001 * k, TABLE_Z)])
        memory.advance_to(20.0)
        return memory[1].particles

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


coordinate = st.one_of(
    st.floats(-0.1, 0.1),
    st.floats(-1e6, 1e6),
    st.sampled_from([0.0, 1e-300, -1e6, 1e6]),
)
step = st.tuples(
    st.tuples(coordinate, coordinate),
    st.tuples(coordinate, coordinate),
    st.sampled_from([0.0, 0.05, 1.0, 3.0, 7.5]),
)


@settings(derandomize=True, deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(step, min_size=1, max_size=12))
def test_weights_stay_finite_and_normalised(steps):
    model = ObservationModel.synthetic(EYE)
    memory = VisualMemory(model, 200, rng=np.random.default_rng(0), **UNSEEN_DIFFUSION)
    time = 0.0
    for (dx, dy), (fx, fy), dt in steps:
        time += dt
        fixation = np.array([TRUTH[0] + fx, TRUTH[1] + fy, TABLE_Z])
        memory.observe(time, fixation, [(1, "object", TRUTH + [dx, dy], TABLE_Z)])
        b = memory[1]
        assert np.all(np.isfinite(b.weights)) and np.all(b.weights >= 0)
        assert b.weights.sum() == pytest.approx(1.0, abs=1e-9)
        assert np.all(np.isfinite(b.particles))
        assert effective_sample_size(b.weights) >= 100 - 1e-9


@settings(derandomize=True, deadline=None, max_examples=200)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=30, max_size=30),
)
def test_reweight_output_is_a_distribution(raw_weights, log_likelihoods):
    weights = np.array(raw_weights) + 1e-12
    weights /= weights.sum()
    posterior, explained = reweight(weights, np.array(log_likelihoods[: weights.size]))
    assert np.all(np.isfinite(posterior)) and np.all(posterior >= 0)
    assert posterior.sum() == pytest.approx(1.0, abs=1e-9)
    if not explained:
        np.testing.assert_allclose(posterior, weights)


def test_a_repeat_sighting_weighs_by_the_gaussian_with_its_covariance_inflated():
    """log N(omega; mu, cov / w), checked against scipy's density, for
    weights from the floor to 1 (1: the model's own likelihood)."""
    from scipy.stats import multivariate_normal

    from gazedrake.perception.memory.particle_filter import MIN_REPEAT_WEIGHT, repeat_log_likelihood

    rng = np.random.default_rng(21)
    for w in (1.0, 0.6, 0.17, 1e-3, 0.0):
        a = rng.normal(0.0, 0.01, (2, 2))
        cov = a @ a.T + 1e-5 * np.eye(2)
        mu, omega = rng.normal(0.0, 0.02, (2, 2))
        model_ll = multivariate_normal(mu, cov).logpdf(omega)
        log_normaliser = multivariate_normal(mu, cov).logpdf(mu)
        expected = multivariate_normal(mu, cov / max(w, MIN_REPEAT_WEIGHT)).logpdf(omega)
        assert repeat_log_likelihood(model_ll, log_normaliser, w) == pytest.approx(expected, rel=1e-12)


# --- missed reaches as evidence ----------------------------------------------------

def _cloud(centre, spread, n=500, seed=3):
    rng = np.random.default_rng(seed)
    particles = np.asarray(centre, float) + spread * rng.standard_normal((n, 2))
    return EntityBelief(1, "object", TABLE_Z, particles, np.full(n, 1 / n), 0.0, 0.0)


@pytest.mark.parametrize("square", [False, True])
def test_a_miss_moves_the_belief_out_of_where_the_reach_went(square):
    """Half the belief lies where the reach found nothing: Bayes' rule leaves the half outside,
    unchanged, and its mean moves away from the reach."""
    belief = _cloud([0.3, -0.1], 0.01)
    reach = np.array([0.29, -0.1])
    after = excluded(belief, reach, 0.01, square, np.random.default_rng(0))
    inside = in_region(belief.particles, reach, 0.01, square)
    assert 0.2 < inside.mean() < 0.8
    np.testing.assert_array_equal(after.particles, belief.particles)
    np.testing.assert_allclose(after.weights, np.where(inside, 0.0, 1.0) / (~inside).sum())
    assert np.linalg.norm(after.mean - reach) > np.linalg.norm(belief.mean - reach) + 0.002


def test_a_confidently_wrong_belief_widens_after_a_miss():
    """Every particle where the reach found nothing: the belief spreads about where it was, by
    about the region's size, and keeps nothing inside, so its mass within the sensitivity of its
    mean falls and a look is worth taking again."""
    belief = _cloud([0.3, -0.1], 0.002)
    reach = belief.mean
    after = excluded(belief, reach, 0.01, False, np.random.default_rng(0))
    assert in_region(belief.particles, reach, 0.01, False).all()
    assert not (after.weights[in_region(after.particles, reach, 0.01, False)] > 0).any()
    np.testing.assert_allclose(after.weights.sum(), 1.0)
    assert np.trace(after.covariance) > 10 * np.trace(belief.covariance)
    near = in_region(after.particles, after.mean, 0.01, False)
    assert after.weights[near].sum() < 0.5
