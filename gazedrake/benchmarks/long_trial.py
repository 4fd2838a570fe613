"""A long trial: memory growth and wall time against a 300 s trial.

Runs a 300 s paper trial and then a 3600 s one (the default detector,
zero decision time), sampling the process's resident set size
(``/proc/self/statm``) every 10 simulated seconds of the long trial.
Figures: RSS growth from the first simulated minute to the end and at its
largest (target < 20 MB), and the long trial's wall and CPU time as a
multiple of the short one's (target <= 12).
"""

import os
import time

from gazedrake.scenario import Scenario
from gazedrake.trial import RunTrial, WarmKernels

_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


def resident_mb() -> float:
    """The process's resident set size (MB)."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * _PAGE_MB


def _scenario(seconds, seed) -> Scenario:
    scenario = Scenario()
    scenario.random_seed = seed
    scenario.task.seconds_per_trial = seconds
    scenario.arbiter.decision_time = "zero"
    return scenario


def _timed_trial(scenario, progress=None):
    """Wall and CPU seconds and the summary of one trial, timed after its
    kernels' warm-up (``WarmKernels``)."""
    WarmKernels(scenario)
    wall, cpu = time.perf_counter(), time.process_time()
    result = RunTrial(scenario, progress=progress)
    return (time.perf_counter() - wall, time.process_time() - cpu,
            result.summary)


def run(seconds=3600.0, reference_seconds=300.0, seed=0) -> dict:
    short_wall, short_cpu, _ = _timed_trial(_scenario(reference_seconds,
                                                      seed))
    samples = []
    long_wall, long_cpu, summary = _timed_trial(
        _scenario(seconds, seed),
        progress=lambda t: samples.append((t, resident_mb())))
    after_minute = next(mb for t, mb in samples if t >= 60.0)
    return {
        "simulated_s": seconds,
        "wall_s": long_wall, "cpu_s": long_cpu,
        "reference_simulated_s": reference_seconds,
        "reference_wall_s": short_wall, "reference_cpu_s": short_cpu,
        "wall_ratio": long_wall / short_wall,
        "cpu_ratio": long_cpu / short_cpu,
        "rss_after_first_minute_mb": after_minute,
        "rss_end_mb": samples[-1][1],
        "rss_growth_mb": samples[-1][1] - after_minute,
        "rss_peak_growth_mb": max(mb for _, mb in samples) - after_minute,
        "fixations": summary["fixations"],
        "objects_placed": summary["objects_placed"],
        "spawns_skipped": summary["spawns_skipped"],
    }
