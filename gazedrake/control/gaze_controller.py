"""GazeController: moves the neck and eyes to a fixation point.

Like iKinGazeCtrl, each shift is a min-jerk move of every head joint from
where it is to the posture that fixates the point, the eyes over
``eyes_time`` and the neck over ``neck_time``. The gaze is settled, and the
camera image worth reading, when both have finished. Points the joints
cannot fixate give the nearest posture within the limits.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, LeafSystem

from gazedrake.event_clock import DeclareEventUpdate, NeverDue
from gazedrake.immutable import frozen_array
from gazedrake.log_records import DeclareLogRecords, UpdateRecords
from gazedrake.messages import FixationCommand, GazeState
from gazedrake.robot import gaze_geometry
from gazedrake.robot.min_jerk import min_jerk


class GazeController(LeafSystem):
    """Fixation commands in, head joint angles out.

    .. pydrake_system::

        name: GazeController
        input_ports:
        - fixation_command
        output_ports:
        - head_positions
        - gaze_state
        - log_records
        - next_update_time

    ``head_positions``: neck pitch, roll, yaw, eyes tilt, right and left eye
    pan. ``gaze_state``: the ``GazeState`` (fixation id, point, settle
    time). ``log_records``: the latest shift's ``fixation_start``
    (``gazedrake.log_records``). ``next_update_time`` is always infinite: a shift starts only on a
    new command.
    """

    def __init__(self, *, config):
        """``config`` is the Scenario's ``GazeConfig``: the neck's and the
        eyes' move times and the shortest fixation. A joint that need not
        move (by under 0.1 degree) adds no time to the shift; no fixation
        settles sooner than ``config.min_fixation_time``."""
        super().__init__()
        self._durations = np.array([config.neck_time] * 3 + [config.eyes_time] * 3)
        self._min_fixation_time = config.min_fixation_time
        self._command = self.DeclareAbstractInputPort(
            "fixation_command", Value(FixationCommand()))
        self._index = self.DeclareAbstractState(Value(GazeState()))
        self.DeclareVectorOutputPort(
            "head_positions", BasicVector(6), self._CalcHeadPositions,
            prerequisites_of_calc={self.abstract_state_ticket(self._index),
                                   self.time_ticket()})
        self.DeclareStateOutputPort("gaze_state", self._index)
        self._log_index = DeclareLogRecords(self)
        DeclareEventUpdate(self, update=self._Update,
                           next_update_time=NeverDue,
                           prerequisites={self.nothing_ticket()})

    def gaze_state(self, context) -> GazeState:
        return context.get_abstract_state(self._index).get_value()

    def head_positions(self, gaze: GazeState, time) -> np.ndarray:
        return min_jerk(gaze.q_start, gaze.q_goal, time - gaze.t_start,
                        self._durations)

    def _CalcHeadPositions(self, context, output):
        output.SetFromVector(self.head_positions(self.gaze_state(context),
                                                 context.get_time()))

    def _Update(self, context, state):
        command = self._command.Eval(context)
        gaze = self.gaze_state(context)
        if command.command_id == gaze.fixation_id:
            return
        time = context.get_time()
        q_now = self.head_positions(gaze, time)
        q_goal = gaze_geometry.solve_head_angles(command.point, q_now)
        moving = np.abs(q_goal - q_now) > np.deg2rad(0.1)
        settle = time + max(float(np.max(self._durations * moving)),
                            self._min_fixation_time)
        log = UpdateRecords()
        log.record(time, "fixation_start", fixation=command.command_id,
                   point=command.point, settle_time=settle)
        log.publish(context, state, self._log_index)
        state.get_mutable_abstract_state(self._index).set_value(GazeState(
            command.command_id, command.point, time, settle,
            frozen_array(q_now), frozen_array(q_goal)))
