"""Builds the whole trial as one Drake Diagram from one Scenario.

    World ──object_positions──┐
    arms ──q──────────────────┼─► Mux ─► MultibodyPositionToGeometryPose ─► SceneGraph
    GazeController ──head─────┘                                   │
                                                  RgbdSensor (right eye) ─label─► Detector
    Detector ─► Triangulator ─► VisualMemory (particle filters) ─beliefs─►
        arms, GazeArbiter ─fixation─► GazeController
    World, arms, GazeController, Detector, VisualMemory, GazeArbiter
        ─log_records─► EventLogSink ("trial_log")

The plant is kinematic and stays outside the diagram; the systems with
events act only when something is due, driven by ``gazedrake.event_clock``.
"""

import dataclasses as dc
import functools

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.visualization import ApplyVisualizationConfig, VisualizationConfig

from gazedrake.arm_model.outcomes import FOOTPRINT_HALF_SIZE
from gazedrake.arm_model.qmdp import ArmModel, SuccessModel
from gazedrake.arm_model.smdp import load_q
from gazedrake.control import option_execution as execution
from gazedrake.control.arm_option_controller import ArmOptionController, ArmSettings
from gazedrake.control.calibration_policy import GraspWhateverPolicy
from gazedrake.control.gaze_controller import GazeController
from gazedrake.control.policies import QmdpPolicy, RestingPolicy, ScriptedPolicy, SideAssignment, ValueGoals
from gazedrake.decision.arbiter import GazeArbiter
from gazedrake.decision.strategies import ProblemSettings, ProblemStrategy, strategy_entry
from gazedrake.log_records import LOG_RECORDS
from gazedrake.perception.detector import DiagramSite, FixationReader
from gazedrake.perception.detectors import detector_kind
from gazedrake.perception.observation_model import ObservationModel
from gazedrake.perception.oracle import OracleBeliefs
from gazedrake.perception.projection import box_seen_whole
from gazedrake.perception.triangulation import NoiseModel, intrinsics_from_camera_config
from gazedrake.perception.triangulator import Triangulator, plane_heights
from gazedrake.perception.visual_memory_system import MemorySettings, VisualMemorySystem
from gazedrake.replay import BeliefMarker, GazeMarker, SetSeatedOppositeView
from gazedrake.robot.arm_ik import ArmInverseKinematics
from gazedrake.robot.gaze_geometry import eye_pose_world, solve_head_angles
from gazedrake.scenario import RepositoryPath, Scenario
from gazedrake.task_model import SIDES, Option, side_xy, spawn_cells
from gazedrake.trial_log import EventLogSink, TrialLog
from gazedrake.world import task
from gazedrake.world.scene import AddScene, MakeHumanoidPlant, Scene, table_bounds
from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS
from gazedrake.world.world_system import World


@dc.dataclass
class GazeStation:
    """The built diagram and handles on its parts."""

    diagram: object
    scene: Scene
    log_sink: EventLogSink
    world: World
    arms: dict
    gaze: GazeController
    detector: FixationReader
    arbiter: GazeArbiter

    def log(self, root_context) -> TrialLog:
        """The trial log of ``root_context`` (a Context of ``diagram``)."""
        return self.log_sink.GetLog(
            self.log_sink.GetMyContextFromRoot(root_context))


class _Shared:
    """What several systems of one diagram use, loaded or built once (the
    learnt files only if some system needs them)."""

    def __init__(self, scenario: Scenario, scene: Scene):
        self.scenario = scenario
        self.scene = scene

    @functools.cached_property
    def observation_model(self) -> ObservationModel:
        return ObservationModel.load(RepositoryPath(
            self.scenario.perception.observation_model_file()))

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


def _task_rules(scenario: Scenario, scene: Scene) -> task.TaskRules:
    workspace = scenario.workspace
    return task.TaskRules(
        seed=scenario.random_seed, table_height=scene.table_height,
        table_bounds=table_bounds(scenario),
        spawn_x=tuple(workspace.spawn_x),
        spawn_y_right=tuple(workspace.spawn_y),
        container_xy={s: scene.container_positions[s][:2] for s in SIDES},
        grasp_sensitivity=scenario.task.grasp_sensitivity,
        spawn_period=scenario.task.spawn_period,
        min_spacing=workspace.min_object_spacing,
        grasp_height=scenario.arms.grasp_height,
        spawn_sides=tuple(i for i, side in enumerate(SIDES)
                          if side in scenario.task.working_arms))


def _arm_settings(scenario: Scenario, scene: Scene) -> ArmSettings:
    arms = scenario.arms
    return ArmSettings(
        seed=scenario.random_seed,
        mean_durations=tuple(arms.option_mean_durations),
        duration_spread=arms.duration_spread,
        reach_error_std=arms.reach_error_std,
        grasp_sensitivity=scenario.task.grasp_sensitivity,
        retarget_distance=arms.retarget_distance,
        geometry=execution.OptionGeometry(
            table_height=scene.table_height, hover_offset_right=tuple(arms.hover_offset),
            grasp_height=arms.grasp_height,
            release_height=arms.release_height,
            rest_xy_right=tuple(scenario.workspace.rest_xy),
            release_offset_right=tuple(arms.release_offset)),
        object_slots={e.entity_id: slot
                      for slot, e in enumerate(scene.objects)},
        container_xy={e.entity_id: scene.container_positions[e.side][:2]
                      for e in scene.containers.values()})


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


def _table_centre(scenario: Scenario, scene: Scene) -> np.ndarray:
    return np.array([*scenario.table.centre_xy, scene.object_height()])


def _add_pose_pipeline(builder, scene: Scene, arms, gaze, world):
    """Arm, head and object positions, in the plant's order, into the
    SceneGraph; the multiplexer takes each source port's size, and together
    they must cover the plant's positions."""
    sources = [arms["right"].GetOutputPort("q"),
               arms["left"].GetOutputPort("q"),
               gaze.GetOutputPort("head_positions"),
               world.GetOutputPort("object_positions")]
    sizes = [port.size() for port in sources]
    if sum(sizes) != scene.plant.num_positions():
        raise ValueError(f"position sources of sizes {sizes} do not cover "
                         f"the plant's {scene.plant.num_positions()}")
    mux = builder.AddNamedSystem("plant_positions", Multiplexer(sizes))
    to_pose = builder.AddNamedSystem(
        "positions_to_poses", MultibodyPositionToGeometryPose(scene.plant))
    for i, port in enumerate(sources):
        builder.Connect(port, mux.get_input_port(i))
    builder.Connect(mux.get_output_port(), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(),
                    scene.scene_graph.get_source_pose_port(
                        scene.plant.get_source_id()))


def _policy(shared: _Shared, side: str):
    scenario = shared.scenario
    if side not in scenario.task.working_arms:
        return RestingPolicy()
    if scenario.policy.name == "scripted":
        return ScriptedPolicy(sides=shared.sides)
    policy = QmdpPolicy(model=shared.arm_model, sides=shared.sides)
    return GraspWhateverPolicy(policy) if scenario.policy.calibration_grasps \
        else policy


def _add_arms(builder, shared: _Shared, world):
    scenario, scene = shared.scenario, shared.scene
    settings = _arm_settings(scenario, scene)
    robot = MakeHumanoidPlant()
    arms = {}
    for side in SIDES:
        arm = builder.AddNamedSystem(f"{side}_arm", ArmOptionController(
            side=side, settings=settings,
            ik_solver=ArmInverseKinematics(plant=robot, side=side),
            policy=_policy(shared, side)))
        builder.Connect(world.GetOutputPort("state"),
                        arm.GetInputPort("world_state"))
        builder.Connect(arm.GetOutputPort("grip"),
                        world.GetInputPort(f"{side}_grip"))
        builder.Connect(arm.GetOutputPort("palm_position"),
                        world.GetInputPort(f"{side}_palm_position"))
        arms[side] = arm
    return arms


def _add_detector(builder, scenario, scene, world, arms, gaze):
    """The detector the Scenario names (``perception.detectors``), reading
    the gaze it serves."""
    kind = detector_kind(scenario.perception.detector)
    detector = kind.add_to_diagram(DiagramSite(builder, scenario, scene, world, arms))
    builder.Connect(gaze.GetOutputPort("gaze_state"),
                    detector.GetInputPort("gaze_state"))
    builder.Connect(gaze.GetOutputPort("head_positions"),
                    detector.GetInputPort("head_positions"))
    return detector


def _add_beliefs(builder, shared: _Shared, detector, world, arms):
    """The source of beliefs: the oracle, or camera -> triangulation ->
    particle-filter memory. Returns the beliefs output port."""
    scenario, scene = shared.scenario, shared.scene
    if scenario.perception.mode == "oracle":
        oracle = builder.AddNamedSystem("oracle_beliefs",
                                        OracleBeliefs(scene=scene))
        builder.Connect(world.GetOutputPort("state"),
                        oracle.GetInputPort("world_state"))
        builder.Connect(detector.GetOutputPort("detections"),
                        oracle.GetInputPort("detections"))
        return oracle.GetOutputPort("beliefs")
    perception = scenario.perception
    triangulator = builder.AddNamedSystem("triangulator", Triangulator(
        camera_config=scenario.camera, heights=plane_heights(scene),
        noise=NoiseModel(observation_noise=perception.observation_noise),
        seed=scenario.random_seed,
        object_ids=[e.entity_id for e in scene.objects],
        min_visible_fraction=perception.min_visible_fraction))
    builder.Connect(detector.GetOutputPort("detections"),
                    triangulator.GetInputPort("detections"))
    memory = builder.AddNamedSystem("visual_memory", VisualMemorySystem(
        settings=MemorySettings(
            seed=scenario.random_seed, model=shared.observation_model,
            n_particles=perception.n_particles,
            diffusion_std=perception.diffusion_std,
            unseen_interval=perception.unseen_interval,
            kinds={e.entity_id: e.kind for e in scene.entities})))
    builder.Connect(triangulator.GetOutputPort("observations"),
                    memory.GetInputPort("observations"))
    for side, arm in arms.items():
        builder.Connect(arm.GetOutputPort("status"),
                        memory.GetInputPort(f"{side}_arm_status"))
        builder.Connect(arm.GetOutputPort("palm_position"),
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
    whose blob the border cuts (README, "Stalls found by the studies")."""
    camera = scenario.camera
    intrinsics = intrinsics_from_camera_config(camera)
    poses = [eye_pose_world(solve_head_angles(point)) for point in points]
    return {side: np.array([box_seen_whole(camera_pose_world=pose, intrinsics=intrinsics, width=camera.width,
                                           height=camera.height, centre=place, size=CONTAINER_SIZE)
                            for pose in poses])
            for side, place in container_places(scenario).items()}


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
    camera = scenario.camera
    return ProblemStrategy(name=name, settings=ProblemSettings(
        seed=scenario.random_seed, arm=shared.arm_model,
        model=shared.observation_model,
        search_points=shared.search_points,
        spawn_regions=spawn_regions(scenario, scene),
        fov_y_deg=camera.focal.y, aspect=camera.width / camera.height,
        object_radius=OBJECT_RADIUS, container_views=container_views(scenario, shared.search_points),
        n_observations=scenario.arbiter.n_imaginary_observations,
        fixation_cycle_time=scenario.gaze.neck_time,
        diffusion_std=scenario.perception.diffusion_std,
        unseen_interval=scenario.perception.unseen_interval,
        table_centre_y=scenario.table.centre_xy[1]))


def fixation_time(scenario) -> float:
    """The least time a decision holds the eyes on the current fixation:
    the arbiter field its strategy's entry names (Sprague and Ballard's
    fixed fixation duration for theirs), nothing for the others."""
    field = strategy_entry(scenario.arbiter.strategy).fixation_time_field
    return float(getattr(scenario.arbiter, field)) if field else 0.0


def _add_arbiter(builder, shared: _Shared, beliefs, arms, gaze):
    scenario = shared.scenario
    camera = scenario.camera
    arbiter = builder.AddNamedSystem("gaze_arbiter", GazeArbiter(
        strategy=_strategy(shared),
        decision_time_mode=scenario.arbiter.decision_time,
        fixed_decision_time=scenario.arbiter.fixed_decision_time,
        paper_decision_time=scenario.arbiter.paper_decision_time,
        shortest_decision_time=fixation_time(scenario),
        spawn_cells=spawn_regions(scenario, shared.scene),
        camera_fov_y_deg=camera.focal.y,
        camera_aspect=camera.width / camera.height,
        object_radius=OBJECT_RADIUS,
        initial_objects=scenario.task.initial_objects,
        spawn_period=scenario.task.spawn_period))
    for side, arm in arms.items():
        builder.Connect(beliefs, arm.GetInputPort("beliefs"))
        builder.Connect(arm.GetOutputPort("outlook"),
                        arbiter.GetInputPort(f"{side}_arm_outlook"))
    builder.Connect(beliefs, arbiter.GetInputPort("beliefs"))
    builder.Connect(gaze.GetOutputPort("gaze_state"),
                    arbiter.GetInputPort("gaze_state"))
    builder.Connect(arbiter.GetOutputPort("fixation_command"),
                    gaze.GetInputPort("fixation_command"))
    return arbiter


def MakeGazeStation(scenario: Scenario, *, meshcat=None) -> GazeStation:
    """Builds the diagram of one trial. With ``meshcat``, the scene, the
    fixation marker and the gaze ray are drawn there."""
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario)
    shared = _Shared(scenario, scene)
    world = builder.AddNamedSystem("world", World(
        rules=_task_rules(scenario, scene), pool_size=len(scene.objects),
        initial_objects=scenario.task.initial_objects))
    arms = _add_arms(builder, shared, world)
    gaze = builder.AddNamedSystem("gaze_controller", GazeController(
        eyes_time=scenario.gaze.eyes_time, neck_time=scenario.gaze.neck_time,
        min_fixation_time=scenario.gaze.min_fixation_time))
    _add_pose_pipeline(builder, scene, arms, gaze, world)
    detector = _add_detector(builder, scenario, scene, world, arms, gaze)
    beliefs = _add_beliefs(builder, shared, detector, world, arms)
    arbiter = _add_arbiter(builder, shared, beliefs, arms, gaze)
    log_sink = _add_log_sink(builder)
    if meshcat is not None:
        _add_visualization(builder, scenario, scene, gaze, beliefs, meshcat)
    diagram = builder.Build()
    diagram.set_name("gaze_station")
    return GazeStation(diagram, scene, log_sink, world, arms, gaze, detector,
                       arbiter)


def _add_log_sink(builder) -> EventLogSink:
    """The trial log: one input per system that logs, in the order the
    systems were added (the event clock's order, so the log keeps the order
    in which the updates made the records)."""
    producers = [s for s in builder.GetSystems()
                 if s.HasOutputPort(LOG_RECORDS)]
    sink = builder.AddNamedSystem("trial_log", EventLogSink(
        producers=[s.get_name() for s in producers]))
    for system in producers:
        builder.Connect(system.GetOutputPort(LOG_RECORDS),
                        sink.GetInputPort(system.get_name()))
    return sink


def _add_visualization(builder, scenario, scene, gaze, beliefs, meshcat):
    period = 1.0 / scenario.replay.frames_per_second
    SetSeatedOppositeView(meshcat, scenario.table.centre_xy, scene.table_height)
    meshcat.SetProperty("/Axes", "visible", False)
    ApplyVisualizationConfig(
        VisualizationConfig(publish_period=period, publish_contacts=False,
                            publish_inertia=False, publish_proximity=False,
                            enable_alpha_sliders=False),
        builder=builder, plant=scene.plant, scene_graph=scene.scene_graph,
        meshcat=meshcat)
    marker = builder.AddNamedSystem("gaze_marker", GazeMarker(
        meshcat=meshcat, publish_period=period))
    builder.Connect(gaze.GetOutputPort("gaze_state"),
                    marker.GetInputPort("gaze_state"))
    builder.Connect(gaze.GetOutputPort("head_positions"),
                    marker.GetInputPort("head_positions"))
    belief_marker = builder.AddNamedSystem("belief_marker", BeliefMarker(
        meshcat=meshcat, entities=scene.entities,
        table_height=scene.table_height, publish_period=period))
    builder.Connect(beliefs, belief_marker.GetInputPort("beliefs"))
