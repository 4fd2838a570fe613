"""The projection detector: a whole sphere's disc, blobs cut by the image
border, entities hidden by an arm or by a nearer entity, and agreement
with the rendered label image in a trial."""

import numpy as np
import projection_reference
import pytest
from conftest import camera_aimed_at, deterministic_scenario

from gazedrake.control.arm_option_controller import HOME_POSTURE
from gazedrake.perception.detection import projection
from gazedrake.perception.detection.projection import ArmOccluder, project_entities
from gazedrake.perception.estimation.triangulation import Intrinsics
from gazedrake.robot.humanoid_model import LINK_RADIUS, PALM_SIZE
from gazedrake.trial import RunTrial

INTRINSICS = Intrinsics(257.0, 257.0, 159.0, 119.0)
WIDTH, HEIGHT = 320, 240


def _look_along_x():
    """A camera at the origin whose optical axis is world x (image u along
    -y, v along -z)."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)
    return pose


def _project(spheres, occluders=()):
    return project_entities(camera_pose_world=_look_along_x(),
                            intrinsics=INTRINSICS, width=WIDTH,
                            height=HEIGHT, spheres=spheres,
                            occluders=occluders)


def test_a_sphere_on_the_axis_is_its_projected_disc():
    (seen,) = _project([(7, [0.4, 0.0, 0.0], 0.02)])
    radius_px = 257.0 * 0.02 / np.sqrt(0.4**2 - 0.02**2)
    assert seen.entity_id == 7 and not seen.touches_border
    assert seen.pixel_count == pytest.approx(np.pi * radius_px**2, rel=0.05)
    np.testing.assert_allclose(seen.centroid, (159.0, 119.0), atol=0.1)


def test_a_sphere_cut_by_the_border_has_part_of_its_pixels():
    # centre projected onto the left image edge (u = 0); the same sphere
    # seen whole there (a wider image) has twice the pixels
    y = 159.0 / 257.0 * 0.4
    whole = project_entities(
        camera_pose_world=_look_along_x(),
        intrinsics=INTRINSICS._replace(cx=259.0), width=520, height=HEIGHT,
        spheres=[(7, [0.4, y, 0.0], 0.02)])[0].pixel_count
    (cut,) = _project([(7, [0.4, y, 0.0], 0.02)])
    assert cut.touches_border
    assert cut.pixel_count == pytest.approx(whole / 2, rel=0.1)
    assert cut.centroid[0] > 3.0  # pulled inwards, as in a render
    assert _project([(7, [0.4, 2 * y, 0.0], 0.02)]) == ()


def test_an_entity_behind_the_hand_is_not_seen():
    arm = ArmOccluder("right", LINK_RADIUS["arm"], PALM_SIZE,
                      (-PALM_SIZE[0] / 4, 0.0, 0.0))
    _, palm_box = arm.geometry(HOME_POSTURE)
    direction = palm_box[:3, 3] / np.linalg.norm(palm_box[:3, 3])
    pose = np.eye(4)
    pose[:3, :3] = _look_along_x()[:3, :3]
    # aim the camera (at the origin) at the palm
    z = direction
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    behind = palm_box[:3, 3] + 0.15 * direction
    in_front = 0.5 * palm_box[:3, 3] + 0.03 * x  # beside the other's ray
    kwargs = dict(camera_pose_world=pose, intrinsics=INTRINSICS,
                  width=WIDTH, height=HEIGHT,
                  spheres=[(1, behind, 0.01), (2, in_front, 0.01)])
    assert [d.entity_id for d in project_entities(**kwargs)] == [1, 2]
    hidden = project_entities(**kwargs, occluders=[(arm, HOME_POSTURE)])
    assert [d.entity_id for d in hidden] == [2]


def test_a_sphere_behind_another_loses_the_pixels_they_share():
    alone = _project([(1, [0.5, 0.0, 0.0], 0.02)])[0]
    far, near = _project([(1, [0.5, 0.0, 0.0], 0.02),
                          (2, [0.4, 0.02, 0.0], 0.02)])
    near_alone = _project([(2, [0.4, 0.02, 0.0], 0.02)])[0]
    assert near.pixel_count == near_alone.pixel_count
    assert 0.2 * alone.pixel_count < far.pixel_count < 0.8 * alone.pixel_count
    # the near sphere lies to the left (+y) in the world, so to smaller u:
    # the far one's visible part, and its centroid, move to larger u
    assert far.centroid[0] > alone.centroid[0] + 2.0


def test_projection_agrees_with_the_rendered_label_image():
    """The same trial's first fixations (same gaze, same scene): the same
    entities seen, pixel counts and centroids close."""
    logs = {}
    for detector in ("rendered", "projection"):
        scenario = deterministic_scenario(seconds_per_trial=5.0)
        scenario.perception.detector = detector
        scenario.perception.projection_model_file = \
            scenario.perception.model_file
        logs[detector] = RunTrial(scenario).log.of_kind("fixation")
    rendered, projected = logs["rendered"][:3], logs["projection"][:3]
    assert [f["point"] for f in rendered] == [f["point"] for f in projected]
    for a, b in zip(rendered, projected):
        assert a["seen"] == b["seen"]
        whole = [(p, q) for p, q in zip(a["pixels"], b["pixels"]) if p > 300]
        for p, q in whole:
            assert q == pytest.approx(p, rel=0.25)
        assert len(a["centroids"]) == len(a["seen"])   # logged per entity
        for p, ca, cb in zip(a["pixels"], a["centroids"], b["centroids"]):
            if p > 300:
                assert np.hypot(*np.subtract(ca, cb)) < 2.0




def _brute_force_hidden(u, v, depth, pose, arms, nearer_spheres=()):
    """Every pixel's ray against every link, palm and nearer sphere,
    nothing culled."""
    origin = pose[:3, 3]
    rays = projection_reference._rays(u, v, pose, INTRINSICS)
    hidden = np.zeros(len(u), bool)
    for arm, q_arm in arms:
        segments, palm = arm.geometry(q_arm)
        for a, b in segments:
            distance, s = projection_reference._ray_capsule_distance(
                origin, rays, np.tile(a, (len(u), 1)),
                np.tile(b, (len(u), 1)), np.full(len(u), depth))
            hidden |= (distance <= arm.radius) & (s < depth)
        entry = projection_reference._ray_box_hit(origin, rays, palm[None],
                                        arm.half_palm[None])[:, 0]
        hidden |= entry < depth
    for centre, radius in nearer_spheres:
        offset = np.asarray(centre) - origin
        distance = np.linalg.norm(offset)
        hidden |= rays @ (offset / distance) >= np.sqrt(
            1.0 - (radius / distance) ** 2)
    return hidden


def test_culled_arm_tests_hide_the_same_pixels_as_testing_every_ray():
    rng = np.random.default_rng(5)
    arms = [(ArmOccluder(side, LINK_RADIUS["arm"], PALM_SIZE,
                         (-PALM_SIZE[0] / 4, 0.0, 0.0)), HOME_POSTURE)
            for side in ("right", "left")]
    _, palm = arms[0][0].geometry(HOME_POSTURE)
    checked = 0
    for _ in range(20):
        pose = camera_aimed_at(palm[:3, 3] + rng.normal(0.0, 0.05, 3))
        direction = pose[:3, 2]
        spheres = [(k, direction * rng.uniform(0.2, 0.6)
                    + rng.normal(0.0, 0.04, 3), 0.02) for k in range(4)]
        seen = {d.entity_id: d for d in project_entities(
            camera_pose_world=pose, intrinsics=INTRINSICS, width=WIDTH,
            height=HEIGHT, spheres=spheres, occluders=arms)}
        for entity_id, centre, radius in spheres:
            u, v = projection._sphere_pixels(centre, radius, pose,
                                             INTRINSICS, WIDTH, HEIGHT)
            if len(u) == 0:
                continue
            depth = np.linalg.norm(centre)
            nearer = [(c, r) for _, c, r in spheres
                      if np.linalg.norm(c) < depth]
            hidden = _brute_force_hidden(u, v, depth, pose, arms, nearer)
            expected = int((~hidden).sum())
            got = seen[entity_id].pixel_count if entity_id in seen else 0
            assert got == expected
            checked += int(hidden.any())
    assert checked > 5  # the arms did hide pixels in many of the views
