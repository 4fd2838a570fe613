"""Triangulation: rendered fixations with the rig, the noise model's effect
with eccentricity, and the Triangulator system."""

import dataclasses as dc

import numpy as np
import pytest

from gazedrake.immutable import frozen_array
from gazedrake.perception.detection.fixation_reader import DetectionSet
from gazedrake.perception.detection.label_blobs import Detection, detect_entities
from gazedrake.perception.estimation.triangulation import (
    NoiseModel,
    estimate_fixation,
    intrinsics_from_camera_config,
    noisy_head_reading,
    triangulate,
)
from gazedrake.perception.estimation.triangulator_system import ObservationSet, Triangulator, plane_heights
from gazedrake.perception.model.render_rig import RenderRig
from gazedrake.robot.gaze_geometry import eye_pose_world, solve_head_angles
from gazedrake.scenario import Scenario

FIXATIONS = ([0.27, 0.0, 0.02], [0.20, -0.12, 0.02], [0.32, 0.15, 0.02])
FOVEAL = 0.05
"""Largest angle from the optical axis (rad) counted as foveal."""

PERIPHERAL = 0.35
"""Smallest angle from the optical axis (rad) counted as peripheral."""


@pytest.fixture(scope="module")
def rig():
    return RenderRig(Scenario())


@pytest.fixture(scope="module")
def intrinsics():
    return intrinsics_from_camera_config(Scenario().camera)


def _render(rig, fixation, objects):
    """True head angles and the object detections of one fixation."""
    q_head = solve_head_angles(fixation)
    rig.set_head(q_head)
    ids = rig.set_objects(objects)
    seen = [d for d in detect_entities(rig.label_image(),
                                       rig.scene.label_to_entity)
            if d.entity_id in ids]
    return q_head, ids, seen


def test_intrinsics_match_the_render(rig, intrinsics):
    """A sphere on the optical axis has its blob centroid at the principal
    point (which includes RenderEngineVtk's half-pixel shift)."""
    q_head = solve_head_angles(FIXATIONS[0])
    pose = eye_pose_world(q_head)
    _, _, seen = _render(rig, FIXATIONS[0], [pose[:3, 3] + 0.25 * pose[:3, 2]])
    np.testing.assert_allclose(seen[0].centroid, (intrinsics.cx,
                                                  intrinsics.cy), atol=0.05)
    assert intrinsics.fx == pytest.approx(
        120.0 / np.tan(np.deg2rad(Scenario().camera.focal.y / 2)))


def test_triangulate_inverts_a_projection(intrinsics):
    pose = eye_pose_world(solve_head_angles(FIXATIONS[1]))
    points = np.array([[0.25, -0.05, 0.02], [0.15, -0.2, 0.02]])
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    uv = local[:, :2] / local[:, 2:] * [intrinsics.fx, intrinsics.fy] + [
        intrinsics.cx, intrinsics.cy]
    np.testing.assert_allclose(triangulate(uv, pose, intrinsics, 0.02),
                               points, atol=1e-12)
    np.testing.assert_allclose(triangulate(uv[0], pose, intrinsics, 0.02),
                               points[0], atol=1e-12)
    upward = triangulate(uv[0], pose, intrinsics, pose[2, 3] + 1.0)
    assert np.all(np.isnan(upward))


@pytest.mark.parametrize("fixation", FIXATIONS)
def test_noiseless_fixated_object_within_2_mm(rig, intrinsics, fixation):
    q_head, _, seen = _render(rig, fixation, [fixation])
    estimate = triangulate(seen[0].centroid, eye_pose_world(q_head),
                           intrinsics, 0.02)
    assert np.linalg.norm(estimate - fixation) < 0.002


def _layout(fixation, rng):
    """Objects spread over the view of ``fixation``: one on it and two
    rings of eight around it, at random radii and phase."""
    angle = rng.uniform(0, 2 * np.pi) + np.arange(8) * np.pi / 4
    rings = [radius * np.column_stack([np.cos(angle + k * np.pi / 8),
                                       np.sin(angle + k * np.pi / 8),
                                       np.zeros(8)])
             for k, radius in enumerate([rng.uniform(0.06, 0.09),
                                         rng.uniform(0.12, 0.16)])]
    return np.vstack([fixation, fixation + rings[0], fixation + rings[1]])


def _errors(rig, intrinsics, noise, seed, images=24):
    """Eccentricity (rad) and x-y error (m) of every fully visible object
    over ``images`` fixations; layouts depend on the image only, noise on
    ``seed``."""
    heights = plane_heights(rig.scene)
    eccentricity, error = [], []
    for i in range(images):
        layout_rng = np.random.default_rng([7, i])
        fixation = np.array(FIXATIONS[i % 3]) + [
            *layout_rng.uniform(-0.03, 0.03, 2), 0.0]
        objects = _layout(fixation, layout_rng)
        q_head, ids, seen = _render(rig, fixation, objects)
        seen = [d for d in seen if not d.touches_border]
        result = estimate_fixation(
            seen, q_head, intrinsics=intrinsics, heights=heights,
            noise=noise, rng=np.random.default_rng([seed, i]))
        truth = objects[[ids.index(e) for e in result.entity_ids]]
        pose = eye_pose_world(q_head)
        rays = truth - pose[:3, 3]
        cos = rays @ pose[:3, 2] / np.linalg.norm(rays, axis=1)
        eccentricity.append(np.arccos(np.clip(cos, -1, 1)))
        error.append(np.linalg.norm(result.estimates[:, :2] - truth[:, :2],
                                    axis=1))
    return np.concatenate(eccentricity), np.concatenate(error)


def test_error_grows_with_eccentricity(rig, intrinsics):
    eccentricity, error = _errors(rig, intrinsics, NoiseModel(), seed=1)
    foveal = error[eccentricity < FOVEAL]
    peripheral = error[eccentricity > PERIPHERAL]
    assert len(foveal) >= 20 and len(peripheral) >= 20
    assert foveal.mean() < 0.006
    assert peripheral.mean() > 1.3 * foveal.mean()


def test_noiseless_error_is_the_small_deterministic_geometric_bias(
        rig, intrinsics):
    noiseless = NoiseModel(observation_noise=0.0)
    eccentricity, error = _errors(rig, intrinsics, noiseless, seed=1)
    _, other_seed = _errors(rig, intrinsics, noiseless, seed=2)
    np.testing.assert_array_equal(error, other_seed)
    assert error[eccentricity < FOVEAL].max() < 0.001
    peripheral = error[eccentricity > PERIPHERAL]
    assert len(peripheral) >= 20
    assert 0.0 < peripheral.mean() < 0.002
    _, noisy = _errors(rig, intrinsics, NoiseModel(), seed=1)
    assert noisy[eccentricity > PERIPHERAL].mean() > 2 * peripheral.mean()


def test_head_reading_noise_has_the_configured_std():
    rng = np.random.default_rng(0)
    noise = NoiseModel(joint_std_deg=0.4)
    readings = np.array([noisy_head_reading(np.ones(6), noise, rng)
                         for _ in range(4000)])
    np.testing.assert_allclose(readings.std(axis=0), np.deg2rad(0.4),
                               rtol=0.05)
    np.testing.assert_array_equal(
        noisy_head_reading(np.ones(6), NoiseModel(observation_noise=0.0),
                           rng), np.ones(6))


def _triangulator(rig, seed):
    scenario = Scenario()
    return Triangulator(camera_config=scenario.camera,
                        heights=plane_heights(rig.scene), noise=NoiseModel(),
                        seed=seed)


def _detection_set(fixation_id, rig, intrinsics):
    """A fixation of the table centre that sees one object there and the
    left container (a synthetic blob where its centre projects)."""
    q_head = solve_head_angles(FIXATIONS[0])
    pose = eye_pose_world(q_head)
    container = [0.24, 0.24, 0.015]
    local = (np.array(container) - pose[:3, 3]) @ pose[:3, :3]
    uv = local[:2] / local[2] * [intrinsics.fx, intrinsics.fy] + [
        intrinsics.cx, intrinsics.cy]
    detections = (Detection(1, 500, tuple(uv), False),
                  Detection(2, 900, (intrinsics.cx, intrinsics.cy), False))
    return DetectionSet(fixation_id, 1.5, frozen_array(FIXATIONS[0]),
                        frozen_array(q_head), detections)


def _observe(system, detection_set):
    context = system.CreateDefaultContext()
    system.GetInputPort("detections").FixValue(context, detection_set)
    return system.GetOutputPort("observations").Eval(context)


def test_triangulator_output(rig, intrinsics):
    system = _triangulator(rig, seed=3)
    observed = _observe(system, _detection_set(5, rig, intrinsics))
    assert isinstance(observed, ObservationSet)
    assert (observed.fixation_id, observed.time) == (5, 1.5)
    assert [e.entity_id for e in observed.estimates] == [1, 2]
    container, obj = observed.estimates
    assert container.height == pytest.approx(0.015)
    assert obj.height == pytest.approx(0.02)
    # The container is far in the periphery, where estimates are a few
    # centimetres off (NoiseModel: up to 20 px of centroid noise).
    np.testing.assert_allclose(container.estimate_xy, [0.24, 0.24],
                               atol=0.06)
    np.testing.assert_allclose(obj.estimate_xy, FIXATIONS[0][:2], atol=0.02)
    assert not obj.estimate_xy.flags.writeable
    true_eye = eye_pose_world(solve_head_angles(FIXATIONS[0]))[:3, 3]
    assert 0 < np.linalg.norm(observed.eye_position - true_eye) < 0.005


def test_triangulator_noise_is_deterministic_per_fixation(rig, intrinsics):
    first = _observe(_triangulator(rig, seed=3),
                     _detection_set(5, rig, intrinsics))
    again = _observe(_triangulator(rig, seed=3),
                     _detection_set(5, rig, intrinsics))
    other_fixation = _observe(_triangulator(rig, seed=3),
                              _detection_set(6, rig, intrinsics))
    other_seed = _observe(_triangulator(rig, seed=4),
                          _detection_set(5, rig, intrinsics))
    xy = [o.estimates[1].estimate_xy
          for o in (first, again, other_fixation, other_seed)]
    np.testing.assert_array_equal(xy[0], xy[1])
    assert not np.array_equal(xy[0], xy[2])
    assert not np.array_equal(xy[0], xy[3])


def test_visible_fraction_of_a_whole_and_a_half_hidden_sphere():
    from gazedrake.perception.estimation.triangulation import Intrinsics, visible_fraction
    intrinsics = Intrinsics(257.34, 257.34, 159.0, 119.0)
    camera = np.zeros(3)
    estimate = np.array([0.0, 0.0, 0.4])
    whole = np.pi * (257.34 * 0.02 / 0.4) ** 2
    assert visible_fraction(whole, estimate, camera, intrinsics, 0.02) == \
        pytest.approx(1.0)
    assert visible_fraction(whole / 2, estimate, camera, intrinsics,
                            0.02) == pytest.approx(0.5)


def test_blobs_cut_by_the_border_are_not_used_containers_included(rig, intrinsics):
    whole = _detection_set(5, rig, intrinsics)
    container, obj = whole.detections
    cut = dc.replace(whole, detections=(dc.replace(container, touches_border=True), obj))
    assert [e.entity_id for e in _observe(_triangulator(rig, seed=3), cut).estimates] == [2]


def test_a_container_mostly_hidden_by_a_hand_is_not_used(rig, intrinsics):
    scenario = Scenario()
    system = Triangulator(camera_config=scenario.camera, heights=plane_heights(rig.scene),
                          noise=NoiseModel(), seed=3, object_ids=[2], min_visible_fraction=0.5)
    whole = _detection_set(5, rig, intrinsics)
    container, obj = whole.detections
    hidden = dc.replace(whole, detections=(dc.replace(container, pixel_count=200), obj))
    assert [e.entity_id for e in _observe(system, hidden).estimates] == [2]


def test_repeated_looks_at_one_point_share_the_joint_reading_error(rig, intrinsics):
    system = _triangulator(rig, seed=3)
    first = _observe(system, _detection_set(5, rig, intrinsics))
    again = _observe(system, _detection_set(9, rig, intrinsics))
    np.testing.assert_array_equal(first.eye_position, again.eye_position)
    assert not np.array_equal(first.estimates[1].estimate_xy, again.estimates[1].estimate_xy)


def test_pose_keys_are_the_fixation_point_to_one_millimetre():
    from gazedrake.perception.estimation.triangulation import pose_key, pose_keys
    rng = np.random.default_rng(13)
    points = np.vstack([rng.uniform(-60.0, 60.0, (200, 3)), rng.uniform(-1.0, 1.0, (200, 3))])

    def by_hand(point):
        x, y, z = (min(max(round(v * 1000.0), -49_999), 49_999) + 50_000 for v in point)
        return (x * 100_000 + y) * 100_000 + z

    expected = [by_hand(p) for p in points]
    assert pose_keys(points).tolist() == expected
    assert [pose_key(p) for p in points] == expected


def test_one_pose_key_is_the_batched_one_at_ties_limits_and_non_finite_points():
    from gazedrake.perception.estimation.triangulation import pose_key, pose_keys
    points = np.array([[0.0005, -0.0005, 0.0015], [0.0025, -0.0, 1e-300], [49.9995, -49.9995, 50.0005],
                       [1e300, -1e300, 0.0], [1e306, 0.2, -0.1]])
    with np.errstate(over="ignore", invalid="ignore"):
        assert [pose_key(p) for p in points] == pose_keys(points).tolist()
        for odd in ([np.nan, 0.0, 0.0], [np.inf, 0.0, 0.0]):
            assert pose_key(np.array(odd)) == pose_keys(np.array([odd]))[0]
