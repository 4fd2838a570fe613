"""Runs one trial: build the diagram from a Scenario, simulate, summarise.

Used by ``scripts/simulate.py`` (one trial, with replay and log) and by the
experiments (many trials in worker processes, summaries only).
"""

import dataclasses as dc
import re
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from gazedrake.diagram import GazeStation, MakeGazeStation
from gazedrake.event_clock import EventClock
from gazedrake.output_files import write_whole
from gazedrake.scenario import Scenario, ScenarioError
from gazedrake.trial_log import TrialLog
from gazedrake.workspace_reach import CheckWorkspaceReach


@dc.dataclass
class TrialResult:
    """The outcome of one trial and where its records are."""

    summary: dict
    station: GazeStation
    log: TrialLog
    """The trial log of the simulator's Context."""


def TrialSummary(station: GazeStation, context, duration) -> dict:
    """The trial's counts, from the systems' states in ``context`` (so two
    contexts of one diagram count apart), and its decision times, from one
    streamed pass over the log on disk."""
    world = station.world.world_state(
        station.world.GetMyContextFromRoot(context))
    arms = {side: arm.controller_state(arm.GetMyContextFromRoot(context))
            for side, arm in station.arms.items()}
    detections = station.detector.GetOutputPort("detections").Eval(
        station.detector.GetMyContextFromRoot(context))
    arbiter = station.arbiter.arbiter_state(
        station.arbiter.GetMyContextFromRoot(context))
    decision_times = station.log(context).values("decision", "decision_time")
    return {
        "duration": duration,
        "objects_placed": int(world.placed_count),
        "objects_spawned": int(world.spawn_count),
        "objects_dropped": int(world.dropped_count),
        "spawns_skipped": int(world.skipped_count),
        "options_run": {s: a.option_count for s, a in arms.items()},
        "options_failed": {s: a.failure_count for s, a in arms.items()},
        "fixations": detections.images_read,
        "fixation_targets": arbiter.fixation_targets(),
        "grasps_failed": int(world.failed_grasp_count),
        "mean_decision_time": (float(np.mean(decision_times))
                               if decision_times else 0.0),
        "median_decision_time": (float(np.median(decision_times))
                                 if decision_times else 0.0),
    }


BUILD_ERROR_FIELDS = (
    ("renderer", "camera.renderer_class"),
    ("display", "camera.renderer_class"),
    ("clipping", "camera.clipping_near/clipping_far"),
    ("depth range", "camera.z_near/z_far"),
    ("camera", "camera"),
    ("meshcat", "replay"),
)
"""The field an error of Drake's while building names, by a word of its
message (the first that matches); otherwise "scenario"."""


def StartTrial(scenario: Scenario, *, meshcat=None, live=False):
    """Builds the diagram of ``scenario`` and takes its first update
    (``Simulator.Initialize``) without simulating; returns the station and
    the simulator. Whatever Drake refuses while building is a
    ``ScenarioError``, one line naming the field (``BUILD_ERROR_FIELDS``),
    so that every run says it before its trial starts."""
    try:
        station = MakeGazeStation(scenario, meshcat=meshcat)
        simulator = Simulator(station.diagram)
        if meshcat is not None:   # before Initialize: its publish is frame 0
            meshcat.StartRecording(
                frames_per_second=scenario.replay.frames_per_second,
                set_visualizations_while_recording=live)
        simulator.Initialize()
    except RuntimeError as error:   # Drake's refusals are RuntimeErrors
        message = " ".join(str(error).split())
        field = next((name for word, name in BUILD_ERROR_FIELDS
                      if word in message.lower()), "scenario")
        raise ScenarioError(f"{field}: the diagram cannot be built: "
                            f"{message[:300]}") from error
    return station, simulator


def CheckScenarioRuns(scenario: Scenario) -> None:
    """What ``--check`` and the scripts check before any trial, beyond
    ``ValidateScenario``: the arms reach every goal of the task
    (``CheckWorkspaceReach``) and the diagram builds and takes its first
    update (``StartTrial``); ``ScenarioError`` names the field. Not part
    of ``RunTrial``, so that a trial's timings stay its own."""
    CheckWorkspaceReach(scenario)
    StartTrial(scenario)


WARM_UP_SECONDS = 20.0
"""Simulated seconds of the throwaway trial that compiles a condition's
kernels before its first real trial in a process (``WarmKernels``)."""

_warm_conditions = set()
"""The (detector, strategy) conditions this process has warmed."""


def WarmKernels(scenario: Scenario) -> None:
    """Compiles, or loads from numba's on-disk cache, every compiled
    kernel a trial of ``scenario`` calls, so that no compilation lands on
    a trial's clock (a measured decision time would charge it as thinking,
    seconds on a fresh checkout): runs a ``WARM_UP_SECONDS`` trial of the
    same detector and strategy with zero decision time and throws it away.
    Once per condition and process; the real trial's draws are untouched
    (its diagram and generators are its own)."""
    condition = (scenario.perception.mode, scenario.perception.detector, scenario.arbiter.strategy)
    if condition in _warm_conditions:
        return
    warm_up = dc.replace(
        scenario,
        task=dc.replace(scenario.task, seconds_per_trial=WARM_UP_SECONDS),
        arbiter=dc.replace(scenario.arbiter, decision_time="zero"))
    _, simulator = StartTrial(warm_up)
    EventClock(simulator).AdvanceTo(WARM_UP_SECONDS)
    _warm_conditions.add(condition)


def RunTrial(scenario: Scenario, *, meshcat=None, live=False,
             progress=None) -> TrialResult:
    """Simulates ``scenario.task.seconds_per_trial`` seconds from event to
    event (``EventClock``), after ``WarmKernels``. ``progress``, if given,
    is called with the simulated time every 10 s. With ``meshcat`` the
    trial is recorded for the replay; ``live`` also draws it in Meshcat's
    live view as it runs."""
    WarmKernels(scenario)
    station, simulator = StartTrial(scenario, meshcat=meshcat, live=live)
    duration = scenario.task.seconds_per_trial
    clock = EventClock(simulator)
    time = 0.0
    while time < duration:
        time = min(time + 10.0, duration)
        clock.AdvanceTo(time)
        if progress is not None:
            progress(time)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    context = simulator.get_context()
    summary = TrialSummary(station, context, duration)
    return TrialResult(summary, station, station.log(context))


DIAGRAM_ROWS = (
    ("station", "agent"),
    ("trial_log",),
)
"""The block diagram's rows, top to bottom, by system name: the station
beside the agent that reads and drives its ports (so that the diagram is
about as wide as it is tall and reads at README width), then the log of
both. A system on no row goes where dot puts it."""


def ReadableDot(dot: str) -> str:
    """Drake's Graphviz text made to read at page width and to be the same
    on every run: laid out top to bottom in DIAGRAM_ROWS, each output
    leaving its port on the right and each input entering on the left (as
    Drake draws them), classes without their module path, and the
    process-wide system ids (which depend on what else the process built)
    renumbered in order of appearance."""
    ids = {}

    def renumber(match):
        prefix, number = match.group(1), match.group(2)
        ids.setdefault(number, str(len(ids)))
        return prefix + ids[number]

    dot = dot.replace("rankdir=LR", "rankdir=TB\nnodesep=0.2\nranksep=0.3", 1)
    dot = re.sub(r"<B>(?:[A-Za-z_][\w]*\.)+([A-Za-z_]\w*)</B>",
                 r"<B>\1</B>", dot)
    dot = re.sub(r"\bSource_\d+_", "source_", dot)
    dot = re.sub(r"\b(s|cluster|digraph _)(\d+)(?=\b|diagram|subsystems"
                 r"|inputs|outputs)", renumber, dot)
    return _in_rows(_sorted_edges(dot), DIAGRAM_ROWS)


def _in_rows(dot: str, rows) -> str:
    """``dot`` with its systems placed in ``rows`` (system names, top row
    first): each row one rank, an invisible edge from each row to the next
    to keep them in order, and every edge that points up a row (where the
    loop closes) left out of the ranking, so that dot routes it around the
    side instead of stretching the rows apart."""
    node_of = {name: node for node, name in
               re.findall(r"^(s\d+) \[shape=none.*\n.*\n.*\n.*\nname=(\w+)", dot, re.M)}
    placed = [[node_of[name] for name in row if name in node_of] for row in rows]
    placed = [row for row in placed if row]
    row_of = {node: r for r, row in enumerate(placed) for node in row}
    lines = dot.splitlines()
    for i, line in enumerate(lines):
        edge = re.match(r"(s\d+)\S* -> (s\d+)\S*$", line)
        if edge and row_of.get(edge.group(1), -1) > row_of.get(edge.group(2), len(placed)):
            lines[i] = line + " [constraint=false]"
    ranks = ["{rank=same; " + "; ".join(row) + "}" for row in placed]
    order = [f"{upper[0]} -> {lower[0]} [style=invis]" for upper, lower in zip(placed, placed[1:])]
    first_edge = next((i for i, line in enumerate(lines) if " -> " in line), len(lines))
    return "\n".join(lines[:first_edge] + ranks + order + lines[first_edge:]) + "\n"


def _sorted_edges(dot: str) -> str:
    """The edge lines (Drake writes them in a run-dependent order) sorted,
    in place of the first one."""
    lines = dot.splitlines()
    edges = [i for i, line in enumerate(lines) if " -> " in line]
    if not edges:
        return dot
    ordered = sorted((lines[i] for i in edges),
                     key=lambda line: [int(n) for n in re.findall(r"\d+", line)])
    kept = [line for i, line in enumerate(lines) if i not in set(edges)]
    return "\n".join(kept[:edges[0]] + ordered + kept[edges[0]:]) + "\n"


def WriteDiagramSvg(station: GazeStation, path: Path) -> bool:
    """Renders the block diagram to SVG with graphviz ``dot`` (see
    ``ReadableDot``); returns False (and writes nothing) when ``dot`` is
    not installed."""
    import pydot

    graph = pydot.graph_from_dot_data(ReadableDot(
        station.diagram.GetGraphvizString(max_depth=1)))[0]
    try:
        svg = graph.create_svg()
    except FileNotFoundError:
        return False
    write_whole(path, svg)
    return True
