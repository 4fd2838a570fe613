"""Builds the whole trial as one Drake Diagram from one Scenario: the
station, the agent connected to it by name, and the trial log.

    station (world, humanoid, camera, detector, arm and gaze controllers)
        ─ detections, gaze_state, {side}_arm.* ─► agent
    agent (triangulation, visual memory, arm policies, gaze arbiter)
        ─ fixation_command, {side}_arm.option_command ─► station
    station ─ground_truth.log_records.*─┐
    agent ─log_records.*────────────────┴─► EventLogSink ("trial_log")

The plant is kinematic and stays outside the diagram; the systems with
events act only when something is due, driven by ``gazedrake.event_clock``.
"""

import dataclasses as dc

from pydrake.systems.framework import DiagramBuilder

from gazedrake.agent import Agent, MakeAgent
from gazedrake.control.gaze_controller import GazeController
from gazedrake.decision.arbiter import GazeArbiter
from gazedrake.log_records import LOG_RECORDS
from gazedrake.perception.detection.fixation_reader import FixationReader
from gazedrake.replay import BeliefMarker, GazeMarker
from gazedrake.scenario import Scenario
from gazedrake.station import MakeStation, Station
from gazedrake.trial_log import EventLogSink, TrialLog
from gazedrake.world.scene import Scene
from gazedrake.world.world_system import World


@dc.dataclass
class GazeStation:
    """The built diagram of a trial and handles on its parts."""

    diagram: object
    station: Station
    agent: Agent
    log_sink: EventLogSink

    @property
    def scene(self) -> Scene:
        return self.station.scene

    @property
    def world(self) -> World:
        return self.station.world

    @property
    def arms(self) -> dict:
        """The arms' option controllers, by side."""
        return self.station.arms

    @property
    def gaze(self) -> GazeController:
        return self.station.gaze

    @property
    def detector(self) -> FixationReader:
        return self.station.detector

    @property
    def arbiter(self) -> GazeArbiter:
        return self.agent.arbiter

    def log(self, root_context) -> TrialLog:
        """The trial log of ``root_context`` (a Context of ``diagram``)."""
        return self.log_sink.GetLog(
            self.log_sink.GetMyContextFromRoot(root_context))


def ConnectByName(builder, source, sink):
    """Connects every input of ``sink`` to the output of ``source`` of the
    same name (both added to ``builder``)."""
    for i in range(sink.num_input_ports()):
        port = sink.get_input_port(i)
        builder.Connect(source.GetOutputPort(port.get_name()), port)


def _add_log_sink(builder, producers) -> EventLogSink:
    """The trial log: one input per log-records output of ``producers``, in
    their order (the event clock's order, so the log keeps the order in
    which the updates made the records)."""
    ports = [port for system in producers
             for port in (system.get_output_port(i)
                          for i in range(system.num_output_ports()))
             if port.get_name().rpartition(".")[0].endswith(LOG_RECORDS)]
    sink = builder.AddNamedSystem("trial_log", EventLogSink(
        producers=[port.get_name().rpartition(".")[2] for port in ports]))
    for i, port in enumerate(ports):
        builder.Connect(port, sink.get_input_port(i))
    return sink


def MakeGazeStation(scenario: Scenario, *, meshcat=None) -> GazeStation:
    """Builds the diagram of one trial: ``station.MakeStation`` and
    ``agent.MakeAgent`` of ``scenario`` connected by their ports' names.
    With ``meshcat``, the scene, the fixation marker, the gaze ray and
    the beliefs are drawn there."""
    builder = DiagramBuilder()
    station = MakeStation(scenario, meshcat=meshcat)
    agent = MakeAgent(scenario)
    station_system = builder.AddSystem(station.diagram)
    agent_system = builder.AddSystem(agent.diagram)
    ConnectByName(builder, station_system, agent_system)
    ConnectByName(builder, agent_system, station_system)
    log_sink = _add_log_sink(builder, [station_system, agent_system])
    if meshcat is not None:
        _add_visualization(builder, scenario, station, station_system,
                           agent_system, meshcat)
    diagram = builder.Build()
    diagram.set_name("gaze_station")
    return GazeStation(diagram, station, agent, log_sink)


def _add_visualization(builder, scenario, station: Station, station_system,
                       agent_system, meshcat):
    """The fixation marker, the gaze ray and the beliefs in ``meshcat``
    (the station draws the scene)."""
    period = 1.0 / scenario.replay.frames_per_second
    marker = builder.AddNamedSystem("gaze_marker", GazeMarker(
        meshcat=meshcat, publish_period=period))
    for name in ("gaze_state", "head_positions"):
        builder.Connect(station_system.GetOutputPort(name),
                        marker.GetInputPort(name))
    scene = station.scene
    belief_marker = builder.AddNamedSystem("belief_marker", BeliefMarker(
        meshcat=meshcat, entities=scene.entities,
        table_height=scene.table_height, publish_period=period))
    builder.Connect(agent_system.GetOutputPort("beliefs"),
                    belief_marker.GetInputPort("beliefs"))
