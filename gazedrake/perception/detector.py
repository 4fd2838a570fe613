"""Detectors: what one fixation sees, once the gaze has settled.

``Detector`` reads the right camera's rendered label image;
``ProjectionDetector`` projects the true entities (the paper's own
detection, no rendering). Both give a ``DetectionSet``.
"""

import dataclasses as dc

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageLabel16I

from gazedrake.event_clock import DeclareEventUpdate
from gazedrake.immutable import Immutable, frozen_array
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import GazeState
from gazedrake.perception import projection
from gazedrake.perception.detection import detect_entities
from gazedrake.robot import gaze_geometry
from gazedrake.task_model import SIDES


@dc.dataclass(frozen=True)
class DetectionSet(Immutable):
    """What one fixation saw."""

    fixation_id: int = 0
    time: float = -1.0
    point: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([1.0, 0.0, 0.0]))
    head_positions: np.ndarray = dc.field(
        default_factory=lambda: frozen_array(np.zeros(6)))
    """The head's true joint angles when the image was taken."""

    detections: tuple = ()
    images_read: int = 0
    """Fixations whose image the detector has read, this one included."""


class _FixationReader(LeafSystem):
    """What both detectors share: once the gaze has settled on a fixation
    not yet read, ``_detect`` says what it sees; the result becomes the
    ``detections`` state and a ``fixation`` log record. A subclass
    declares its own inputs, then calls ``_DeclareFixationReading``.

    The ``fixation`` record names the entities seen, their pixel counts
    and their true blob centroids (u, v in pixels, to 0.01 px: what the
    image held, before any noise the triangulator adds), so that an
    analysis can tell which entity the fixation foveated
    (``experiment.hand_eye``)."""

    def _DeclareFixationReading(self):
        self._gaze = self.DeclareAbstractInputPort("gaze_state",
                                                   Value(GazeState()))
        self._head = self.DeclareVectorInputPort("head_positions", 6)

    def _DeclareOutputs(self):
        self._index = self.DeclareAbstractState(Value(DetectionSet()))
        self.DeclareStateOutputPort("detections", self._index)
        self._log_index = DeclareLogRecords(self)
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=self._CalcNextUpdateTime,
            prerequisites={self.abstract_state_ticket(self._index), self._gaze.ticket()})

    def _detect(self, context, head) -> tuple:
        """The detections of the image taken now with the head at
        ``head``."""
        raise NotImplementedError

    def _CalcNextUpdateTime(self, context, output):
        gaze = self._gaze.Eval(context)
        last = context.get_abstract_state(self._index).get_value()
        output.SetAtIndex(0, np.inf if gaze.fixation_id == last.fixation_id
                          else gaze.settle_time)

    def _Update(self, context, state):
        gaze = self._gaze.Eval(context)
        last = context.get_abstract_state(self._index).get_value()
        time = context.get_time()
        if gaze.fixation_id == last.fixation_id or not gaze.settled(time):
            return
        head = self._head.Eval(context)
        detections = self._detect(context, head)
        log = UpdateRecords()
        log.record(time, "fixation", fixation=gaze.fixation_id,
                   point=gaze.point, seen=[d.entity_id for d in detections],
                   pixels=[d.pixel_count for d in detections],
                   centroids=[[round(float(c), 2) for c in d.centroid]
                              for d in detections])
        log.publish(context, state, self._log_index)
        state.get_mutable_abstract_state(self._index).set_value(DetectionSet(
            gaze.fixation_id, time, gaze.point, frozen_array(head),
            detections, last.images_read + 1))


class Detector(_FixationReader):
    """Once the gaze has settled on a new fixation, renders the label image
    (the only time the camera renders) and records the entities in view.

    .. pydrake_system::

        name: Detector
        input_ports:
        - label_image
        - gaze_state
        - head_positions
        output_ports:
        - detections
        - log_records
        - next_update_time

    ``log_records``: the latest ``fixation`` read
    (``gazedrake.log_records``). ``next_update_time``: when the gaze on a
    fixation not yet read settles.
    """

    def __init__(self, *, label_to_entity):
        super().__init__()
        self._labels = dict(label_to_entity)
        self._image = self.DeclareAbstractInputPort(
            "label_image", Value(ImageLabel16I()))
        self._DeclareFixationReading()
        self._DeclareOutputs()

    def _detect(self, context, head) -> tuple:
        labels = self._image.Eval(context).data[:, :, 0]
        return detect_entities(labels, self._labels)


class ProjectionDetector(_FixationReader):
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
    ``next_update_time`` as the ``Detector``'s.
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
