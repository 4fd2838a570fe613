"""Learning the observation model: ``learn_observation_model.py`` with
150,000 points, with each registered detector, two worker processes. Target: under
2 minutes."""

import tempfile
from pathlib import Path

from gazedrake.benchmarks.scripts import timed_script
from gazedrake.perception.detection.registry import detector_names

POINTS = 150_000


def run() -> dict:
    figures = {"points": POINTS}
    for detector in detector_names():
        with tempfile.TemporaryDirectory() as folder:
            figures[f"{detector}_wall_s"] = timed_script(
                "learn_observation_model.py", "--points", str(POINTS),
                "--detector", detector, "--workers", "2",
                "--output", str(Path(folder) / "model.npz"))
    return figures
