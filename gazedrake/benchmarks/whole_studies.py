"""Wall time of the two largest studies on this machine's cores, each run
whole into a scratch folder as a user runs it (``run_experiment.py``,
default conditions, one worker per core, no event logs): the Fig. 5 grid
with every strategy the registry marks for it and the oracle (target 10
minutes on 2 cores), and the 1,080-trial map (target 15 minutes). Together
about an hour and a half on this machine: run with ``--only whole_studies``.
"""

import csv
import os
import tempfile
from pathlib import Path

from gazedrake.benchmarks.scripts import timed_script

STUDIES = ("fig5", "map")


def _study(name: str) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        wall = timed_script("run_experiment.py", "--study", name, "--workers", str(os.cpu_count()), "--no-logs",
                            "--no-progress", "--output", folder, "--results", str(Path(folder) / "results"))
        with open(Path(folder) / "results" / "results.csv") as results:
            trials = sum(1 for _ in csv.DictReader(results))
    return {f"{name}_trials": trials, f"{name}_wall_s": wall}


def run() -> dict:
    figures = {"workers": os.cpu_count()}
    for name in STUDIES:
        figures |= _study(name)
    return figures
