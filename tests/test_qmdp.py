"""Tests for the Q-MDP option choice over a particle belief (eqs. 2-3)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gazedrake.arm_model.qmdp import (
    SuccessModel,
    choose_option,
    location_dependent_options,
    option_values,
    particle_mass_within,
    particle_mass_within_batch,
)
from gazedrake.arm_model.smdp import SmdpConfig, learn_q, value_iteration
from gazedrake.task_model import ALL_STATES, ArmPosition, ArmState, HandStatus, Option, TableStatus

ON_OBJECT = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
OVER_CONTAINER = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING,
                          TableStatus.OBJECTS_ON_TABLE)
SENSITIVITY = 0.01  # 1 cm grasp sensitivity (§II-A)


@pytest.fixture(scope="module")
def q():
    return learn_q(SmdpConfig(), seed=0)


def switch_point(q, state, lo=0.0, hi=1.0, iterations=60):
    """Bisect the belief mass below which the chosen option stops being ``choose(hi)``."""
    top = choose_option(q, state, hi)[0]
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if choose_option(q, state, mid)[0] == top:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def cloud(rng, centre, std, n=2000):
    return centre + rng.normal(scale=std, size=(n, 2)), np.full(n, 1.0 / n)


def test_certain_belief_reproduces_greedy_choice(q):
    assert choose_option(q, ON_OBJECT, 1.0) == (Option.GRASP_OBJECT, pytest.approx(q[ON_OBJECT.index].max()))
    assert choose_option(q, OVER_CONTAINER, 1.0)[0] == Option.RELEASE_OBJECT


def test_choice_switches_from_grasp_to_move_as_belief_drops(q):
    assert choose_option(q, ON_OBJECT, 0.0)[0] == Option.MOVE_TO_OBJECT
    p_switch = switch_point(q, ON_OBJECT)
    assert 0.0 < p_switch < 1.0
    assert choose_option(q, ON_OBJECT, p_switch + 1e-6)[0] == Option.GRASP_OBJECT
    assert choose_option(q, ON_OBJECT, p_switch - 1e-6)[0] == Option.MOVE_TO_OBJECT


def test_switch_point_matches_closed_form(q):
    row = q[ON_OBJECT.index]
    grasp, move, worst = row[Option.GRASP_OBJECT], row[Option.MOVE_TO_OBJECT], row.min()
    expected = (move - worst) / (grasp - worst)  # p*grasp + (1-p)*worst == move
    assert switch_point(q, ON_OBJECT) == pytest.approx(expected, abs=1e-9)


def test_tight_cloud_grasps_and_wide_cloud_moves(q):
    rng = np.random.default_rng(0)
    hand = np.array([0.4, -0.1])
    for std, expected in [(0.002, Option.GRASP_OBJECT), (0.03, Option.MOVE_TO_OBJECT)]:
        particles, weights = cloud(rng, hand, std)
        p = particle_mass_within(particles, weights, hand, SENSITIVITY)
        assert choose_option(q, ON_OBJECT, p)[0] == expected, (std, p)


def test_only_location_dependent_options_are_discounted(q):
    values = option_values(q, ON_OBJECT, 0.3)
    row = q[ON_OBJECT.index]
    keep = ~location_dependent_options(ON_OBJECT)
    np.testing.assert_array_equal(values[keep], row[keep])
    assert values[Option.GRASP_OBJECT] == pytest.approx(0.3 * row[Option.GRASP_OBJECT] + 0.7 * row.min())
    # releasing with an empty hand does not depend on the belief; while grasping it does
    assert not location_dependent_options(ON_OBJECT)[Option.RELEASE_OBJECT]
    assert location_dependent_options(OVER_CONTAINER)[Option.RELEASE_OBJECT]
    assert option_values(q, OVER_CONTAINER, 0.5)[Option.RELEASE_OBJECT] < q[OVER_CONTAINER.index, Option.RELEASE_OBJECT]


@pytest.mark.parametrize("shape", [(), (1,), (7,), (3, 4), (2, 1, 5)])
def test_option_values_shape(q, shape):
    p = np.random.default_rng(1).uniform(size=shape)
    assert option_values(q, ON_OBJECT, p).shape == shape + (5,)
    assert option_values(q, ON_OBJECT, 0.5).shape == (5,)


@settings(max_examples=50, deadline=None)
@given(
    p=hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=4),
                 elements=st.floats(0.0, 1.0)),
    state_index=st.integers(0, 15),
)
def test_option_values_of_an_array_of_masses_are_eq3_at_each_mass(p, state_index):
    q = value_iteration(SmdpConfig())
    state = ALL_STATES[state_index]
    vectorised = option_values(q, state, p)
    for idx in np.ndindex(p.shape):
        np.testing.assert_array_equal(vectorised[idx], option_values(q, state, float(p[idx])))
        # and each scalar value is the eq. 3 per-particle sum for a 2-particle belief
        weights = np.array([p[idx], 1.0 - p[idx]])
        row = q[state.index]
        costs = np.where(location_dependent_options(state), np.stack([row, np.full(5, row.min())]), row)
        np.testing.assert_allclose(vectorised[idx], weights @ costs, atol=1e-12)


def test_option_values_rejects_invalid_mass(q):
    with pytest.raises(ValueError):
        option_values(q, ON_OBJECT, np.array([0.5, 1.2]))
    with pytest.raises(ValueError):
        choose_option(q, ON_OBJECT, np.array([0.5, 0.6]))


def test_particle_mass_within_counts_weights_inclusively():
    particles = np.array([[0.0, 0.0], [0.01, 0.0], [0.0, 0.02], [0.03, 0.03]])
    weights = np.array([1.0, 2.0, 3.0, 4.0])  # unnormalised on purpose
    assert particle_mass_within(particles, weights, np.zeros(2), 0.01) == pytest.approx(0.3)
    assert particle_mass_within(particles, weights, np.array([0.0, 0.02]), 1e-9) == pytest.approx(0.3)
    assert particle_mass_within(particles, weights, np.zeros(2), 1.0) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        particle_mass_within(particles, np.zeros(4), np.zeros(2), 0.01)


def test_the_masses_of_many_beliefs_at_once_are_each_ones_mass():
    rng = np.random.default_rng(3)
    particles = rng.normal(scale=0.02, size=(6, 300, 2))
    weights = rng.uniform(size=(6, 300))
    centres = rng.normal(scale=0.01, size=(6, 2))
    batch = particle_mass_within_batch(particles, weights, centres, SENSITIVITY)
    assert batch.shape == (6,)
    single = [particle_mass_within(particles[m], weights[m], centres[m], SENSITIVITY) for m in range(6)]
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-15)
    shared = particle_mass_within_batch(particles, weights, np.zeros(2), SENSITIVITY)
    assert shared.shape == (6,) and not np.allclose(shared, batch)


def test_success_model_adds_the_reach_error_to_a_certain_belief():
    from gazedrake.arm_model.qmdp import SuccessModel
    exact = np.zeros((1, 2))
    for sensitivity in (0.005, 0.01, 0.02):
        model = SuccessModel(sensitivity, reach_error_std=0.003)
        expected = 1.0 - np.exp(-0.5 * (sensitivity / 0.003) ** 2)  # Rayleigh
        assert model.mass(exact, [1.0], [0.0, 0.0], "object") == \
            pytest.approx(expected, abs=2e-3)
    assert SuccessModel(0.01).mass(exact, [1.0], [0.0, 0.0], "object") == 1.0


def test_a_release_is_gated_on_the_container_footprint_not_the_sensitivity():
    from gazedrake.arm_model.qmdp import SuccessModel
    rng = np.random.default_rng(3)
    particles = rng.normal(0.0, 0.015, (4000, 2))
    weights = np.full(4000, 1 / 4000)
    model = SuccessModel(0.01, reach_error_std=0.003, container_half_size=0.05)
    release = model.mass(particles, weights, [0.0, 0.0], "container")
    grasp = model.mass(particles, weights, [0.0, 0.0], "object")
    assert release > 0.99 and grasp < 0.3


@pytest.mark.parametrize("sensitivity, reach_error_std", [(0.01, 0.003), (0.02, 0.005), (0.005, 0.004)])
def test_grasp_probability_is_its_table_interpolated_linearly(sensitivity, reach_error_std):
    model = SuccessModel(sensitivity, reach_error_std)
    grid, probability = model._radial_table
    rng = np.random.default_rng(14)
    squared = np.concatenate([rng.uniform(-1e-5, 1.2 * grid[-1], 200_000), grid, np.nextafter(grid, 1.0),
                              np.nextafter(grid, -1.0), [0.0, 5.0, -1.0]])
    expected = np.interp(squared, grid, probability, right=0.0)
    np.testing.assert_allclose(model.grasp_probability(squared), expected, rtol=1e-14, atol=1e-16)


def test_a_release_offset_moves_where_the_release_lands_and_mirrors_for_the_left_arm():
    """The right arm releases 2 cm to the -y side of its container estimate:
    a container 4 cm to +y of the estimate is missed (the palm 6 cm off its
    centre, past the 5 cm half-footprint) and one 6 cm to -y is hit (4 cm
    off); the left arm's model mirrors both, and no offset is the rule."""
    from gazedrake.arm_model.qmdp import SuccessModel
    right = SuccessModel(0.01, container_half_size=0.05, release_offset=(0.0, -0.02))
    offsets = np.array([[0.0, 0.04], [0.0, -0.06], [0.0, 0.0]])
    np.testing.assert_array_equal(right.probability(offsets, "container"), [0.0, 1.0, 1.0])
    left = right.for_side("left")
    assert left.release_offset == (0.0, 0.02) and right.for_side("right") is right
    np.testing.assert_array_equal(left.probability(offsets * [1, -1], "container"), [0.0, 1.0, 1.0])
    np.testing.assert_array_equal(SuccessModel(0.01, container_half_size=0.05).probability(offsets, "container"),
                                  [1.0, 0.0, 1.0])
    blurred = SuccessModel(0.01, 0.003, container_half_size=0.05, release_offset=(0.0, -0.02))
    assert blurred.probability(np.array([[0.0, 0.02]]), "container")[0] > 0.99
    assert blurred.probability(np.array([[0.0, 0.035]]), "container")[0] < 0.1
