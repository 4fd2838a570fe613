"""The kinematic scene: humanoid, table, containers and a pool of objects.

The ``MultibodyPlant`` is never simulated and stays out of the diagram: it is
finalized, registered with the ``SceneGraph`` and read through
``MultibodyPositionToGeometryPose``, so time jumps from event to event with
no physics. Containers and the table are welded where the Scenario puts
them; objects are free bodies whose positions the World system sets (unused
pool slots are parked far behind the robot, out of every view).

Entities are what the robot can perceive and remember: the two containers
(ids 0 right, 1 left) and the objects (ids 2, 3, ...). Each has its own
body, so the label image, whose labels are the plant's body indices, names
the entity directly.
"""

import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.geometry import Role, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from gazedrake.repository import REPOSITORY_ROOT
from gazedrake.task_model import CONTAINER_ENTITY_IDS, OBJECT_ENTITY_START, SIDES, side_xy
from gazedrake.world.scene_models import OBJECT_RADIUS, TABLE_SIZE

MODELS_DIR = REPOSITORY_ROOT / "models"
PARKED_POSITION = np.array([-50.0, 0.0, -50.0])
"""Where unused object-pool slots wait: behind and below the robot."""


@dc.dataclass(frozen=True)
class Entity:
    """Something the robot perceives: a container or an object."""

    entity_id: int
    kind: str
    body_name: str
    side: str = ""
    """The side a container belongs to ("" for objects)."""


@dc.dataclass
class SceneLayout:
    """What the Scenario says of the scene without building it: its
    entities, where the containers are welded and the table's height.
    The agent is built from this; the station's ``Scene`` adds the plant."""

    containers: dict[str, Entity]
    objects: list[Entity]
    container_positions: dict[str, np.ndarray]
    """Centre of each container's base, world frame."""

    table_height: float

    @property
    def entities(self) -> list[Entity]:
        return [*self.containers.values(), *self.objects]

    def object_height(self) -> float:
        """Height of an object's centre resting on the table."""
        return self.table_height + OBJECT_RADIUS


def scene_layout(scenario) -> SceneLayout:
    """The layout of the scene ``scenario`` describes: the two containers
    on their sides and a pool of ``object_pool_size`` objects."""
    table = scenario.table
    containers = {side: Entity(CONTAINER_ENTITY_IDS[side], "container",
                               f"{side}_container", side) for side in SIDES}
    positions = {side: np.array([*side_xy(scenario.workspace.container_xy,
                                          side), table.top_height])
                 for side in SIDES}
    objects = [Entity(OBJECT_ENTITY_START + slot, "object", f"object_{slot}")
               for slot in range(object_pool_size(scenario.task))]
    return SceneLayout(containers=containers, objects=objects,
                       container_positions=positions,
                       table_height=table.top_height)


@dc.dataclass
class Scene(SceneLayout):
    """The finalized plant, its SceneGraph and the layout they hold."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    label_to_entity: dict[int, int]
    """Render label (plant body index) -> entity id."""

    object_position_start: int
    """Index of the first object's position in the plant's position vector;
    each object has 7 (quaternion, then xyz)."""


def object_pool_size(task) -> int:
    """Slots of the object pool: ``task.max_objects``, or more when the
    trial is long enough to have more objects in play at once. Placed
    objects' slots are reused (``world.task.free_slot``), so the objects in
    play are at most the initial ones plus one per spawn period (each
    placement's spawn takes a freed slot)."""
    in_play = (task.initial_objects + 1
               + int(task.seconds_per_trial // task.spawn_period))
    return max(task.max_objects, in_play)


def _add_model(parser, filename, name):
    text = (MODELS_DIR / filename).read_text()
    text = text.replace(f'<model name="{Path(filename).stem}">',
                        f'<model name="{name}">')
    return parser.AddModelsFromString(text, "sdf")[0]


def _weld(plant, frame, xyz, rotation=None):
    pose = RigidTransform(rotation or RotationMatrix(), np.asarray(xyz))
    plant.WeldFrames(plant.world_frame(), frame, pose)


def _humanoid(plant, parser):
    parser.AddModels(str(MODELS_DIR / "humanoid.urdf"))
    _weld(plant, plant.GetFrameByName("root_link"), np.zeros(3),
          RotationMatrix.MakeZRotation(np.pi))


def MakeHumanoidPlant() -> MultibodyPlant:
    """The humanoid alone, finalized: the robot's own kinematic model, for
    its IK (the scene's plant also carries the object pool, which would
    make every IK problem hundreds of variables larger)."""
    plant = MultibodyPlant(time_step=0.0)
    _humanoid(plant, Parser(plant))
    plant.Finalize()
    return plant


def AddScene(builder, scenario) -> Scene:
    """Adds the SceneGraph (the plant stays outside the diagram) and builds
    the scene the Scenario describes."""
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(time_step=0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant)
    _humanoid(plant, parser)
    table = scenario.table
    layout = scene_layout(scenario)
    table_model = _add_model(parser, "table.sdf", "table")
    _weld(plant, plant.GetFrameByName("table_top", table_model),
          [*table.centre_xy, table.top_height])
    for side, container in layout.containers.items():
        model = _add_model(parser, "container.sdf", container.body_name)
        _weld(plant, plant.GetFrameByName("container", model),
              layout.container_positions[side])
    for entity in layout.objects:
        _add_model(parser, "object.sdf", entity.body_name)
    plant.Finalize()
    _hide_head_from_camera(plant, scene_graph)
    return Scene(
        **{f.name: getattr(layout, f.name) for f in dc.fields(SceneLayout)},
        plant=plant, scene_graph=scene_graph,
        label_to_entity=_labels(plant, layout.entities),
        object_position_start=_object_position_start(plant, layout.objects))


def _body(plant, entity):
    model = plant.GetModelInstanceByName(entity.body_name)
    return plant.GetBodyByName(entity.kind, model)


def _labels(plant, entities) -> dict[int, int]:
    return {int(_body(plant, e).index()): e.entity_id for e in entities}


def _object_position_start(plant, objects) -> int:
    """Checks that the objects' free-body positions follow each other at the
    end of q, in pool order, and returns where they start."""
    starts = [_body(plant, e).floating_positions_start() for e in objects]
    first = plant.num_positions() - 7 * len(objects)
    if starts != list(range(first, plant.num_positions(), 7)):
        raise RuntimeError("object positions are not at the end of q")
    return first


def _hide_head_from_camera(plant, scene_graph):
    """The head shell surrounds the camera; it is drawn in Meshcat only."""
    inspector = scene_graph.model_inspector()
    head = plant.GetBodyByName("neck_yaw_link")
    for geometry in plant.GetVisualGeometriesForBody(head):
        if inspector.GetPerceptionProperties(geometry) is not None:
            scene_graph.RemoveRole(plant.get_source_id(), geometry,
                                   Role.kPerception)


def table_bounds(scenario) -> np.ndarray:
    """[[x_min, x_max], [y_min, y_max]] of the table top."""
    cx, cy = scenario.table.centre_xy
    return np.array([[cx - TABLE_SIZE[0] / 2, cx + TABLE_SIZE[0] / 2],
                     [cy - TABLE_SIZE[1] / 2, cy + TABLE_SIZE[1] / 2]])
