"""The station: what a real robot would be, as one Diagram with named ports.

    fixation_command ─► GazeController ──head─────┐
    {side}_arm.option_command ─► ArmOptionController x2 ──q──┼─► Mux ─► MultibodyPositionToGeometryPose ─► SceneGraph
    World ──object_positions──────────────────────┘                        │
                                         RgbdSensor (right eye) ─label─► Detector ─► detections

As manipulation's ``MakeHardwareStation`` builds the hardware and leaves
its controllers outside: the world (ground truth, the magnet grasp, the
spawns), the humanoid's kinematic plant, the camera, the detector, and the
controllers that execute the commands: each arm's options and the gaze's
fixations. What decides (the ``agent``, or anything else) is connected to
its exported ports only:

- inputs: ``fixation_command`` (``messages.FixationCommand``) and
  ``{side}_arm.option_command`` (``messages.OptionCommand``);
- what the robot senses: ``detections`` (the detector's ``DetectionSet``
  of each fixation), ``gaze_state`` and ``head_positions`` (the head's six
  joint angles), and per arm ``{side}_arm.q``, ``.palm_position``,
  ``.grip``, ``.status`` and ``.controller_state`` (the option under way);
- ground truth, for logs and oracles only, each name starting with
  ``GROUND_TRUTH``: ``ground_truth.world_state`` (the World's
  ``WorldState``), ``ground_truth.object_positions`` and one
  ``ground_truth.log_records.<system>`` per system that logs (their
  records are made with the truth at hand).
"""

import dataclasses as dc

from pydrake.lcm import DrakeLcmParams
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.primitives import Multiplexer
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.visualization import ApplyVisualizationConfig, VisualizationConfig

from gazedrake.control.arm_option_controller import ArmOptionController
from gazedrake.control.gaze_controller import GazeController
from gazedrake.log_records import LOG_RECORDS, ExportLogRecords
from gazedrake.perception.detection.fixation_reader import DiagramSite, FixationReader
from gazedrake.perception.detection.registry import detector_kind
from gazedrake.replay import SetSeatedOppositeView
from gazedrake.robot.arm_ik import ArmInverseKinematics
from gazedrake.scenario import Scenario
from gazedrake.task_model import SIDES
from gazedrake.world import task
from gazedrake.world.scene import AddScene, MakeHumanoidPlant, Scene, table_bounds
from gazedrake.world.world_system import World

GROUND_TRUTH = "ground_truth."
"""How the name of every station output that carries the truth begins."""

ARM_SENSES = ("q", "palm_position", "grip", "status", "controller_state")
"""The outputs of each arm the station exports, as ``{side}_arm.<name>``."""


@dc.dataclass
class Station:
    """The built station and handles on its parts (for the trial's
    summary and the tests; a controller needs only the ports)."""

    diagram: object
    scene: Scene
    world: World
    arms: dict
    gaze: GazeController
    detector: FixationReader


def task_rules(scenario: Scenario, scene: Scene) -> task.TaskRules:
    """The World's rules of the task ``scenario`` sets in ``scene``."""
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


def _add_arms(builder, scenario: Scenario, scene: Scene, world) -> dict:
    robot = MakeHumanoidPlant()
    arms = {}
    for side in SIDES:
        arm = builder.AddNamedSystem(f"{side}_arm", ArmOptionController(
            side=side, scenario=scenario, scene=scene,
            ik_solver=ArmInverseKinematics(plant=robot, side=side)))
        builder.Connect(world.GetOutputPort("state"),
                        arm.GetInputPort("world_state"))
        builder.Connect(arm.GetOutputPort("grip"),
                        world.GetInputPort(f"{side}_grip"))
        builder.Connect(arm.GetOutputPort("palm_position"),
                        world.GetInputPort(f"{side}_palm_position"))
        arms[side] = arm
    return arms


def _add_detector(builder, scenario, scene, world, arms, gaze):
    """The detector the Scenario names (``perception.detection.registry``), reading
    the gaze it serves."""
    kind = detector_kind(scenario.perception.detector)
    detector = kind.add_to_diagram(DiagramSite(builder, scenario, scene, world, arms))
    builder.Connect(gaze.GetOutputPort("gaze_state"),
                    detector.GetInputPort("gaze_state"))
    builder.Connect(gaze.GetOutputPort("head_positions"),
                    detector.GetInputPort("head_positions"))
    return detector


def _export_ports(builder, world, arms, gaze, detector):
    builder.ExportInput(gaze.GetInputPort("fixation_command"),
                        "fixation_command")
    for side, arm in arms.items():
        builder.ExportInput(arm.GetInputPort("option_command"),
                            f"{side}_arm.option_command")
    builder.ExportOutput(detector.GetOutputPort("detections"), "detections")
    for name in ("gaze_state", "head_positions"):
        builder.ExportOutput(gaze.GetOutputPort(name), name)
    for side, arm in arms.items():
        for name in ARM_SENSES:
            builder.ExportOutput(arm.GetOutputPort(name), f"{side}_arm.{name}")
    builder.ExportOutput(world.GetOutputPort("state"),
                         GROUND_TRUTH + "world_state")
    builder.ExportOutput(world.GetOutputPort("object_positions"),
                         GROUND_TRUTH + "object_positions")
    ExportLogRecords(builder, GROUND_TRUTH + LOG_RECORDS)


def _add_visualization(builder, scenario, scene, meshcat):
    """The scene drawn in ``meshcat`` at the replay's frame rate. The LCM
    bus is the null one, so that ``ApplyVisualizationConfig`` adds no LCM
    ``DrakeVisualizer`` (nothing listens to it)."""
    SetSeatedOppositeView(meshcat, scenario.table.centre_xy, scene.table_height)
    meshcat.SetProperty("/Axes", "visible", False)
    ApplyVisualizationConfig(
        VisualizationConfig(
            publish_period=1.0 / scenario.replay.frames_per_second,
            publish_contacts=False, publish_inertia=False,
            publish_proximity=False, enable_alpha_sliders=False),
        builder=builder, plant=scene.plant, scene_graph=scene.scene_graph,
        meshcat=meshcat, lcm_buses=ApplyLcmBusConfig(
            {"default": DrakeLcmParams(lcm_url="memq://null")}, builder))


def MakeStation(scenario: Scenario, *, meshcat=None) -> Station:
    """Builds the station of ``scenario`` (see the module's docstring for
    its ports). With ``meshcat``, the scene is drawn there."""
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario)
    world = builder.AddNamedSystem("world", World(
        rules=task_rules(scenario, scene), pool_size=len(scene.objects),
        initial_objects=scenario.task.initial_objects))
    arms = _add_arms(builder, scenario, scene, world)
    gaze = builder.AddNamedSystem("gaze_controller",
                                  GazeController(config=scenario.gaze))
    _add_pose_pipeline(builder, scene, arms, gaze, world)
    detector = _add_detector(builder, scenario, scene, world, arms, gaze)
    if meshcat is not None:
        _add_visualization(builder, scenario, scene, meshcat)
    _export_ports(builder, world, arms, gaze, detector)
    diagram = builder.Build()
    diagram.set_name("station")
    return Station(diagram, scene, world, arms, gaze, detector)
