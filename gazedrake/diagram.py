"""Builds the whole trial as one Drake Diagram from one Scenario.

    World ──object_positions──┐
    arms ──q──────────────────┼─► Mux ─► MultibodyPositionToGeometryPose ─► SceneGraph
    GazeController ──head─────┘                                   │
                                                  RgbdSensor (right eye) ─label─► Detector
    beliefs (oracle) ─► arms, GazeArbiter ─fixation─► GazeController

The plant is kinematic and stays outside the diagram; every system ticks on
the Scenario's event clock and acts only when something is due.
"""

import dataclasses as dc

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer
from pydrake.systems.sensors import ApplyCameraConfig
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.visualization import ApplyVisualizationConfig, VisualizationConfig

from gazedrake.control import option_execution as execution
from gazedrake.control.arm_option_controller import (ArmOptionController,
                                                     ArmSettings)
from gazedrake.control.gaze_controller import GazeController
from gazedrake.control.policies import ScriptedPolicy, SideAssignment
from gazedrake.decision.arbiter import GazeArbiter
from gazedrake.decision.strategies import ArmTargetsStrategy
from gazedrake.perception.detector import Detector
from gazedrake.perception.oracle import OracleBeliefs
from gazedrake.replay import GazeMarker
from gazedrake.robot.arm_ik import ArmInverseKinematics
from gazedrake.scenario import Scenario
from gazedrake.trial_log import TrialLog
from gazedrake.world import task
from gazedrake.world.scene import SIDES, AddScene, Scene, side_xy, table_bounds
from gazedrake.world.world_system import World


@dc.dataclass
class GazeStation:
    """The built diagram and handles on its parts."""

    diagram: object
    scene: Scene
    log: TrialLog
    world: World
    arms: dict
    gaze: GazeController
    detector: Detector
    arbiter: GazeArbiter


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
        grasp_height=scenario.arms.grasp_height)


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
            table_height=scene.table_height, hover_height=arms.hover_height,
            grasp_height=arms.grasp_height,
            release_height=arms.release_height,
            rest_xy_right=tuple(scenario.workspace.rest_xy)))


def _table_centre(scenario: Scenario, scene: Scene) -> np.ndarray:
    return np.array([*scenario.table.centre_xy, scene.object_height()])


def _add_camera(builder, scenario: Scenario, scene: Scene):
    """The right-eye RgbdSensor. Its LCM interface is the null URL, so no
    image publisher is added and nothing leaves the diagram."""
    ApplyCameraConfig(config=scenario.camera, builder=builder,
                      plant=scene.plant, scene_graph=scene.scene_graph,
                      lcm=_NULL_LCM)
    return builder.GetSubsystemByName(f"rgbd_sensor_{scenario.camera.name}")


_NULL_LCM = DrakeLcm("memq://null")


def _add_pose_pipeline(builder, scene: Scene, arms, gaze, world):
    """Arm, head and object positions, in the plant's order, into the
    SceneGraph."""
    pool = len(scene.objects)
    mux = builder.AddNamedSystem("plant_positions",
                                 Multiplexer([7, 7, 6, 7 * pool]))
    to_pose = builder.AddNamedSystem(
        "positions_to_poses", MultibodyPositionToGeometryPose(scene.plant))
    for i, port in enumerate([arms["right"].GetOutputPort("q"),
                              arms["left"].GetOutputPort("q"),
                              gaze.GetOutputPort("head_positions"),
                              world.GetOutputPort("object_positions")]):
        builder.Connect(port, mux.get_input_port(i))
    builder.Connect(mux.get_output_port(), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(),
                    scene.scene_graph.get_source_pose_port(
                        scene.plant.get_source_id()))


def _add_arms(builder, scenario, scene, world, log):
    sides = SideAssignment(
        table_centre_y=scenario.table.centre_xy[1],
        container_ids={s: scene.containers[s].entity_id for s in SIDES})
    settings = _arm_settings(scenario, scene)
    arms = {}
    for side in SIDES:
        arm = builder.AddNamedSystem(f"{side}_arm", ArmOptionController(
            side=side, settings=settings,
            ik_solver=ArmInverseKinematics(plant=scene.plant, side=side),
            policy=ScriptedPolicy(sides=sides),
            event_period=scenario.event_period, log=log))
        builder.Connect(world.GetOutputPort("state"),
                        arm.GetInputPort("world_state"))
        builder.Connect(arm.GetOutputPort("grip"),
                        world.GetInputPort(f"{side}_grip"))
        builder.Connect(arm.GetOutputPort("palm_position"),
                        world.GetInputPort(f"{side}_palm_position"))
        arms[side] = arm
    return arms


def MakeGazeStation(scenario: Scenario, *, meshcat=None) -> GazeStation:
    """Builds the diagram of one trial. With ``meshcat``, the scene, the
    fixation marker and the gaze ray are drawn there."""
    builder = DiagramBuilder()
    log = TrialLog()
    scene = AddScene(builder, scenario)
    world = builder.AddNamedSystem("world", World(
        rules=_task_rules(scenario, scene), pool_size=len(scene.objects),
        initial_objects=scenario.task.initial_objects,
        event_period=scenario.event_period, log=log))
    arms = _add_arms(builder, scenario, scene, world, log)
    gaze = builder.AddNamedSystem("gaze_controller", GazeController(
        eyes_time=scenario.gaze.eyes_time, neck_time=scenario.gaze.neck_time,
        min_fixation_time=scenario.gaze.min_fixation_time,
        event_period=scenario.event_period, log=log))
    _add_pose_pipeline(builder, scene, arms, gaze, world)
    camera = _add_camera(builder, scenario, scene)
    detector = builder.AddNamedSystem("detector", Detector(
        label_to_entity=scene.label_to_entity,
        event_period=scenario.event_period, log=log))
    builder.Connect(camera.GetOutputPort("label_image"),
                    detector.GetInputPort("label_image"))
    builder.Connect(gaze.GetOutputPort("gaze_state"),
                    detector.GetInputPort("gaze_state"))
    builder.Connect(gaze.GetOutputPort("head_positions"),
                    detector.GetInputPort("head_positions"))
    beliefs = builder.AddNamedSystem("oracle_beliefs",
                                     OracleBeliefs(scene=scene))
    builder.Connect(world.GetOutputPort("state"),
                    beliefs.GetInputPort("world_state"))
    arbiter = builder.AddNamedSystem("gaze_arbiter", GazeArbiter(
        strategy=ArmTargetsStrategy(search_points={
            side: [*side_xy(scenario.workspace.rest_xy, side),
                   scene.object_height()] for side in SIDES}),
        decision_time_mode=scenario.arbiter.decision_time,
        fixed_decision_time=scenario.arbiter.fixed_decision_time,
        event_period=scenario.event_period, log=log))
    for side, arm in arms.items():
        builder.Connect(beliefs.GetOutputPort("beliefs"),
                        arm.GetInputPort("beliefs"))
        builder.Connect(arm.GetOutputPort("status"),
                        arbiter.GetInputPort(f"{side}_arm_status"))
    builder.Connect(beliefs.GetOutputPort("beliefs"),
                    arbiter.GetInputPort("beliefs"))
    builder.Connect(gaze.GetOutputPort("gaze_state"),
                    arbiter.GetInputPort("gaze_state"))
    builder.Connect(detector.GetOutputPort("detections"),
                    arbiter.GetInputPort("detections"))
    builder.Connect(arbiter.GetOutputPort("fixation_command"),
                    gaze.GetInputPort("fixation_command"))
    if meshcat is not None:
        _add_visualization(builder, scenario, scene, gaze, meshcat)
    diagram = builder.Build()
    diagram.set_name("gaze_station")
    return GazeStation(diagram, scene, log, world, arms, gaze, detector,
                       arbiter)


def _add_visualization(builder, scenario, scene, gaze, meshcat):
    period = 1.0 / scenario.replay.frames_per_second
    meshcat.SetCameraPose(camera_in_world=[-0.45, -0.75, 0.75],
                          target_in_world=[0.25, 0.0, 0.05])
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
