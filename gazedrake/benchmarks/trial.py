"""Wall time of one whole trial and where it goes.

Times a trial (no replay) and, by wrapping the costly calls, its split
between rendering the label image, arm IK, the head-angle solve and the
rest (event handling, Python systems, perception and decisions).
Rendering is the time of the detector's image-reading ticks less the
detection itself: the label image with the pose updates it pulls. Wall
time counts what a user waits; CPU time (all threads of the process) is
what the trial costs, and moves less when other jobs load the machine.
"""

import time
from contextlib import contextmanager

from gazedrake.control import gaze_controller
from gazedrake.perception.detection import projection, rendered_detector
from gazedrake.perception.detection.fixation_reader import FixationReader
from gazedrake.perception.detection.registry import detector_names
from gazedrake.robot import arm_ik
from gazedrake.scenario import Scenario
from gazedrake.trial import RunTrial, WarmKernels


@contextmanager
def _timed(owner, name, totals, key, split=None):
    """Replaces ``owner.name`` by a wrapper that adds its time to
    ``totals[key]`` for the duration of the block; with ``split``, calls
    for which ``split(args)`` changes value count under ``key + "_idle"``
    when it does not."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        before = split(args) if split else None
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            elapsed = time.perf_counter() - start
            idle = split is not None and split(args) == before
            totals[key + "_idle" if idle else key] += elapsed

    setattr(owner, name, wrapper)
    try:
        yield
    finally:
        setattr(owner, name, original)


def _log_serial(args):
    """The serial of the detector's records in the state its update
    writes: it changes when the update read an image (a counter, so the
    split costs nothing like reading the log back)."""
    detector, _, state = args
    return state.get_abstract_state(detector._log_index).get_value().serial


def _profile(scenario) -> dict:
    """Wall time of one trial of ``scenario`` and its split, after its
    kernels' warm-up (``WarmKernels``), which is not the trial's."""
    WarmKernels(scenario)
    totals = {"reading": 0.0, "reading_idle": 0.0, "detection": 0.0,
              "ik": 0.0, "head_solve": 0.0}
    with _timed(FixationReader, "_Update", totals, "reading", _log_serial), \
            _timed(rendered_detector, "detect_entities", totals, "detection"), \
            _timed(projection, "project_entities", totals, "detection"), \
            _timed(arm_ik.ArmInverseKinematics, "solve", totals, "ik"), \
            _timed(gaze_controller.gaze_geometry, "solve_head_angles",
                   totals, "head_solve"):
        start, cpu_start = time.perf_counter(), time.process_time()
        result = RunTrial(scenario)
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
    seconds = scenario.task.seconds_per_trial
    return {
        "simulated_s": seconds, "wall_s": wall, "cpu_s": cpu,
        "real_time_factor": seconds / wall,
        "cpu_real_time_factor": seconds / cpu,
        "rendering_s": totals["reading"] - totals["detection"],
        "detection_s": totals["detection"], "ik_s": totals["ik"],
        "head_solve_s": totals["head_solve"],
        "rest_s": wall - totals["reading"] - totals["ik"]
        - totals["head_solve"],
        "fixations": result.summary["fixations"],
        "options": sum(result.summary["options_run"].values()),
        "objects_placed": result.summary["objects_placed"],
    }


def _paper_setups() -> list[tuple[str, dict]]:
    """The paper's set-up with each registered detector: "paper" with the
    scenario's own, "paper_<name>" with each other."""
    default = Scenario().perception.detector
    return [("paper" if name == default else f"paper_{name}", {"detector": name})
            for name in detector_names()]


def run(seconds=300.0, seed=0) -> dict:
    """Figures for a ``seconds`` trial of each set-up, all with zero
    decision time: the scripted one (ground-truth beliefs, the scripted
    policy, gaze on each arm's target in turn) and the paper's (camera,
    particle filters, Q-MDP, reward-based gaze) with each detector
    (``_paper_setups``)."""
    figures = {}
    scripted = ("scripted", {"perception": "oracle", "policy": "scripted",
                             "strategy": "arm_targets"})
    for name, overrides in [scripted, *_paper_setups()]:
        scenario = Scenario()
        scenario.random_seed = seed
        scenario.task.seconds_per_trial = seconds
        scenario.arbiter.decision_time = "zero"
        scenario.perception.mode = overrides.get("perception",
                                                 scenario.perception.mode)
        scenario.perception.detector = overrides.get(
            "detector", scenario.perception.detector)
        scenario.policy.name = overrides.get("policy", scenario.policy.name)
        scenario.arbiter.strategy = overrides.get("strategy",
                                                  scenario.arbiter.strategy)
        for key, value in _profile(scenario).items():
            figures[f"{name}_{key}"] = value
    return figures
