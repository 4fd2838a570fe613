"""What the Meshcat replay shows beyond the scene: where the robot looks.

``GazeMarker`` draws the current fixation point (a yellow ball) and the
right eye's line of sight (a thin ray from the eye to the fixation point),
and animates both in the recording. Meshcat records transforms and
properties, not new objects, so both are created once up front and then
only moved.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import Cylinder, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from gazedrake.control.gaze_controller import GazeState
from gazedrake.robot import gaze_geometry

FIXATION_PATH = "/gaze/fixation"
RAY_PATH = "/gaze/ray"


def _ray_pose(start, end) -> RigidTransform:
    """A unit-length z cylinder's pose that, scaled by the length in z,
    spans from ``start`` to ``end``."""
    axis = end - start
    length = np.linalg.norm(axis)
    z = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
    rotation = RotationMatrix.MakeFromOneVector(z, 2)
    return RigidTransform(rotation, (start + end) / 2)


class GazeMarker(LeafSystem):
    """Publishes the fixation marker and the gaze ray to Meshcat.

    .. pydrake_system::

        name: GazeMarker
        input_ports:
        - gaze_state
        - head_positions
    """

    def __init__(self, *, meshcat, publish_period):
        super().__init__()
        self._meshcat = meshcat
        self._gaze = self.DeclareAbstractInputPort("gaze_state",
                                                   Value(GazeState()))
        self._head = self.DeclareVectorInputPort("head_positions", 6)
        meshcat.SetObject(FIXATION_PATH, Sphere(0.012), Rgba(1, 0.85, 0, 1))
        meshcat.SetObject(RAY_PATH, Cylinder(0.002, 1.0),
                          Rgba(1, 0.85, 0, 0.6))
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._Publish)

    def _Publish(self, context):
        time = context.get_time()
        gaze = self._gaze.Eval(context)
        eye = gaze_geometry.eye_pose_world(self._head.Eval(context))
        start = eye[:3, 3]
        distance = np.linalg.norm(np.asarray(gaze.point) - start)
        end = start + eye[:3, 2] * distance
        self._meshcat.SetTransform(FIXATION_PATH,
                                   RigidTransform(np.asarray(gaze.point)),
                                   time)
        self._meshcat.SetTransform(RAY_PATH, _ray_pose(start, end), time)
        self._meshcat.SetProperty(RAY_PATH, "scale", [1.0, 1.0, distance],
                                  time)
