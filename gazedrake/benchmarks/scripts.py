"""Wall time of the project's long-running scripts, run as a user runs
them (a fresh process)."""

import subprocess
import sys
import time

from gazedrake.repository import REPOSITORY_ROOT as REPOSITORY


def timed_script(script: str, *arguments: str) -> float:
    """Runs ``scripts/<script> arguments`` from the repository root and
    returns its wall time (s); raises, with the script's error output, if
    it fails (its progress bars are not shown)."""
    command = [sys.executable, str(REPOSITORY / "scripts" / script),
               *arguments]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=REPOSITORY, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{script} failed ({done.returncode}):\n"
                           f"{done.stderr[-2000:]}")
    return wall
