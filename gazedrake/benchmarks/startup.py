"""What ``simulate.py --check`` costs beyond pydrake's own import.

Each a fresh process, as a user runs it: importing the pydrake modules the
diagram uses, and ``simulate.py --check`` (parse, validate, check the
arms' reach, build the diagram and take its first update). The median of
``REPEATS`` runs of each, after one run that fills the caches. Target: the
check within 1 s of the import.
"""

import statistics
import subprocess
import sys
import tempfile
import time

from gazedrake.benchmarks.scripts import REPOSITORY, timed_script

REPEATS = 5

PYDRAKE_IMPORT = ("import pydrake.geometry, pydrake.multibody.plant, pydrake.systems.analysis, "
                  "pydrake.systems.sensors, pydrake.visualization")
"""The pydrake modules a trial's diagram is built from."""


def _import_wall() -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", PYDRAKE_IMPORT], cwd=REPOSITORY, check=True)
    return time.perf_counter() - start


def run() -> dict:
    with tempfile.TemporaryDirectory() as folder:
        def check():
            return timed_script("simulate.py", "--check", "--output", folder)

        _import_wall(), check()
        imports = statistics.median(_import_wall() for _ in range(REPEATS))
        checks = statistics.median(check() for _ in range(REPEATS))
    return {"pydrake_import_s": imports, "check_s": checks, "check_beyond_import_s": checks - imports}
