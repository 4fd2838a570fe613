"""What the Meshcat replay shows beyond the scene: where the robot looks
and what it believes, and the view it opens on.

``SetSeatedOppositeView`` points Meshcat's camera at the robot and the
table from where a person seated across the table would look, with a
field of view that the two fill (``seated_opposite_view``).

``GazeMarker`` draws the current fixation point (a yellow ball) and the
right eye's line of sight (a thin ray from the eye to the fixation point).
``BeliefMarker`` draws each remembered entity's particle cloud as its
2-sigma ellipse on the table (green for objects, blue for containers),
hidden until the entity's first sighting and while it is held. Meshcat
records transforms and properties, not new objects, so every marker is
created once up front and then only moved, scaled or hidden.

``CompactReplayHtml`` shrinks the static replay Meshcat writes (the
visualizer records every body's pose at every frame, parked pool objects
included): it drops the keyframes that repeat both neighbours (lossless,
whatever the interpolation) and stores numbers as 32-bit floats (far below
a millimetre and a thousandth of a degree).
"""

import base64
import re

import msgpack
import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from gazedrake.messages import GazeState
from gazedrake.perception.memory.beliefs import BeliefSet
from gazedrake.robot import gaze_geometry
from gazedrake.world.scene_models import TABLE_SIZE

FIXATION_PATH = "/gaze/fixation"
RAY_PATH = "/gaze/ray"

SEAT_BEYOND_TABLE = 0.56
"""How far (m) beyond the table's far edge the viewer's eyes are: a person
seated at the table, opposite the robot."""
EYES_ABOVE_TABLE = 0.40
"""How high (m) above the table top a seated person's eyes are."""
AIM_TOWARDS_ROBOT = 0.10
AIM_ABOVE_TABLE = 0.13
"""The viewer looks at the middle of the robot and the table: this far (m)
from the table's centre towards the robot (whose root is the world's
origin, the table in front of it along x) and this high above the table
top, halfway between the robot's hanging palms and its head."""
VIEW_FIELD_OF_VIEW_DEG = 50.0
"""The replay camera's vertical field of view: from the seat, the robot
and the whole table fit a window of aspect 4:3 or wider and fill most of
its height (Meshcat's default of 75 degrees would leave them a third of
it)."""


def seated_opposite_view(table_centre_xy, table_height: float) -> tuple[np.ndarray, np.ndarray]:
    """(camera, target) in the world frame: the eyes of a person seated
    across the table from the robot, on the table's centre line, and the
    point they look at."""
    x, y = table_centre_xy
    far_edge = x + TABLE_SIZE[0] / 2
    camera = np.array([far_edge + SEAT_BEYOND_TABLE, y, table_height + EYES_ABOVE_TABLE])
    target = np.array([x - AIM_TOWARDS_ROBOT, y, table_height + AIM_ABOVE_TABLE])
    return camera, target


def SetSeatedOppositeView(meshcat: Meshcat, table_centre_xy, table_height: float) -> None:
    """Opens Meshcat (the live view and the recorded replay) on
    ``seated_opposite_view`` with VIEW_FIELD_OF_VIEW_DEG. The camera comes
    first: setting it replaces the one the pose and target apply to."""
    camera, target = seated_opposite_view(table_centre_xy, table_height)
    meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=VIEW_FIELD_OF_VIEW_DEG))
    meshcat.SetCameraPose(camera_in_world=camera, target_in_world=target)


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


BELIEF_PATH = "/beliefs"
BELIEF_COLORS = {"object": Rgba(0.1, 0.8, 0.2, 0.45),
                 "container": Rgba(0.2, 0.5, 1.0, 0.45)}


def ellipse_pose(mean, covariance, height):
    """Pose and per-axis scale of a unit disc that draws the 2-sigma
    ellipse of a 2-D Gaussian at ``height``."""
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    radii = 2.0 * np.sqrt(np.maximum(eigenvalues, (0.5e-3) ** 2))
    angle = np.arctan2(eigenvectors[1, 0], eigenvectors[0, 0])
    pose = RigidTransform(RotationMatrix.MakeZRotation(angle),
                          [mean[0], mean[1], height])
    return pose, [radii[0], radii[1], 1.0]


class BeliefMarker(LeafSystem):
    """Publishes every entity's belief ellipse to Meshcat.

    .. pydrake_system::

        name: BeliefMarker
        input_ports:
        - beliefs
    """

    def __init__(self, *, meshcat, entities, table_height, publish_period):
        super().__init__()
        self._meshcat = meshcat
        self._height = table_height + 0.003
        self._paths = {e.entity_id: f"{BELIEF_PATH}/{e.entity_id}"
                       for e in entities}
        for entity in entities:
            path = self._paths[entity.entity_id]
            meshcat.SetObject(path, Cylinder(1.0, 0.002),
                              BELIEF_COLORS[entity.kind])
            meshcat.SetProperty(path, "visible", False)
        self._shown = {}
        """Entity id -> the belief version last drawn (None: hidden), so
        that only changes enter the recording. Absent before the first
        publish, which records every unseen entity as hidden at its time
        (the replay would otherwise show a later first sighting from the
        start)."""
        self._beliefs = self.DeclareAbstractInputPort("beliefs",
                                                      Value(BeliefSet()))
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._Publish)

    def _Publish(self, context):
        time = context.get_time()
        beliefs = self._beliefs.Eval(context)
        drawn = {b.entity_id: b for b in beliefs.entities if not b.held}
        for entity_id, path in self._paths.items():
            belief = drawn.get(entity_id)
            key = None if belief is None else (beliefs.version, entity_id)
            if entity_id in self._shown and self._shown[entity_id] == key:
                continue
            self._shown[entity_id] = key
            self._meshcat.SetProperty(path, "visible", belief is not None,
                                      time)
            if belief is not None:
                pose, scale = ellipse_pose(belief.mean, belief.covariance,
                                           self._height)
                self._meshcat.SetTransform(path, pose, time)
                self._meshcat.SetProperty(path, "scale", scale, time)


_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)')


def _drop_repeated(keys: list) -> list:
    """Keyframes without those equal to both neighbours (the first and
    last of every constant run stay, so every interpolation is kept)."""
    kept = [key for i, key in enumerate(keys)
            if i in (0, len(keys) - 1)
            or not keys[i - 1]["value"] == key["value"] == keys[i + 1]["value"]]
    return kept


def _compact_command(encoded: str) -> str:
    command = msgpack.unpackb(base64.b64decode(encoded), raw=False,
                              strict_map_key=False)
    if not isinstance(command, dict) or command.get("type") != \
            "set_animation":
        return encoded
    for animation in command["animations"]:
        for track in animation["clip"]["tracks"]:
            track["keys"] = _drop_repeated(track["keys"])
    return base64.b64encode(msgpack.packb(
        command, use_single_float=True)).decode("ascii")


def CompactReplayHtml(html: str) -> str:
    """Meshcat's static HTML with its animation made smaller (see the
    module docstring); every other command is left as it is."""
    return _COMMAND.sub(
        lambda m: 'fetch("data:application/octet-binary;base64,'
        f'{_compact_command(m.group(1))}")', html)
