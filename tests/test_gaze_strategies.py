"""Tests of the gaze strategies on plain GazeProblems (no Drake but a camera's
config, for the detector the imagined views are checked against)."""

import json

import numpy as np
import pytest
from pydrake.systems.sensors import CameraConfig
from scipy import stats

from gazedrake.decision import gaze_values as gv
from gazedrake.decision.gaze_strategies import (
    FullInformationStrategy,
    GazeChoice,
    GazeProblem,
    RandomStrategy,
    RewardStrategy,
    RewardUncertaintyStrategy,
    RoundRobinStrategy,
    StaticStrategy,
    UncertaintyStrategy,
    arm_gains,
    fully_informed_values,
    memory_candidates,
    observed_values,
    spawn_spread,
    uncertainty_reductions,
)
from gazedrake.decision.policy_strategy import PolicyStrategy
from gazedrake.decision.strategies import strategy_entry, strategy_names
from gazedrake.messages import ArmOutlook
from gazedrake.perception.detection.field_of_view import camera_axes, in_field_of_view
from gazedrake.perception.detection.projection import project_entities
from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config, pose_keys
from gazedrake.perception.memory.particle_filter import EntityBelief
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.task_model import (
    CONTAINER_BOUNDING_RADIUS,
    CONTAINER_SIZE,
    ArmPosition,
    ArmState,
    HandStatus,
    TableStatus,
)
from gazedrake.world.scene_models import OBJECT_RADIUS

EYE = np.array([0.063, -0.034, 0.341])
OBJECT_Z, CONTAINER_Z = 0.02, 0.015
TO_GRASP = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
TO_RELEASE = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
IDLE = ArmState(ArmPosition.ON_TABLE, HandStatus.EMPTY, TableStatus.EMPTY)
SEARCH = np.array([[0.45, 0.0, 0.0], [0.4, -0.25, 0.0], [0.4, 0.25, 0.0]])
FIVE_SEARCH = np.vstack([SEARCH, [[0.5, -0.2, 0.0], [0.5, 0.2, 0.0]]])
"""As many search points as the paper's scenario has, which a learnt policy's layout needs."""


def _region(y_low, y_high):
    xs, ys = np.meshgrid(np.linspace(0.3, 0.6, 4), np.linspace(y_low, y_high, 4))
    return np.column_stack([xs.ravel(), ys.ravel(), np.zeros(16)])


REGIONS = {"right": _region(-0.35, -0.1), "left": _region(0.1, 0.35)}
CONTAINER_PLACES = {"right": np.array([0.35, -0.3, CONTAINER_Z]), "left": np.array([0.35, 0.3, CONTAINER_Z])}


def _belief(entity_id, centre, spread, kind="object", n=500, seed=None):
    rng = np.random.default_rng(entity_id if seed is None else seed)
    particles = np.asarray(centre, dtype=float) + spread * rng.standard_normal((n, 2))
    height = CONTAINER_Z if kind == "container" else OBJECT_Z
    return EntityBelief(entity_id, kind, height, particles, np.full(n, 1 / n), 0.0, 0.0)


def _cell_staleness(staleness):
    """Side -> (16,) objects unseen per spawn cell: a number per side fills all its cells."""
    staleness = staleness or {}
    return {side: np.full(len(cells), staleness.get(side, 0.0)) if np.ndim(staleness.get(side, 0.0)) == 0
            else np.asarray(staleness[side], dtype=float) for side, cells in REGIONS.items()}


PROBLEM_SETTING = dict(fov_y_deg=50.0, aspect=320 / 240, n_observations=20, fixation_cycle_time=0.75,
                       diffusion_std=0.01, unseen_interval=3.0)
"""The camera, imagination and memory the cases below were worked out for (a wider view than the
default camera's: more of each region in one look)."""


def _problem(q, model, arms, beliefs, staleness=None, search=SEARCH, seed=0, container_views=None, **kwargs):
    """A decision at EYE; ``staleness`` maps a side to the objects unseen in each of its cells
    (a number: in every cell). From EYE the table-centre point sees 12 of the 16 right cells
    and 13 of the left ones, the side points all of their side and none of the other.
    ``container_views``: side -> the search views that hold its container (default: none)."""
    views = {side: np.zeros(len(search), bool) for side in REGIONS}
    views.update({side: np.isin(np.arange(len(search)), held) for side, held in (container_views or {}).items()})
    return GazeProblem(time=10.0, arms=tuple(arms), beliefs=tuple(beliefs), search_points=search,
                       spawn_staleness=_cell_staleness(staleness), spawn_regions=REGIONS, container_views=views,
                       eye_position=EYE, q=q, model=model, rng=np.random.default_rng(seed),
                       **{**PROBLEM_SETTING, **kwargs})


def _two_graspers(q, model, right_spread, left_spread, **kwargs):
    beliefs = [_belief(2, (0.4, -0.2), right_spread), _belief(3, (0.4, 0.2), left_spread)]
    arms = [ArmOutlook("right", TO_GRASP, 2), ArmOutlook("left", TO_GRASP, 3)]
    return _problem(q, model, arms, beliefs, **kwargs)


# --- reward (eqs. 4-8) ------------------------------------------------------------

@pytest.mark.parametrize("uncertain_side, target", [("right", 2), ("left", 3)])
def test_the_arm_with_the_uncertain_target_gets_the_gaze(q, model, uncertain_side, target):
    spreads = (0.02, 0.001) if uncertain_side == "right" else (0.001, 0.02)
    choice = RewardStrategy().decide(_two_graspers(q, model, *spreads))
    assert (choice.entity_id, choice.values["arm"]) == (target, uncertain_side)
    assert choice.values[f"{uncertain_side}_gain"] > 0.1


def test_with_both_targets_certain_the_gains_vanish_and_gaze_searches(q, model):
    problem = _two_graspers(q, model, 0.001, 0.001, staleness={"right": 9.0, "left": 1.0})
    for gain in arm_gains(problem, observed_values):
        assert abs(gain.gain) < 1e-5
    choice = RewardStrategy().decide(problem)
    assert choice.entity_id == -1 and choice.values["fallback"] == 1.0
    np.testing.assert_array_equal(choice.point, SEARCH[1])  # the stalest


def test_the_chosen_arm_never_has_a_negative_gain(q, model):
    """Up to the Monte Carlo noise of 20 observations (1e-3 reward units, see test_gaze_values)."""
    rng = np.random.default_rng(11)
    for seed in range(20):
        beliefs = [_belief(k, (rng.uniform(0.3, 0.6), rng.uniform(-0.3, 0.3)), rng.uniform(0.001, 0.03),
                           seed=seed * 10 + k) for k in range(4)]
        states = [TO_GRASP, TO_RELEASE]
        arms = [ArmOutlook("right", states[rng.integers(2)], 0),
                ArmOutlook("left", states[rng.integers(2)], 1)]
        problem = _problem(q, model, arms, beliefs, search=SEARCH[:0], seed=seed)
        gains = arm_gains(problem, observed_values)
        assert gains[gv.select_arm(gains)].gain > -1e-3


def test_peripheral_vision_counts(q, model):
    """A look at a neighbour of the target also sharpens the target; a look far away does not."""
    sharp_periphery = ObservationModel.synthetic(EYE, foveal_std=0.002, peripheral_std=0.006)
    beliefs = [_belief(2, (0.4, -0.15), 0.012), _belief(5, (0.43, -0.1), 0.001), _belief(6, (0.3, 0.4), 0.001)]
    problem = _problem(q, sharp_periphery, [ArmOutlook("right", TO_GRASP, 2)], beliefs, search=SEARCH[:0],
                       n_observations=200)
    assert problem.sees(2).tolist() == [True, True, False]
    (gain,) = arm_gains(problem, observed_values)
    assert gain.values[1] > gain.current + 0.05
    assert gain.values[2] == gain.current
    assert gain.values[0] > gain.values[1]


# --- full information (Sprague & Ballard) --------------------------------------------

def test_full_information_makes_the_fixated_entity_certain_and_ignores_the_periphery(q, model):
    beliefs = [_belief(2, (0.4, -0.15), 0.02), _belief(5, (0.43, -0.1), 0.001)]
    problem = _problem(q, model, [ArmOutlook("right", TO_GRASP, 2)], beliefs)
    (gain,) = arm_gains(problem, fully_informed_values)
    certain = gv.best_value(q, TO_GRASP, 1.0)
    assert gain.values[0] == pytest.approx(certain) and gain.best == 0
    np.testing.assert_array_equal(gain.values[1:], gain.current)  # entity 5 and search points see 2, yet nothing
    choice = FullInformationStrategy().decide(problem)
    assert choice.entity_id == 2 and choice.values["right_gain"] == pytest.approx(certain - gain.current)


# --- reward_uncertainty -----------------------------------------------------------------

def test_reward_uncertainty_takes_the_largest_value_not_the_largest_gain(q, model):
    # A release is gated on the container's footprint (5 cm half-size), so the
    # container belief is a few centimetres wide here.
    beliefs = [_belief(0, (0.35, -0.3), 0.03, kind="container"), _belief(3, (0.45, 0.15), 0.015)]
    arms = [ArmOutlook("right", TO_RELEASE, 0), ArmOutlook("left", TO_GRASP, 3)]
    reward = RewardStrategy().decide(_problem(q, model, arms, beliefs, seed=1))
    ru = RewardUncertaintyStrategy().decide(_problem(q, model, arms, beliefs, seed=1))
    assert reward.values["left_gain"] > reward.values["right_gain"] and reward.entity_id == 3
    assert max(ru.values["right_values"]) > max(ru.values["left_values"]) and ru.entity_id == 0
    assert ru.values["arm"] == "right"


# --- search -------------------------------------------------------------------------------

def test_an_arm_that_needs_search_looks_at_its_side(q, model):
    arms = [ArmOutlook("right", IDLE, needs_search=True), ArmOutlook("left", TO_GRASP, 3)]
    beliefs = [_belief(3, (0.4, 0.2), 0.001)]
    problem = _problem(q, model, arms, beliefs, staleness={"right": 0.5, "left": 5.0})
    assert problem.coverage["right"].tolist() == [True, True, False]
    choice = RewardStrategy().decide(problem)
    assert choice.entity_id == -1 and choice.values["arm"] == "right" and choice.values["fallback"] == 0.0
    assert choice.values["candidate"] in (1, 2)  # a search point covering the right side
    gain = choice.values["right_gain"]
    staler = RewardStrategy().decide(_problem(q, model, arms, beliefs, staleness={"right": 1.0, "left": 5.0}))
    assert staler.values["right_gain"] > gain > 0.0


def test_an_arm_holding_an_object_looks_for_its_unseen_container_at_its_usual_place(q, model):
    """No container in memory and an object in the hand: the search value goes to the view
    that holds the container's usual place whole, whatever the spawn cells' staleness."""
    carrying = ArmState(ArmPosition.ON_TABLE, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
    arms = [ArmOutlook("right", carrying, needs_search=True)]
    search = np.vstack([SEARCH, CONTAINER_PLACES["right"]])
    problem = _problem(q, model, arms, [], search=search, staleness={"right": 5.0, "left": 5.0},
                       container_views={"right": [3]})
    choice = RewardStrategy().decide(problem)
    assert choice.values["fallback"] == 0.0 and choice.search_index == 3
    assert choice.values["right_gain"] > 0.0


@pytest.mark.parametrize("fov", [23.2, 30.9, 38.6, 46.3])
def test_each_container_is_held_whole_by_the_view_of_its_usual_place_only(fov):
    """At the map's fields of view, from each search point's own eye pose, the view of a
    container's usual place holds its box whole (the narrowest with about a pixel to spare),
    and no other search view does: at 46.3 degrees the frustum test from the current eye
    passed the left spawn region's view, whose image cuts the container at the border."""
    from types import SimpleNamespace

    from gazedrake.agent import container_places, container_views, search_points
    from gazedrake.scenario import LoadScenario
    from gazedrake.world.scene_models import OBJECT_RADIUS
    scenario = LoadScenario(data=f"camera: {{focal: !FovDegrees {{y: {fov}}}}}", check_files=False)
    scene = SimpleNamespace(object_height=lambda: scenario.table.top_height + OBJECT_RADIUS)
    points = search_points(scenario, scene)
    views = container_views(scenario, points)
    own = {side: int(np.argmin(np.linalg.norm(points[:, :2] - place[:2], axis=1)))
           for side, place in container_places(scenario).items()}
    for side, held in views.items():
        assert np.flatnonzero(held).tolist() == [own[side]], side


def test_the_baselines_look_where_an_arm_holding_an_object_would_find_its_container(q, model):
    """An arm holding an object whose container it has never seen: the baselines' candidates
    include the views of the container's usual place, not the spawn region's."""
    carrying = ArmState(ArmPosition.ON_TABLE, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
    search = np.vstack([SEARCH, CONTAINER_PLACES["right"]])
    problem = _problem(q, model, [ArmOutlook("right", carrying, needs_search=True)], [], search=search,
                       container_views={"right": [3]})
    searched = memory_candidates(problem)
    assert 3 in searched
    assert set(searched) == set(np.flatnonzero(problem.container_views["right"]))


# --- baselines ---------------------------------------------------------------------------

def _round_robin(n_decisions, problem_after):
    """``n_decisions`` round-robin choices, each on ``problem_after(last visited loop key)``."""
    chosen, last = [], -1
    for _ in range(n_decisions):
        chosen.append(RoundRobinStrategy().decide(problem_after(last)))
        last = chosen[-1].loop_key
    return chosen


def test_round_robin_cycles_through_the_entities_in_memory_in_id_order(q, model):
    beliefs = [_belief(7, (0.5, 0.1), 0.01), _belief(2, (0.4, -0.2), 0.01), _belief(5, (0.35, 0.2), 0.01)]
    arms = [ArmOutlook("right", IDLE)]
    chosen = _round_robin(5, lambda last: _problem(q, model, arms, beliefs, search=SEARCH[:2],
                                                   last_visited=last))
    assert [c.entity_id for c in chosen] == [2, 5, 7, 2, 5]
    np.testing.assert_allclose(chosen[0].point, beliefs[1].position3)


def test_round_robin_adds_the_search_points_of_an_arm_with_nothing_in_memory(q, model):
    beliefs = [_belief(5, (0.35, 0.2), 0.01)]
    arms = [ArmOutlook("right", IDLE, needs_search=True), ArmOutlook("left", IDLE)]
    problem = _problem(q, model, arms, beliefs)
    right_cover = np.flatnonzero(problem.coverage["right"])
    assert 0 < right_cover.size < len(SEARCH)
    chosen = _round_robin(1 + right_cover.size, lambda last: _problem(q, model, arms, beliefs, last_visited=last))
    assert [c.entity_id for c in chosen] == [5] + [-1] * right_cover.size
    np.testing.assert_array_equal([c.values["candidate"] for c in chosen[1:]], 1 + right_cover)


def test_with_an_empty_memory_the_baselines_search(q, model):
    arms = [ArmOutlook("right", IDLE), ArmOutlook("left", IDLE)]
    chosen = _round_robin(3, lambda last: _problem(q, model, arms, [], last_visited=last))
    assert [c.values["candidate"] for c in chosen] == [0, 1, 2]


def test_random_is_uniform_over_the_entities_in_memory(q, model):
    beliefs = [_belief(2, (0.4, -0.2), 0.01), _belief(5, (0.35, 0.2), 0.01)]
    problem = _problem(q, model, [ArmOutlook("right", IDLE)], beliefs, seed=12)
    strategy = RandomStrategy()
    counts = np.bincount([strategy.decide(problem).values["candidate"] for _ in range(5000)], minlength=2)
    assert counts.size == 2
    assert stats.chisquare(counts).pvalue > 1e-3


def test_static_always_looks_at_the_table_centre(q, model):
    beliefs = [_belief(2, (0.4, -0.2), 0.02)]
    arms = [ArmOutlook("right", TO_GRASP, 2)]
    for k in range(3):
        choice = StaticStrategy().decide(_problem(q, model, arms, beliefs, decision_count=k))
        np.testing.assert_array_equal(choice.point, SEARCH[0])


# --- uncertainty -------------------------------------------------------------------------

def test_uncertainty_picks_the_most_uncertain_entity(q, model):
    beliefs = [_belief(1, (0.35, -0.3), 0.003), _belief(2, (0.45, 0.0), 0.025), _belief(3, (0.35, 0.3), 0.008)]
    problem = _problem(q, model, [ArmOutlook("right", IDLE)], beliefs)
    assert UncertaintyStrategy().decide(problem).entity_id == 2


def test_uncertainty_values_search_points_by_new_entity_probability(q, model):
    """Two objects unseen on the left: the centre sees 13 of its 16 cells, the left point all."""
    problem = _problem(q, model, [ArmOutlook("right", IDLE)], [], staleness={"left": 2.0})
    spread = spawn_spread(REGIONS["left"])
    expected = [(1 - 2 ** -(2.0 * 13 / 16)) * spread, 0.0, (1 - 2**-2.0) * spread]
    np.testing.assert_allclose(uncertainty_reductions(problem), expected)
    assert UncertaintyStrategy().decide(problem).values["candidate"] == 2


def test_a_search_point_counts_only_the_unseen_objects_of_the_cells_in_its_view(q, model):
    """Eight objects expected in the four right cells the table centre does not see: the centre's
    view holds none of them, the right point's a quarter of the region's worth (2 objects)."""
    centre_sees = in_field_of_view(EYE, SEARCH[0], REGIONS["right"], 50.0, 320 / 240)
    assert centre_sees.sum() == 12
    problem = _problem(q, model, [ArmOutlook("right", IDLE, needs_search=True)], [],
                       staleness={"right": np.where(centre_sees, 0.0, 8.0)})
    np.testing.assert_allclose(problem.search_staleness["right"], [0.0, 2.0, 0.0])
    np.testing.assert_allclose(problem.p_new()["right"], [0.0, 0.75, 0.0])
    assert problem.coverage["right"].tolist() == [True, True, False]
    assert RewardStrategy().decide(problem).search_index == 1


# --- every strategy ---------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(n for n in strategy_names() if not strategy_entry(n).scripted))
def test_every_strategy_answers_a_gaze_choice_with_a_plain_log(q, model, name):
    beliefs = [_belief(0, (0.35, -0.3), 0.01, kind="container"), _belief(2, (0.45, -0.1), 0.015)]
    arms = [ArmOutlook("right", TO_GRASP, 2), ArmOutlook("left", IDLE, needs_search=True)]
    entry = strategy_entry(name)
    # a learnt policy answers problems of its training's layout only: the paper's five search points
    search = FIVE_SEARCH if issubclass(entry.strategy_class, PolicyStrategy) else SEARCH
    problem = _problem(q, model, arms, beliefs, staleness={"right": 1.0, "left": np.inf}, search=search)
    choice = entry.build().decide(problem)
    assert isinstance(choice, GazeChoice) and choice.point.shape == (3,)
    candidate = choice.values["candidate"]
    np.testing.assert_array_equal(choice.point, problem.candidates[candidate])
    assert choice.entity_id == problem.candidate_ids[candidate]
    json.dumps(choice.values, allow_nan=False)


def test_problem_checks_its_inputs(q, model):
    beliefs = [_belief(5, (0.4, 0.2), 0.01), _belief(2, (0.4, -0.2), 0.01)]
    problem = _problem(q, model, [ArmOutlook("right", TO_GRASP, 2)], beliefs)
    assert problem.entity_ids.tolist() == [2, 5]
    with pytest.raises(ValueError):
        _problem(q, model, [ArmOutlook("right", IDLE)], beliefs, staleness={"right": np.zeros(3)})
    with pytest.raises(ValueError):
        RewardStrategy().decide(_problem(q, model, [ArmOutlook("right", TO_GRASP, 9)], beliefs))
    with pytest.raises(ValueError):
        RandomStrategy().decide(_problem(q, model, [ArmOutlook("right", IDLE)], [], search=SEARCH[:0]))


# --- the reward strategy against gains computed here ------------------------------------

def _expected_value_after_a_look(q, model, state, belief, fixation, sensitivity, n_observations, rng):
    """V^p by eq. 6 estimated one imaginary observation at a time, with only
    the observation model's public sample and log-likelihood: draw a particle
    by weight, an observation of it from the model, reweight every particle
    by the observation's likelihood, and take the best option value at the
    posterior mass within the sensitivity of the posterior mean."""
    positions = np.column_stack([belief.particles, np.full(belief.n_particles, belief.height)])
    values = []
    for _ in range(n_observations):
        g = rng.choice(belief.n_particles, p=belief.weights)
        omega = model.sample(fixation[None], positions[g][None], rng)[0]
        log_w = np.log(belief.weights) + model.log_likelihood(
            omega, np.repeat(fixation[None], belief.n_particles, axis=0), positions)
        w = np.exp(log_w - log_w.max())
        w /= w.sum()
        mean = w @ belief.particles
        p = w[np.linalg.norm(belief.particles - mean, axis=1) <= sensitivity].sum()
        values.append(gv.best_value(q, state, p))
    return float(np.mean(values))


def test_the_reward_choice_is_the_look_with_the_largest_expected_gain(q):
    """Two grasping arms, three entities, a model whose periphery is
    informative: every (arm, candidate) gain is estimated here from eq. 6
    directly, and the strategy looks where the largest one is."""
    model = ObservationModel.synthetic(EYE, foveal_std=0.002, peripheral_std=0.006)
    beliefs = [_belief(2, (0.40, -0.15), 0.012), _belief(3, (0.42, 0.18), 0.006),
               _belief(5, (0.43, -0.10), 0.001)]
    arms = [ArmOutlook("right", TO_GRASP, 2), ArmOutlook("left", TO_GRASP, 3)]
    problem = _problem(q, model, arms, beliefs, n_observations=400)
    candidates = np.vstack([[b.position3 for b in beliefs], SEARCH])
    rng = np.random.default_rng(5)
    gains = {}
    for arm in arms:
        belief = next(b for b in beliefs if b.entity_id == arm.entity_id)
        p_now = belief.weights[np.linalg.norm(belief.particles - belief.mean, axis=1) <= 0.01].sum()
        current = float(gv.best_value(q, arm.state, p_now))
        sees = in_field_of_view(EYE, candidates, belief.position3, 50.0, 320 / 240)
        for c, fixation in enumerate(candidates):
            after = (_expected_value_after_a_look(q, model, arm.state, belief, fixation, 0.01, 1000, rng)
                     if sees[c] else current)
            gains[arm.side, c] = after - current
    ranked = sorted(gains, key=gains.get, reverse=True)
    assert gains[ranked[0]] - gains[ranked[1]] > 0.02, "the problem must have a clear best look"
    side, candidate = ranked[0]
    choice = RewardStrategy().decide(problem)
    assert (choice.values["arm"], choice.values["candidate"]) == (side, candidate)
    np.testing.assert_array_equal(choice.point, candidates[candidate])
    assert choice.values[f"{side}_gain"] == pytest.approx(gains[ranked[0]], abs=0.02)


def test_the_problem_stacks_each_belief_position_bit_for_bit(q, model):
    problem = _two_graspers(q, model, 0.01, 0.02)
    assert problem.entity_points.tobytes() == np.array([b.position3 for b in problem.beliefs]).tobytes()


def test_repeat_weights_of_every_candidate_are_those_of_any_subset(q, model):
    """The problem computes each entity's repeat weights once, at every candidate; a subset of
    candidates (the ones that see it) takes its rows, the values ``gaze_values`` gives the subset."""
    belief = _belief(2, (0.4, -0.2), 0.01)
    fixations = np.vstack([belief.position3, SEARCH])
    keys = pose_keys(fixations[:2])
    seen = EntityBelief(2, "object", OBJECT_Z, belief.particles, belief.weights, 0.0, 0.0,
                        pose_sightings=((int(keys[0]), 3), (int(keys[1]), 1)))
    shared = ObservationModel(model.bin_edges, model.means, model.covs, model.counts, EYE,
                              shared_fractions=np.linspace(0.1, 0.7, model.n_cells))
    problem = _problem(q, shared, [ArmOutlook("right", TO_GRASP, 2)], [seen])
    weights = problem.repeat_weights(2)
    assert np.all(weights[:2] < 1.0) and np.all(weights[2:] == 1.0)
    for subset in ([0], [1, 3], [2, 3], [0, 1, 2, 3]):
        expected = gv.repeat_weights(seen, problem.candidates[subset], shared)
        assert weights[subset].tobytes() == expected.tobytes()


# --- imagined sightings only of entities seen whole ---------------------------------

def _seen_whole_by_the_detector(fixation, centre, kind, border_px=0):
    """Whether the projection detector, from a camera at EYE fixating ``fixation`` with
    PROBLEM_SETTING's view (320 x 240), sees the entity at ``centre`` clear of the image
    border, as the triangulation needs its blob; with ``border_px``, on an image that many
    pixels larger on every side (the same focal length)."""
    axes = camera_axes(EYE, fixation)[0]
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = axes.T, EYE
    focal_px = 120 / np.tan(np.radians(PROBLEM_SETTING["fov_y_deg"]) / 2)
    width, height = 320 + 2 * border_px, 240 + 2 * border_px
    fov_y = np.degrees(2 * np.arctan(height / 2 / focal_px))
    camera = CameraConfig(width=width, height=height, focal=CameraConfig.FovDegrees(y=fov_y))
    shape = ({"boxes": [(0, centre, CONTAINER_SIZE)]} if kind == "container"
             else {"spheres": [(2, centre, OBJECT_RADIUS)]})
    detections = project_entities(camera_pose_world=pose, intrinsics=intrinsics_from_camera_config(camera),
                                  width=width, height=height, **shape)
    return bool(detections) and not detections[0].touches_border


RASTER_BAND_PX = 2
"""How far inside the image's edge the detector's border lies: a blob touches it when a pixel of
the outer rows or columns is lit, whose centres are half a pixel in, while the view's pyramid is
the continuous edge (``field_of_view``); an entity the pyramid holds whole may light them."""


@pytest.mark.parametrize("kind", ["container", "object"])
def test_an_imagined_look_sees_an_entity_only_where_the_detector_would_see_it_whole(q, model, kind):
    """Fixations on a grid about the entity: wherever the problem lets an imagined look see it,
    the detector sees it whole, up to the outer pixels (``RASTER_BAND_PX``); the grid holds views
    whose centre is in the image while the border cuts the entity by more (which a test of the
    belief mean alone lets a look see), and these imagine nothing: an arm's V^p there is its V^o."""
    entity, state = (0, TO_RELEASE) if kind == "container" else (2, TO_GRASP)
    centre = CONTAINER_PLACES["right"] if kind == "container" else np.array([0.4, -0.2, OBJECT_Z])
    belief = _belief(entity, centre[:2], 0.004, kind=kind)
    xs, ys = np.meshgrid(np.linspace(centre[0] - 0.25, centre[0] + 0.25, 21),
                         np.linspace(centre[1] - 0.3, centre[1] + 0.3, 21))
    fixations = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    problem = _problem(q, model, [ArmOutlook("right", state, entity)], [belief], search=fixations,
                       object_radius=OBJECT_RADIUS, container_radius=CONTAINER_BOUNDING_RADIUS)
    sees = problem.sees(entity)[1:]
    whole = np.array([_seen_whole_by_the_detector(f, centre, kind) for f in fixations])
    whole_but_the_raster = np.array([_seen_whole_by_the_detector(f, centre, kind, RASTER_BAND_PX)
                                     for f in fixations])
    view = PROBLEM_SETTING["fov_y_deg"], PROBLEM_SETTING["aspect"]
    centre_in_view = in_field_of_view(EYE, fixations, centre, *view)[:, 0]
    cut = centre_in_view & ~whole_but_the_raster
    assert cut.sum() >= 5 and (sees & whole).sum() >= 5
    assert not (sees & ~whole_but_the_raster).any()
    current = gv.current_value(q, problem.arms[0], belief, problem.success)
    values = observed_values(problem, problem.arms[0], belief, current)[1:]
    np.testing.assert_array_equal(values[cut], current)
