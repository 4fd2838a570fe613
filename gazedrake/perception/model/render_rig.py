"""A rendering rig for off-line perception data: pose the scene, read the eye.

The trial diagram renders only when its camera port is evaluated, driven by
the whole closed loop of world, arms and gaze. Learning the observation
model needs thousands of images of chosen head postures and object layouts
and none of that machinery, so the rig builds the smallest diagram that
renders the same scene from the same camera: the scene (``AddScene``), the
pose pipeline ``MultibodyPositionToGeometryPose -> SceneGraph`` with its
position input fixed on the rig's context, and the right-eye ``RgbdSensor``
made from the Scenario's ``CameraConfig``. Setting positions and evaluating
an image port is all a render costs: no simulator, no stepping.
"""

import numpy as np
from pydrake.lcm import DrakeLcmParams
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.systems.sensors import ApplyCameraConfig

from gazedrake.world.scene import PARKED_POSITION, AddScene

_HEAD = slice(14, 20)
"""The head's six angles in the plant's positions (right arm 7, left arm 7,
head 6, then 7 per object: ``AddScene``'s order)."""


_ARMS = {"right": slice(0, 7), "left": slice(7, 14)}
"""Each arm's seven angles in the plant's positions."""


class RenderRig:
    """Renders the right eye's images for given head angles and object
    positions.

    Object positions fill the pool's slots in order; unused slots are parked
    out of view. The containers and the table stay where the Scenario welds
    them.
    """

    def __init__(self, scenario):
        self.scenario = scenario
        builder = DiagramBuilder()
        self.scene = AddScene(builder, scenario)
        plant = self.scene.plant
        to_pose = builder.AddNamedSystem(
            "positions_to_poses", MultibodyPositionToGeometryPose(plant))
        builder.Connect(to_pose.get_output_port(),
                        self.scene.scene_graph.get_source_pose_port(
                            plant.get_source_id()))
        builder.ExportInput(to_pose.get_input_port(), "plant_positions")
        self.camera = _add_camera(builder, scenario, self.scene)
        builder.ExportOutput(self.camera.GetOutputPort("label_image"),
                             "label_image")
        self.diagram = builder.Build()
        self.diagram.set_name("render_rig")
        self.context = self.diagram.CreateDefaultContext()
        self.image_size = (scenario.camera.width, scenario.camera.height)
        # Arms at zero hang beside the body, out of the eye's view.
        self._q = np.zeros(plant.num_positions())
        self.set_objects(np.zeros((0, 3)))

    @property
    def pool_size(self) -> int:
        return len(self.scene.objects)

    def set_head(self, q_head) -> None:
        """The six head angles the image is rendered with (the true ones)."""
        self._q[_HEAD] = q_head
        self._apply()

    def set_arm(self, side, q_arm) -> None:
        """The seven angles of the ``side`` arm the image is rendered with."""
        self._q[_ARMS[side]] = q_arm
        self._apply()

    def set_objects(self, positions) -> list[int]:
        """Places objects at ``positions`` (K, 3), K <= pool size, in pool
        order, and parks the rest; returns the entity ids placed."""
        positions = np.atleast_2d(np.asarray(positions, float))
        if len(positions) > self.pool_size:
            raise ValueError(f"{len(positions)} objects, pool holds "
                             f"{self.pool_size}")
        xyz = np.tile(PARKED_POSITION, (self.pool_size, 1))
        xyz[:len(positions)] = positions
        q = np.zeros((self.pool_size, 7))
        q[:, 0] = 1.0
        q[:, 4:] = xyz
        start = self.scene.object_position_start
        self._q[start:] = q.ravel()
        self._apply()
        return [e.entity_id for e in self.scene.objects[:len(positions)]]

    def label_image(self) -> np.ndarray:
        """The (H, W) label image for the current posture (renders)."""
        port = self.diagram.GetOutputPort("label_image")
        return port.Eval(self.context).data[:, :, 0]

    def _apply(self):
        self.diagram.GetInputPort("plant_positions").FixValue(self.context,
                                                               self._q)


def _add_camera(builder, scenario, scene):
    """The Scenario's camera on the right eye, as the trial diagram adds
    it; no LCM traffic leaves the rig."""
    lcm_buses = ApplyLcmBusConfig(
        {scenario.camera.lcm_bus: DrakeLcmParams(lcm_url="memq://null")},
        builder)
    ApplyCameraConfig(config=scenario.camera, builder=builder,
                      lcm_buses=lcm_buses, plant=scene.plant,
                      scene_graph=scene.scene_graph)
    return builder.GetSubsystemByName(f"rgbd_sensor_{scenario.camera.name}")
