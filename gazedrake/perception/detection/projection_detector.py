"""The projection detector, the paper's own detection: once the gaze has
settled, the true entities are projected into the camera
(``projection.project_entities``), with the border and arm cuts the
rendered image would show computed, and nothing rendered (much faster)."""

import numpy as np

from gazedrake.perception.detection import projection
from gazedrake.perception.detection.fixation_reader import DetectorKind, DiagramSite, FixationReader
from gazedrake.perception.detection.projection import ArmOccluder
from gazedrake.perception.estimation.triangulation import intrinsics_from_camera_config
from gazedrake.robot import gaze_geometry
from gazedrake.robot.humanoid_model import LINK_RADIUS, PALM_SIZE
from gazedrake.task_model import SIDES
from gazedrake.world.scene import PARKED_POSITION
from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS


class ProjectionDetector(FixationReader):
    """The paper's detection without rendering: once the gaze has settled
    on a new fixation, projects the true entities into the camera at the
    true head angles (``projection.project_entities``: blobs cut by the
    border, pixels hidden by an arm removed).

    .. pydrake_system::

        name: ProjectionDetector
        input_ports:
        - object_positions
        - gaze_state
        - head_positions
        - right_arm_q
        - left_arm_q
        output_ports:
        - detections
        - log_records
        - next_update_time

    ``object_positions`` is the World's (quaternion, xyz per pool slot;
    slots at ``parked_position`` are out of the scene). ``log_records`` and
    ``next_update_time`` as the ``RenderedDetector``'s.
    """

    def __init__(self, *, camera, object_ids, object_radius, containers,
                 occluders, parked_position):
        """``camera``: (Intrinsics, width, height); ``containers``:
        (entity id, box centre, box size); ``occluders``: one
        ``projection.ArmOccluder`` per side, right then left."""
        super().__init__()
        self._camera = camera
        self._object_ids = np.asarray(object_ids, int)
        self._radius = object_radius
        self._containers = tuple(containers)
        self._occluders = tuple(occluders)
        self._parked = np.asarray(parked_position, float)
        pool = len(self._object_ids)
        self._objects = self.DeclareVectorInputPort("object_positions",
                                                    7 * pool)
        self._DeclareFixationReading()
        self._arms = [self.DeclareVectorInputPort(f"{side}_arm_q", 7)
                      for side in SIDES]
        self._DeclareOutputs()

    def _detect(self, context, head) -> tuple:
        positions = self._objects.Eval(context).reshape(-1, 7)[:, 4:]
        in_scene = np.any(positions != self._parked, axis=1)
        intrinsics, width, height = self._camera
        return projection.project_entities(
            camera_pose_world=gaze_geometry.eye_pose_world(head),
            intrinsics=intrinsics, width=width, height=height,
            spheres=[(i, p, self._radius) for i, p in
                     zip(self._object_ids[in_scene], positions[in_scene])],
            boxes=self._containers,
            occluders=[(arm, port.Eval(context)) for arm, port in
                       zip(self._occluders, self._arms)])


def _add_to_diagram(site: DiagramSite) -> ProjectionDetector:
    """The true entities projected, no camera: the World's objects, the
    containers where the scene welds them, the arms as occluders."""
    camera, scene = site.scenario.camera, site.scene
    size = np.array(CONTAINER_SIZE)
    detector = site.builder.AddNamedSystem("detector", ProjectionDetector(
        camera=(intrinsics_from_camera_config(camera), camera.width,
                camera.height),
        object_ids=[e.entity_id for e in scene.objects],
        object_radius=OBJECT_RADIUS,
        containers=[(e.entity_id, scene.container_positions[e.side]
                     + [0.0, 0.0, size[2] / 2], size)
                    for e in scene.containers.values()],
        occluders=[ArmOccluder(side, LINK_RADIUS["arm"], PALM_SIZE,
                               (-PALM_SIZE[0] / 4, 0.0, 0.0))
                   for side in SIDES],
        parked_position=PARKED_POSITION))
    site.builder.Connect(site.world.GetOutputPort("object_positions"),
                         detector.GetInputPort("object_positions"))
    for side, arm in site.arms.items():
        site.builder.Connect(arm.GetOutputPort("q"),
                             detector.GetInputPort(f"{side}_arm_q"))
    return detector


def _read_sweep_image(rig, q_head, object_ids, object_centres, intrinsics) -> tuple:
    """The placed objects projected at the head angles (the rig only
    provides the scene and never renders)."""
    return projection.project_entities(
        camera_pose_world=gaze_geometry.eye_pose_world(q_head),
        intrinsics=intrinsics, width=rig.image_size[0],
        height=rig.image_size[1],
        spheres=[(i, p, OBJECT_RADIUS) for i, p in zip(object_ids, object_centres)])


DETECTOR = DetectorKind(
    name="projection",
    description="the paper's: the true entities projected, the border and arm cuts computed, no rendering",
    model_field="projection_model_file",
    add_to_diagram=_add_to_diagram,
    read_sweep_image=_read_sweep_image)
