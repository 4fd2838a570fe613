"""What every detector shares: the ``DetectionSet`` of one fixation, the
``FixationReader`` system a detector subclasses, and the ``DetectorKind``
by which a detector declares itself to the registry (``detectors``).

A detector reads what one fixation sees, once the gaze has settled; each
lives in a module of its own named ``<name>_detector.py``
(``rendered_detector``, ``projection_detector``).
"""

import dataclasses as dc
from collections.abc import Callable

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.event_clock import DeclareEventUpdate
from gazedrake.immutable import Immutable, frozen_array
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import GazeState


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


class FixationReader(LeafSystem):
    """What every detector shares: once the gaze has settled on a fixation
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


@dc.dataclass(frozen=True)
class DiagramSite:
    """What a detector is built from in the trial's diagram: the
    ``DiagramBuilder``, the ``Scenario``, the ``Scene`` and the systems
    whose outputs it may read (the ``World``, the arms by side)."""

    builder: object
    scenario: object
    scene: object
    world: object
    arms: dict


@dc.dataclass(frozen=True)
class DetectorKind:
    """One detector, declared once: everything else (the Scenario's choices
    and checks, the diagram, observation learning, the studies, the
    scripts' ``--detector``, the benchmarks) reads it from the registry."""

    name: str
    """The value of ``perception.detector`` that picks it."""

    description: str
    """One line: what it reads and how."""

    model_field: str
    """The ``perception`` field of the Scenario that names the observation
    model file learnt with it (the model describes one detector's errors)."""

    add_to_diagram: Callable[[DiagramSite], FixationReader]
    """Adds the detector to ``site.builder``, named "detector", connects the
    inputs of its own and returns it; the diagram connects ``gaze_state``
    and ``head_positions``."""

    read_sweep_image: Callable[..., tuple]
    """The detections of one image of the observation-learning sweep, as
    ``read_sweep_image(rig, q_head, object_ids, object_centres,
    intrinsics)``: the ``RenderRig`` posed at head angles ``q_head`` with
    the objects ``object_ids`` placed at ``object_centres`` (K, 3), seen
    through the camera's ``intrinsics``."""
