"""The paper's premises that make gaze matter, checked on the default set-up
without placing any object in a trial.

1. Section I-A: "Since the camera has a limited field of view not all
   different motor systems can be assisted by a single fixation". No
   fixation point the head can reach over the table sees both arms' working
   regions at once: never any part of both containers, never both spawn
   regions whole.
2. Section III and Fig. 4: peripheral estimates are much worse than foveal
   ones. With the committed observation model and the arm's reach error, a
   grasp aimed at one peripheral sighting usually fails at 1 cm and
   sometimes succeeds at 2 cm; one aimed at a fixated sighting usually
   succeeds at 1 cm.
"""

import itertools

import numpy as np
import pytest

from gazedrake.perception.detection.field_of_view import in_field_of_view
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.robot.gaze_geometry import eye_pose_world, pointing_error, solve_head_angles
from gazedrake.scenario import RepositoryPath, Scenario
from gazedrake.task_model import CONTAINER_ENTITY_IDS, SIDES, side_xy
from gazedrake.world.scene import table_bounds
from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS

SCENARIO = Scenario()
FOV_Y = SCENARIO.camera.focal.y
ASPECT = SCENARIO.camera.width / SCENARIO.camera.height
OBJECT_Z = SCENARIO.table.top_height + OBJECT_RADIUS


def _container_corners(side) -> np.ndarray:
    x, y = side_xy(SCENARIO.workspace.container_xy, side)
    half_x, half_y, height = np.array(CONTAINER_SIZE) / [2, 2, 1]
    z0 = SCENARIO.table.top_height
    return np.array(list(itertools.product(
        (x - half_x, x + half_x), (y - half_y, y + half_y),
        (z0, z0 + height))))


def _spawn_grid(side) -> np.ndarray:
    w = SCENARIO.workspace
    return np.array([[*side_xy([x, y], side), OBJECT_Z]
                     for x in np.linspace(*w.spawn_x, 5)
                     for y in np.linspace(*w.spawn_y, 7)])


def reachable_fixations(step=0.02) -> list:
    """Fixation points on the object plane over the whole table that the
    head reaches within its joint limits (pointing error under 1 cm), with
    the eye position of the posture that fixates each."""
    (x0, x1), (y0, y1) = table_bounds(SCENARIO)
    reached = []
    for x in np.arange(x0, x1 + 1e-9, step):
        for y in np.arange(y0, y1 + 1e-9, step):
            point = np.array([x, y, OBJECT_Z])
            q = solve_head_angles(point)
            if pointing_error(q, point) < 0.01:
                reached.append((point, eye_pose_world(q)[:3, 3]))
    return reached


@pytest.fixture(scope="module")
def fixations():
    return reachable_fixations()


def test_the_head_reaches_most_of_the_table(fixations):
    assert len(fixations) > 400


def test_no_fixation_sees_part_of_both_containers(fixations):
    corners = {side: _container_corners(side) for side in SIDES}
    for point, eye in fixations:
        seen = [in_field_of_view(eye, point, corners[side], FOV_Y,
                                 ASPECT).any() for side in SIDES]
        assert not all(seen), f"fixating {point} sees both containers"


def test_no_fixation_sees_both_spawn_regions_whole(fixations):
    grids = {side: _spawn_grid(side) for side in SIDES}
    for point, eye in fixations:
        whole = [in_field_of_view(eye, point, grids[side], FOV_Y,
                                  ASPECT).all() for side in SIDES]
        assert not all(whole), f"fixating {point} sees both spawn regions"


def test_the_premise_needs_the_narrower_camera(fixations):
    """At iCub_SIM's 50 degrees the premise fails: the check can fail."""
    grids = {side: _spawn_grid(side) for side in SIDES}
    both = [all(in_field_of_view(eye, point, grids[side], 50.0,
                                 ASPECT).all() for side in SIDES)
            for point, eye in fixations]
    assert any(both)


# --- 2. peripheral against foveal estimates (the committed observation model) --

MODEL = ObservationModel.load(RepositoryPath(SCENARIO.perception.model_file))
PERIPHERY = 0.15
"""Eccentricity (rad) beyond which a sighting counts as peripheral: outside
the model's foveal cells (+-0.05 rad) and their neighbours."""


def _grasp_success(fixation, truth, sensitivity, rng, n=2000) -> float:
    """How often a grasp aimed at one sighting's estimate (an error from
    the model's cell, plus the arm's reach error) holds."""
    estimates = MODEL.sample(np.tile(fixation, (n, 1)), np.tile(truth, (n, 1)), rng)
    error = estimates - truth[:2] + rng.normal(0.0, SCENARIO.arms.reach_error_std, (n, 2))
    return float(np.mean(np.hypot(*error.T) <= sensitivity))


def _sightings(sensitivity):
    """Grasp success after one sighting: fixated objects (at three fixation
    points over the table centre and the spawn regions) and the peripheral
    ones, every spawn-grid point those fixations see off the fovea."""
    rng = np.random.default_rng(0)
    grid = np.vstack([_spawn_grid(side) for side in SIDES])
    fixations = [np.array([*side_xy([np.mean(SCENARIO.workspace.spawn_x), y], "right"), OBJECT_Z])
                 for y in (0.0, np.mean(SCENARIO.workspace.spawn_y), -np.mean(SCENARIO.workspace.spawn_y))]
    foveal, peripheral = [], []
    for fixation in fixations:
        eye = eye_pose_world(solve_head_angles(fixation))[:3, 3]
        foveal.append(_grasp_success(fixation, fixation, sensitivity, rng))
        to_fixation = (fixation - eye) / np.linalg.norm(fixation - eye)
        for point in grid[in_field_of_view(eye, fixation, grid, FOV_Y, ASPECT)]:
            direction = (point - eye) / np.linalg.norm(point - eye)
            if np.arccos(np.clip(direction @ to_fixation, -1, 1)) > PERIPHERY:
                peripheral.append(_grasp_success(fixation, point, sensitivity, rng, 500))
    return np.array(foveal), np.array(peripheral)


def test_at_1cm_a_fixation_suffices_and_a_peripheral_sighting_usually_not():
    foveal, peripheral = _sightings(0.01)
    assert len(peripheral) >= 40
    assert foveal.min() > 0.8
    assert np.median(peripheral) < 0.5
    assert np.mean(peripheral < 0.5) > 0.5


def test_at_2cm_the_periphery_is_sometimes_enough():
    _, peripheral = _sightings(0.02)
    assert 0.3 < np.median(peripheral) < 0.95
    assert np.mean(peripheral > 0.8) > 0.1


# --- the resting hands hide neither spawn region nor container -----------------

def _rest_postures():
    from gazedrake.robot.arm_ik import ArmInverseKinematics
    from gazedrake.world.scene import MakeHumanoidPlant
    plant = MakeHumanoidPlant()
    release_z = SCENARIO.table.top_height + SCENARIO.arms.release_height
    postures = {}
    for side in SIDES:
        solution = ArmInverseKinematics(plant=plant, side=side).solve(
            [*side_xy(SCENARIO.workspace.rest_xy, side), release_z])
        assert solution.success
        postures[side] = solution.q_arm
    return postures


def test_resting_hands_leave_new_objects_and_containers_visible():
    """Every spawn-grid object that a fixation on the spawn region or the
    table centre sees whole with the arms out of the way is still seen
    (at least min_visible_fraction of it) with both hands at rest, and so
    is each container from a fixation on it."""
    from gazedrake.perception.detection.label_blobs import detect_entities
    from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config, visible_fraction
    from gazedrake.perception.estimation.triangulator_system import container_visible_fraction
    from gazedrake.perception.model.render_rig import RenderRig
    rig = RenderRig(SCENARIO)
    intrinsics = intrinsics_from_camera_config(SCENARIO.camera)
    rest = _rest_postures()
    minimum = SCENARIO.perception.min_visible_fraction

    def fraction(entity_id, truth, eye, kind):
        seen = [d for d in detect_entities(rig.label_image(), rig.scene.label_to_entity)
                if d.entity_id == entity_id and not d.touches_border]
        if not seen:
            return 0.0
        if kind == "container":
            return container_visible_fraction(seen[0].pixel_count, truth, eye, intrinsics)
        return visible_fraction(seen[0].pixel_count, truth, eye, intrinsics, OBJECT_RADIUS)

    def pose_arms(resting):
        for side in SIDES:
            rig.set_arm(side, rest[side] if resting else np.zeros(7))

    checked = 0
    w = SCENARIO.workspace
    for side in SIDES:
        grid = _spawn_grid(side)[::3]
        for fixation in ([*side_xy([np.mean(w.spawn_x), np.mean(w.spawn_y)], side), OBJECT_Z],
                         [*SCENARIO.table.centre_xy, OBJECT_Z]):
            q = solve_head_angles(np.array(fixation))
            rig.set_head(q)
            eye = eye_pose_world(q)[:3, 3]
            for point in grid:
                ids = rig.set_objects(point[None])
                pose_arms(False)
                if fraction(ids[0], point, eye, "object") < minimum:
                    continue
                pose_arms(True)
                assert fraction(ids[0], point, eye, "object") >= minimum, (side, fixation, point)
                checked += 1
        container = np.array([*side_xy(w.container_xy, side), SCENARIO.table.top_height
                              + CONTAINER_SIZE[2] / 2])
        q = solve_head_angles(container)
        rig.set_head(q)
        rig.set_objects(np.zeros((0, 3)))
        pose_arms(True)
        entity_id = 0 if side == "right" else 1
        assert fraction(entity_id, container, eye_pose_world(q)[:3, 3], "container") >= minimum
    assert checked >= 10


def test_the_old_rest_point_hid_new_objects():
    """Over the spawn region (the previous default) the check fails."""
    from gazedrake.perception.detection.label_blobs import detect_entities
    from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config, visible_fraction
    from gazedrake.perception.model.render_rig import RenderRig
    from gazedrake.robot.arm_ik import ArmInverseKinematics
    from gazedrake.world.scene import MakeHumanoidPlant
    rig = RenderRig(SCENARIO)
    solution = ArmInverseKinematics(plant=MakeHumanoidPlant(), side="right").solve(
        [0.22, -0.10, SCENARIO.table.top_height + SCENARIO.arms.release_height])
    rig.set_arm("right", solution.q_arm)
    point = np.array([0.22, -0.10, OBJECT_Z])
    q = solve_head_angles(point)
    rig.set_head(q)
    ids = rig.set_objects(point[None])
    seen = [d for d in detect_entities(rig.label_image(), rig.scene.label_to_entity)
            if d.entity_id == ids[0]]
    intrinsics = intrinsics_from_camera_config(SCENARIO.camera)
    eye = eye_pose_world(q)[:3, 3]
    assert not seen or visible_fraction(seen[0].pixel_count, point, eye, intrinsics,
                                        OBJECT_RADIUS) < SCENARIO.perception.min_visible_fraction


def _container_fraction_with_palm_at(offset_xy) -> float:
    """The right container's visible fraction from a fixation on it, the
    right palm at release height ``offset_xy`` (m) from the container's
    centre."""
    from gazedrake.perception.detection.label_blobs import detect_entities
    from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config
    from gazedrake.perception.estimation.triangulator_system import container_visible_fraction
    from gazedrake.perception.model.render_rig import RenderRig
    from gazedrake.robot.arm_ik import ArmInverseKinematics
    from gazedrake.world.scene import MakeHumanoidPlant
    rig = RenderRig(SCENARIO)
    centre = np.array([*side_xy(SCENARIO.workspace.container_xy, "right"),
                       SCENARIO.table.top_height + CONTAINER_SIZE[2] / 2])
    solution = ArmInverseKinematics(plant=MakeHumanoidPlant(), side="right").solve(
        [*(centre[:2] + offset_xy), SCENARIO.table.top_height + SCENARIO.arms.release_height])
    assert solution.success
    rig.set_arm("right", solution.q_arm)
    q = solve_head_angles(centre)
    rig.set_head(q)
    rig.set_objects(np.zeros((0, 3)))
    seen = [d for d in detect_entities(rig.label_image(), rig.scene.label_to_entity)
            if d.entity_id == 0 and not d.touches_border]
    return container_visible_fraction(seen[0].pixel_count, centre, eye_pose_world(q)[:3, 3],
                                      intrinsics_from_camera_config(SCENARIO.camera)) if seen else 0.0


def test_a_palm_over_its_container_hides_it_when_off_toward_the_eye():
    """The hand-occlusion defect (docs/results.md, "Known defects"): a palm at
    release height over the container's centre leaves it seen (78% of the
    box's pixels when measured), but one 4 cm toward the table's centre
    line, between the eye and the container, where a container belief
    off by that much sends it, hides more than the triangulator accepts,
    so a look there tells the memory nothing (45% when measured)."""
    minimum = SCENARIO.perception.min_visible_fraction
    assert _container_fraction_with_palm_at([0.0, 0.0]) >= minimum + 0.2
    assert _container_fraction_with_palm_at([0.0, 0.04]) < minimum


def test_a_palm_to_the_outside_of_its_container_leaves_it_seen():
    """The release pose the hand-occlusion defect's fix would use: 2 cm to
    the outside of the centre, the container stays seen (93-102% of the
    box's pixels when measured over the palm 4 cm either way in x)."""
    for dx in (-0.04, 0.0, 0.04):
        assert _container_fraction_with_palm_at([dx, -0.02]) >= 0.9, dx


def test_a_view_judged_to_hold_a_container_shows_it_clear_of_the_border():
    """At the map's fields of view, every search view the gaze judges to
    hold a container's usual place whole (``agent.container_views``)
    renders the container with a blob clear of the image border, as the
    triangulator needs. (The earlier test, every corner of the box in the
    frustum from the current eye, failed this at 46.3 degrees.)"""
    from gazedrake.agent import container_views, search_points
    from gazedrake.perception.detection.label_blobs import detect_entities
    from gazedrake.perception.model.render_rig import RenderRig
    from gazedrake.scenario import LoadScenario
    cut, judged = [], 0
    for fov in (23.2, 30.9, 38.6, 46.3):
        scenario = LoadScenario(data=f"camera: {{focal: !FovDegrees {{y: {fov}}}}}", check_files=False)
        rig = RenderRig(scenario)
        points = search_points(scenario, rig.scene)
        views = container_views(scenario, points)
        for index, point in enumerate(points):
            rig.set_head(solve_head_angles(point))
            seen = {d.entity_id: d for d in detect_entities(rig.label_image(), rig.scene.label_to_entity)}
            for side, entity_id in CONTAINER_ENTITY_IDS.items():
                if views[side][index]:
                    judged += 1
                    if entity_id not in seen or seen[entity_id].touches_border:
                        cut.append((fov, tuple(np.round(point, 3)), side))
    assert judged >= 8 and not cut, cut
