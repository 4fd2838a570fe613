"""The station on its own, driven through its exported ports only by a
hand-written agent: what any controller (a learnt policy, a person, a
bridge to a real robot) would see of it."""

import numpy as np
from conftest import deterministic_scenario
from pydrake.common.value import Value
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from gazedrake.control.arm_option_controller import IDLE, ArmControllerState
from gazedrake.diagram import ConnectByName
from gazedrake.event_clock import EventClock
from gazedrake.immutable import frozen_array
from gazedrake.messages import FixationCommand, GazeState, OptionCommand
from gazedrake.station import GROUND_TRUTH, MakeStation
from gazedrake.task_model import SIDES, ArmPosition, Option, side_xy

LOOKS = ([0.26, -0.10, 0.02], [0.26, 0.10, 0.02])
"""The scripted agent's fixations, in turn: each side's spawn region."""


class ScriptedAgent(LeafSystem):
    """Looks at each spawn region in turn, a new fixation whenever the
    last has settled, and sends each arm to the table's rest point once.
    Stateless: its commands are functions of what the station reports.

    .. pydrake_system::

        name: ScriptedAgent
        input_ports:
        - gaze_state
        - right_arm.controller_state
        - left_arm.controller_state
        output_ports:
        - fixation_command
        - right_arm.option_command
        - left_arm.option_command
    """

    def __init__(self):
        super().__init__()
        self._gaze = self.DeclareAbstractInputPort("gaze_state", Value(GazeState()))
        self.DeclareAbstractOutputPort(
            "fixation_command", lambda: Value(FixationCommand()), self._CalcFixation,
            prerequisites_of_calc={self._gaze.ticket(), self.time_ticket()})
        for side in SIDES:
            arm = self.DeclareAbstractInputPort(f"{side}_arm.controller_state",
                                                Value(ArmControllerState()))
            self.DeclareAbstractOutputPort(
                f"{side}_arm.option_command", lambda: Value(OptionCommand()),
                lambda context, output, arm=arm: output.set_value(_to_table(arm.Eval(context))),
                prerequisites_of_calc={arm.ticket()})

    def _CalcFixation(self, context, output):
        gaze = self._gaze.Eval(context)
        next_id = gaze.fixation_id + int(gaze.settled(context.get_time()))
        output.set_value(FixationCommand(next_id, frozen_array(LOOKS[next_id % 2])))


def _to_table(arm: ArmControllerState) -> OptionCommand:
    """moveToTable until the arm is there, then wait."""
    if arm.phase == IDLE and arm.arm_position != ArmPosition.ON_TABLE:
        return OptionCommand(option=int(Option.MOVE_TO_TABLE), estimate_version=0)
    return OptionCommand(estimate_version=0)


def test_a_hand_written_agent_drives_the_station_for_30_seconds():
    scenario = deterministic_scenario(seconds_per_trial=30.0)
    scenario.perception.detector = "projection"
    station = MakeStation(scenario)
    builder = DiagramBuilder()
    plant = builder.AddSystem(station.diagram)
    agent = builder.AddSystem(ScriptedAgent())
    ConnectByName(builder, plant, agent)
    ConnectByName(builder, agent, plant)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    EventClock(simulator).AdvanceTo(30.0)

    context = plant.GetMyContextFromRoot(simulator.get_context())
    detections = plant.GetOutputPort("detections").Eval(context)
    assert detections.images_read >= 20  # a look takes about 1 s
    gaze = plant.GetOutputPort("gaze_state").Eval(context)
    assert gaze.fixation_id - detections.fixation_id <= 1  # the next look may be under way
    assert detections.detections  # a spawn region's look sees its container or an object
    for side in SIDES:
        status = plant.GetOutputPort(f"{side}_arm.status").Eval(context)
        assert status.arm_position == ArmPosition.ON_TABLE
        palm = plant.GetOutputPort(f"{side}_arm.palm_position").Eval(context)
        assert np.linalg.norm(palm[:2] - side_xy(scenario.workspace.rest_xy, side)) < 0.02
    world = plant.GetOutputPort(GROUND_TRUTH + "world_state").Eval(context)
    assert world.spawn_count == scenario.task.initial_objects and world.placed_count == 0


def test_the_station_exports_commands_in_and_senses_out_and_truth_apart():
    station = MakeStation(deterministic_scenario()).diagram
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outputs = [station.get_output_port(i).get_name() for i in range(station.num_output_ports())]
    assert inputs == {"fixation_command", "right_arm.option_command", "left_arm.option_command"}
    assert {"detections", "gaze_state", "head_positions", "right_arm.q", "left_arm.status",
            "right_arm.controller_state"} <= set(outputs)
    truth = [name for name in outputs if name.startswith(GROUND_TRUTH)]
    assert "ground_truth.world_state" in truth and "ground_truth.object_positions" in truth
    assert not any("world" in name for name in outputs if name not in truth)
