"""Worker processes on this machine that end with the process that made
them: ``die_with_parent`` for one worker, ``spawned_pool`` for a
``multiprocessing`` pool of them (model learning, the calibration run, the
map diagnosis). The studies' own pool (``experiment.runner.LocalPool``)
starts its workers with ``die_with_parent`` too, and adds what a study
needs beyond a pool: a second attempt for a trial whose worker died, and
fresh workers every few trials."""

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time

PARENT_POLL_PERIOD = 0.5
"""How often (s) a worker checks that its parent still lives, where the
kernel cannot be asked to kill it (not Linux)."""

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Makes this process end when ``parent_pid`` does, even if the parent
    is killed with SIGKILL and cannot stop it: on Linux the kernel sends
    SIGKILL (prctl PR_SET_PDEATHSIG); everywhere a daemon thread checks
    the parent every ``PARENT_POLL_PERIOD`` seconds."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(
                _PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass   # the thread below still watches
    if os.getppid() != parent_pid:   # the parent died before prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="watch-parent").start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_PERIOD)
    os._exit(1)


def spawned_pool(workers: int, initializer=None, initargs=()):
    """A ``multiprocessing`` pool of ``workers`` spawned processes (no
    fork: pydrake's state is not fork-safe), each made to die with this
    process, then set up by ``initializer(*initargs)`` if given."""
    return multiprocessing.get_context("spawn").Pool(
        workers, _start_worker, (os.getpid(), initializer, initargs))


def _start_worker(parent_pid, initializer, initargs) -> None:
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer(*initargs)
