"""The container's view test of the imagined sightings (``agent.ContainerViewTest``,
``GazeProblem.seen_probability``): the box seen whole as the detector sees it, weighed over the
container's belief, so that a look the border would cut promises no sighting (docs/results.md,
"Why reward stalls at 23.2 degrees")."""

import numpy as np
import pytest
from test_gaze_strategies import TO_RELEASE, _belief, _problem

from gazedrake.agent import ContainerViewTest
from gazedrake.decision import gaze_values as gv
from gazedrake.decision import horizon_values as hv
from gazedrake.decision.gaze_strategies import observed_values, uncertainty_reductions
from gazedrake.experiment.specs import TrialSpec, build_scenario
from gazedrake.messages import ArmOutlook
from gazedrake.perception.detection.projection import box_seen_whole
from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config
from gazedrake.robot.gaze_geometry import eye_pose_world, solve_head_angles
from gazedrake.world.scene_models import CONTAINER_SIZE

CENTRE = np.array([0.24, -0.24, 0.015])
"""The right container's usual place."""


def _scenario(fov):
    return build_scenario(TrialSpec("reward", "reward", 0.01, 0, (
        f"camera: {{focal: !FovDegrees {{y: {fov}}}}}\nperception: {{detector: projection}}",), 300.0),
        check_files=False)


@pytest.mark.parametrize("fov", [23.2, 38.6])
def test_the_corner_test_agrees_with_the_detectors_rasterised_box(fov):
    scenario = _scenario(fov)
    rng = np.random.default_rng(0)
    fixations = CENTRE + np.column_stack([rng.uniform(-0.06, 0.06, (20, 2)), np.zeros(20)])
    boxes = CENTRE + np.column_stack([rng.uniform(-0.03, 0.03, (15, 2)), np.zeros(15)])
    seen = ContainerViewTest(scenario)(fixations, boxes)
    intrinsics, camera = intrinsics_from_camera_config(scenario.camera), scenario.camera
    detector = np.array([[box_seen_whole(camera_pose_world=eye_pose_world(solve_head_angles(f)), intrinsics=intrinsics,
                                         width=camera.width, height=camera.height, centre=b, size=CONTAINER_SIZE)
                          for b in boxes] for f in fixations])
    assert 0.0 < seen.mean() < 1.0 if fov == 23.2 else seen.mean() > 0.8
    assert (seen == detector).mean() >= 0.98     # they differ only where a corner grazes the border pixel


def test_a_look_at_an_uncertain_container_at_a_narrow_view_promises_a_sighting_only_as_likely_as_it_is(q, model):
    test = ContainerViewTest(_scenario(23.2))
    wide = _belief(0, CENTRE[:2] + [0.015, -0.015], 0.015, kind="container")
    arms = [ArmOutlook("right", TO_RELEASE, 0)]
    sphere = _problem(q, model, arms, [wide], fov_y_deg=23.2)
    boxed = _problem(q, model, arms, [wide], fov_y_deg=23.2, container_view_test=test)
    own_look = 0                                  # the fixation on the belief's mean
    assert sphere.seen_probability(0)[own_look] == 1.0
    assert 0.0 < boxed.seen_probability(0)[own_look] < 0.9
    assert np.array_equal(sphere.seen_probability(0), sphere.sees(0).astype(float))


def _half_seen(fixations, centres):
    """A view test that holds the box whole for the first half of its places, from every fixation."""
    seen = np.zeros((len(fixations), len(centres)), dtype=bool)
    seen[:, : len(centres) // 2] = True
    return seen


def _all_seen(fixations, centres):
    return np.ones((len(fixations), len(centres)), dtype=bool)


def _container_decision_problems(q, model):
    """The same decision twice, seeded alike: the container seen whole from
    every view, and seen whole for half of its belief's mass."""
    container = _belief(0, (0.3, -0.28), 0.015, kind="container")
    arm = ArmOutlook("right", TO_RELEASE, 0, decision_at=10.0 + 2.0)
    return [_problem(q, model, [arm], [container], diffusion_std=0.0, container_view_test=test)
            for test in (_all_seen, _half_seen)]


def test_a_look_seen_whole_half_the_time_is_worth_half_its_gain_to_every_imagining_strategy(q, model):
    """A look the border cuts changes nothing, so each strategy's expected
    gain of a look is p times the gain of a look that shows the entity
    whole: eq. 8's V^o + p (V^p - V^o), reward_horizon's unbiased gain, and
    the uncertainty reduction."""
    whole, half = _container_decision_problems(q, model)
    np.testing.assert_array_equal(half.seen_probability(0)[whole.sees(0)], 0.5)
    arm = whole.arms[0]
    current = gv.current_value(q, arm, whole.belief(0), whole.success.for_side("right"))
    v_whole = observed_values(whole, arm, whole.belief(0), current)
    v_half = observed_values(half, arm, half.belief(0), current)
    assert (v_whole - current).max() > 0.005
    np.testing.assert_allclose(v_half - current, 0.5 * (v_whole - current), atol=1e-12)

    whole, half = _container_decision_problems(q, model)
    decisions = hv.gated_decisions(arm, whole.time, whole.fixation_cycle_time)
    diffusion = hv.Diffusion(0.0, 3.0, whole.fixation_cycle_time)
    candidates = np.arange(whole.candidates.shape[0])
    g_whole = hv.look_values(whole, decisions, candidates, diffusion)
    g_half = hv.look_values(half, decisions, candidates, diffusion)
    assert g_whole.max() > 0.01
    np.testing.assert_allclose(g_half, 0.5 * g_whole, atol=1e-12)

    whole, half = _container_decision_problems(q, model)
    r_whole, r_half = uncertainty_reductions(whole), uncertainty_reductions(half)
    assert r_whole[whole.sees(0)].min() > 0.0
    np.testing.assert_allclose(r_half, 0.5 * r_whole, atol=1e-15)
