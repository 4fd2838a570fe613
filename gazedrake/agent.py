"""The agent: what decides, as one Diagram built from the Scenario alone.

    detections ─► Triangulator ─► VisualMemory (particle filters) ─beliefs─┐
    {side}_arm.status, .palm_position ─► VisualMemory                      │
    {side}_arm.controller_state ─► ArmOptionChooser x2 ◄───────────────────┤
        ─► {side}_arm.option_command                                      │
        ─outlook─► GazeArbiter ◄─ gaze_state ◄─────────────────────────────┘
                   GazeArbiter ─► fixation_command (after the decision time)

The counterpart of the station (``gazedrake.station``): its inputs are
named as the station outputs they read, its outputs as the station inputs
they drive, so ``diagram.MakeGazeStation`` connects the two by name and
another agent (a learnt policy, a person, a bridge) can take its place.
It knows the scene only as the Scenario describes it
(``world.scene.SceneLayout``); only the ``oracle`` perception mode reads
the truth, ``ground_truth.world_state``. Outputs: ``fixation_command``,
``{side}_arm.option_command``, ``beliefs`` (for the replay) and one
``log_records.<system>`` per system that logs.
"""

import dataclasses as dc
import functools

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from gazedrake.arm_model.outcomes import FOOTPRINT_HALF_SIZE
from gazedrake.arm_model.qmdp import ArmModel, SuccessModel
from gazedrake.arm_model.smdp import load_q
from gazedrake.control.calibration_policy import GraspWhateverPolicy
from gazedrake.control.option_chooser import ArmOptionChooser
from gazedrake.control.policies import QmdpPolicy, RestingPolicy, ScriptedPolicy, SideAssignment, ValueGoals
from gazedrake.decision.arbiter import GazeArbiter
from gazedrake.decision.strategies import ProblemStrategy, strategy_entry
from gazedrake.log_records import LOG_RECORDS, ExportLogRecords
from gazedrake.perception.detection.projection import box_seen_whole
from gazedrake.perception.estimation.triangulation import NoiseModel, intrinsics_from_camera_config
from gazedrake.perception.estimation.triangulator_system import Triangulator, plane_heights
from gazedrake.perception.memory.oracle_beliefs import OracleBeliefs
from gazedrake.perception.memory.visual_memory_system import VisualMemorySystem
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.robot.gaze_geometry import eye_pose_world, solve_head_angles
from gazedrake.scenario import RepositoryPath, Scenario, observation_model_file
from gazedrake.task_model import SIDES, Option, side_xy, spawn_cells
from gazedrake.world.scene import SceneLayout, scene_layout
from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS


@dc.dataclass
class Agent:
    """The built agent and handles on its parts."""

    diagram: object
    choosers: dict
    arbiter: GazeArbiter


class _Shared:
    """What several systems of the agent use, loaded or built once (the
    learnt files only if some system needs them)."""

    def __init__(self, scenario: Scenario, scene: SceneLayout):
        self.scenario = scenario
        self.scene = scene

    @functools.cached_property
    def observation_model(self) -> ObservationModel:
        return ObservationModel.load(RepositoryPath(
            observation_model_file(self.scenario.perception)))

    @functools.cached_property
    def learnt_q(self):
        """The arm SMDP's learnt Q-values with the configuration they were
        learnt under (``smdp.load_q``)."""
        return load_q(RepositoryPath(self.scenario.policy.q_file))

    @functools.cached_property
    def arm_model(self) -> ArmModel:
        """The arm SMDP's learnt Q-values, their discount and the success
        model, for the arms' policy and the gaze alike."""
        learnt = self.learnt_q
        return ArmModel(q=learnt.q, discount=learnt.config.gamma, success=success_model(self.scenario))

    @functools.cached_property
    def sides(self) -> SideAssignment:
        return SideAssignment(
            table_centre_y=self.scenario.table.centre_xy[1],
            container_ids={s: self.scene.containers[s].entity_id
                           for s in SIDES},
            value_goals=self.value_goals)

    @property
    def value_goals(self) -> ValueGoals | None:
        """The arms' goal choice by value, or None for the nearest object."""
        if self.scenario.policy.goal_choice != "value":
            return None
        return ValueGoals(
            model=self.arm_model,
            move_duration=self.scenario.arms.option_mean_durations[
                Option.MOVE_TO_OBJECT],
            step_reward=self.learnt_q.config.step_reward)

    @functools.cached_property
    def search_points(self) -> np.ndarray:
        return search_points(self.scenario, self.scene)


def success_model(scenario: Scenario) -> SuccessModel:
    """When the arm's grasps and releases succeed, as its policy and the
    gaze strategies predict it: the sensitivity, the reach error, the
    container's footprint and, for the right arm (``for_side`` mirrors it),
    where a release aims from the container's estimate."""
    return SuccessModel(
        sensitivity=scenario.task.grasp_sensitivity,
        reach_error_std=scenario.arms.reach_error_std,
        container_half_size=FOOTPRINT_HALF_SIZE,
        release_offset=tuple(float(v) for v in scenario.arms.release_offset))


def _table_centre(scenario: Scenario, scene: SceneLayout) -> np.ndarray:
    return np.array([*scenario.table.centre_xy, scene.object_height()])


def _policy(shared: _Shared, side: str):
    scenario = shared.scenario
    if side not in scenario.task.working_arms:
        return RestingPolicy()
    if scenario.policy.name == "scripted":
        return ScriptedPolicy(sides=shared.sides)
    policy = QmdpPolicy(model=shared.arm_model, sides=shared.sides)
    return GraspWhateverPolicy(policy) if scenario.policy.calibration_grasps \
        else policy


def _add_choosers(builder, shared: _Shared) -> dict:
    """Each arm's option chooser, reading the arm's state as exported
    inputs."""
    choosers = {}
    for side in SIDES:
        chooser = builder.AddNamedSystem(f"{side}_arm_policy", ArmOptionChooser(
            side=side, policy=_policy(shared, side),
            mean_durations=shared.scenario.arms.option_mean_durations))
        builder.ExportInput(chooser.GetInputPort("controller_state"),
                            f"{side}_arm.controller_state")
        builder.ExportInput(chooser.GetInputPort("palm_position"),
                            f"{side}_arm.palm_position")
        builder.ExportOutput(chooser.GetOutputPort("option_command"),
                             f"{side}_arm.option_command")
        choosers[side] = chooser
    return choosers


def _add_beliefs(builder, shared: _Shared):
    """The source of beliefs: the oracle, or camera -> triangulation ->
    particle-filter memory. Returns the beliefs output port."""
    scenario, scene = shared.scenario, shared.scene
    if scenario.perception.mode == "oracle":
        oracle = builder.AddNamedSystem("oracle_beliefs",
                                        OracleBeliefs(scene=scene))
        builder.ExportInput(oracle.GetInputPort("world_state"),
                            "ground_truth.world_state")
        builder.ExportInput(oracle.GetInputPort("detections"), "detections")
        return oracle.GetOutputPort("beliefs")
    perception = scenario.perception
    triangulator = builder.AddNamedSystem("triangulator", Triangulator(
        camera_config=scenario.camera, heights=plane_heights(scene),
        noise=NoiseModel(observation_noise=perception.observation_noise),
        seed=scenario.random_seed,
        object_ids=[e.entity_id for e in scene.objects],
        min_visible_fraction=perception.min_visible_fraction))
    builder.ExportInput(triangulator.GetInputPort("detections"), "detections")
    memory = builder.AddNamedSystem("visual_memory", VisualMemorySystem(
        perception=perception, seed=scenario.random_seed,
        model=shared.observation_model,
        kinds={e.entity_id: e.kind for e in scene.entities}))
    builder.Connect(triangulator.GetOutputPort("observations"),
                    memory.GetInputPort("observations"))
    for side in SIDES:
        builder.ExportInput(memory.GetInputPort(f"{side}_arm_status"),
                            f"{side}_arm.status")
        builder.ConnectInput(f"{side}_arm.palm_position",
                             memory.GetInputPort(f"{side}_palm_position"))
    return memory.GetOutputPort("beliefs")


def search_points(scenario, scene) -> np.ndarray:
    """The fixed candidate fixations for finding what is not yet known:
    the table centre, and on each side the centre of the spawn region and
    the usual place of the container."""
    workspace = scenario.workspace
    spawn_centre = [np.mean(workspace.spawn_x), np.mean(workspace.spawn_y)]
    points = [_table_centre(scenario, scene)]
    for side in SIDES:
        for xy in (spawn_centre, workspace.container_xy):
            points.append([*side_xy(xy, side), scene.object_height()])
    return np.array(points)


def container_places(scenario) -> dict:
    """Side -> the usual place (3,) of its container's centre, which the
    robot knows before it has seen the container."""
    height = scenario.table.top_height + CONTAINER_SIZE[2] / 2
    return {side: np.array([*side_xy(scenario.workspace.container_xy, side), height]) for side in SIDES}


def container_views(scenario, points) -> dict:
    """Side -> (S,): whether the view from each search point holds the
    usual place of that side's container whole, nothing in front of it:
    its box, projected from that fixation's own eye pose (the head angles
    solved for the point) and rasterised as the projection detector does,
    is seen clear of the image border (``projection.box_seen_whole``). A
    search for a container never seen counts these views only; a test of
    the box's corners against the frustum from the current eye passed one
    whose blob the border cuts (docs/results.md, "Stalls found by the studies")."""
    camera = scenario.camera
    intrinsics = intrinsics_from_camera_config(camera)
    poses = [eye_pose_world(solve_head_angles(point)) for point in points]
    return {side: np.array([box_seen_whole(camera_pose_world=pose, intrinsics=intrinsics, width=camera.width,
                                           height=camera.height, centre=place, size=CONTAINER_SIZE)
                            for pose in poses])
            for side, place in container_places(scenario).items()}


class ContainerViewTest:
    """Whether the view of each fixation holds a container's box whole, for
    many places of the box: its eight corners, projected through the eye
    pose that fixation takes (the head angles solved for it), at least a
    pixel inside the image, as the triangulator needs a blob clear of the
    border."""

    _CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)

    def __init__(self, scenario):
        camera = scenario.camera
        self._intrinsics = intrinsics_from_camera_config(camera)
        self._width, self._height = camera.width, camera.height
        self._half = np.asarray(CONTAINER_SIZE, float) / 2

    def __call__(self, fixations, centres) -> np.ndarray:
        """(C, K): whether fixation c's view holds the box at centre k whole."""
        corners = np.asarray(centres, float)[:, None, :] + self._CORNERS * self._half      # (K, 8, 3)
        k = self._intrinsics
        seen = np.empty((len(fixations), len(corners)), dtype=bool)
        for c, point in enumerate(fixations):
            X_CW = _camera_from_world(tuple(map(float, point)))
            p = corners @ X_CW[:3, :3].T + X_CW[:3, 3]
            z = p[..., 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                u = k.fx * p[..., 0] / z + k.cx
                v = k.fy * p[..., 1] / z + k.cy
            inside = (z > 0) & (u >= 1) & (u <= self._width - 2) & (v >= 1) & (v <= self._height - 2)
            seen[c] = inside.all(axis=1)
        return seen


@functools.lru_cache(maxsize=1024)
def _camera_from_world(point: tuple) -> np.ndarray:
    """The camera-from-world transform (4, 4) of the eye pose that fixates
    ``point``: the head solve is most of a container view test's cost, and
    the candidates (search points, belief means between sightings) repeat
    from decision to decision; bounded, as the means move."""
    return np.linalg.inv(eye_pose_world(solve_head_angles(np.asarray(point, float))))


def spawn_regions(scenario, scene) -> dict:
    """Side -> the centres (K, 3) of the equal cells that tile its spawn
    region (``task_model.spawn_cells``): where the robot expects new objects."""
    workspace = scenario.workspace
    return {side: spawn_cells(workspace.spawn_x, workspace.spawn_y, side, scene.object_height())
            for side in SIDES}


def _strategy(shared: _Shared):
    scenario, scene = shared.scenario, shared.scene
    name = scenario.arbiter.strategy
    entry = strategy_entry(name)
    if entry.scripted:
        workspace = scenario.workspace
        spawn_centre = [np.mean(workspace.spawn_x), np.mean(workspace.spawn_y)]
        return entry.strategy_class(search_points={
            side: [*side_xy(spawn_centre, side), scene.object_height()]
            for side in SIDES})
    return ProblemStrategy(
        scenario=scenario, arm=shared.arm_model,
        model=shared.observation_model, search_points=shared.search_points,
        spawn_regions=spawn_regions(scenario, scene),
        container_views=container_views(scenario, shared.search_points),
        container_view_test=ContainerViewTest(scenario))


def _add_arbiter(builder, shared: _Shared, beliefs, choosers):
    scenario = shared.scenario
    arbiter = builder.AddNamedSystem("gaze_arbiter", GazeArbiter(
        strategy=_strategy(shared), config=scenario.arbiter,
        camera=scenario.camera, task=scenario.task,
        spawn_cells=spawn_regions(scenario, shared.scene),
        object_radius=OBJECT_RADIUS))
    for side, chooser in choosers.items():
        builder.Connect(beliefs, chooser.GetInputPort("beliefs"))
        builder.Connect(chooser.GetOutputPort("outlook"),
                        arbiter.GetInputPort(f"{side}_arm_outlook"))
    builder.Connect(beliefs, arbiter.GetInputPort("beliefs"))
    builder.ExportInput(arbiter.GetInputPort("gaze_state"), "gaze_state")
    builder.ExportOutput(arbiter.GetOutputPort("fixation_command"),
                         "fixation_command")
    return arbiter


def MakeAgent(scenario: Scenario) -> Agent:
    """Builds the agent of ``scenario`` (see the module's docstring for its
    ports)."""
    builder = DiagramBuilder()
    shared = _Shared(scenario, scene_layout(scenario))
    choosers = _add_choosers(builder, shared)
    beliefs = _add_beliefs(builder, shared)
    arbiter = _add_arbiter(builder, shared, beliefs, choosers)
    builder.ExportOutput(beliefs, "beliefs")
    ExportLogRecords(builder, LOG_RECORDS)
    diagram = builder.Build()
    diagram.set_name("agent")
    return Agent(diagram, choosers, arbiter)
