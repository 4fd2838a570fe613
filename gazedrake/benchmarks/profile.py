"""Where a trial's time goes, from cProfile, grouped by what it does.

One 300 s paper trial (zero decision time) per detector runs under
cProfile; the cumulative times of a few functions give the groups:

- ``render``: the rendered detector's image reading less the detection
  (the label image and the pose updates it pulls);
- ``detection``: finding the entities in an image (label scan or
  projection);
- ``decisions``: the gaze arbiter's updates (the gaze strategy);
- ``memory``: the visual memory's updates (triangulation, particle filters);
- ``ik``: the arms' inverse kinematics;
- ``head_solve``: the head's gaze solve;
- ``other_updates``: the rest of the systems' updates (arm options, the
  World, the gaze controller's bookkeeping);
- ``clock``: the event clock between updates (next-update-time polls,
  the Simulator's advance, comparing and writing back states);
- ``build``: making the diagram and the Simulator.

cProfile slows Python code more than compiled code, so the shares are a
guide to where time goes, not a measurement of wall time; the trial
benchmark gives the unprofiled times.
"""

import cProfile
import pstats

from gazedrake import diagram, event_clock, trial
from gazedrake.decision import arbiter
from gazedrake.perception.detection import label_blobs as detection
from gazedrake.perception.detection import projection_detector, rendered_detector
from gazedrake.perception.detection.registry import detector_names
from gazedrake.perception.memory import visual_memory_system
from gazedrake.robot import arm_ik, gaze_geometry
from gazedrake.scenario import Scenario

_FUNCTIONS = {
    "trial": trial.RunTrial,
    "clock": event_clock.EventClock.AdvanceTo,
    "build": diagram.MakeGazeStation,
    "detector_rendered": rendered_detector.RenderedDetector._detect,
    "detector_projection": projection_detector.ProjectionDetector._detect,
    "label_scan": detection.detect_entities,
    "decisions": arbiter.GazeArbiter._Update,
    "memory": visual_memory_system.VisualMemorySystem._Update,
    "ik": arm_ik.ArmInverseKinematics.solve,
    "head_solve": gaze_geometry.solve_head_angles,
}


def _key(function) -> tuple:
    """The (file, line, name) by which cProfile names ``function``."""
    code = function.__code__
    return code.co_filename, code.co_firstlineno, code.co_name


def _cumulative(stats: pstats.Stats) -> dict:
    """Cumulative seconds of each entry of ``_FUNCTIONS`` and, as
    ``updates``, of all the systems' update callbacks (every ``_Update``
    in gazedrake; one system's update never runs inside another's)."""
    def cumulative(key):
        return stats.stats[key][3] if key in stats.stats else 0.0

    times = {name: cumulative(_key(f)) for name, f in _FUNCTIONS.items()}
    times["updates"] = sum(
        entry[3] for (filename, _, name), entry in stats.stats.items()
        if name == "_Update" and "gazedrake" in filename)
    return times


def split(scenario: Scenario) -> dict:
    """Profiled seconds of one trial of ``scenario`` by group, after its
    kernels' warm-up (``trial.WarmKernels``), which is not the trial's."""
    trial.WarmKernels(scenario)
    profiler = cProfile.Profile()
    profiler.enable()
    trial.RunTrial(scenario)
    profiler.disable()
    t = _cumulative(pstats.Stats(profiler))
    render = max(t["detector_rendered"] - t["label_scan"], 0.0)
    detection = t["label_scan"] + t["detector_projection"]
    groups = {"render": render, "detection": detection,
              "decisions": t["decisions"], "memory": t["memory"],
              "ik": t["ik"], "head_solve": t["head_solve"]}
    groups["other_updates"] = t["updates"] - sum(groups.values())
    groups["clock"] = t["clock"] - t["updates"]
    groups["build"] = t["build"]
    groups["rest"] = t["trial"] - t["clock"] - t["build"]
    figures = {"profiled_total_s": t["trial"]}
    for name, seconds in groups.items():
        figures[f"{name}_s"] = seconds
        figures[f"{name}_share"] = seconds / t["trial"]
    return figures


def run(seconds=300.0, seed=0) -> dict:
    figures = {}
    for detector_mode in detector_names():
        scenario = Scenario()
        scenario.random_seed = seed
        scenario.task.seconds_per_trial = seconds
        scenario.arbiter.decision_time = "zero"
        scenario.perception.detector = detector_mode
        for key, value in split(scenario).items():
            figures[f"{detector_mode}_{key}"] = value
    return figures
