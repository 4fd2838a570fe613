"""What the scripts share: one-line argument errors, argument types with
physical ranges, and one exit code per kind of ending.

Exit codes (every script that runs trials or learns a model):

- 0: done;
- 1: a trial of a study failed (``run_experiment.py``; each is named, the
  others are kept);
- 2: a bad argument or scenario value, refused in one line before
  anything is built or written;
- 3: an internal error, a bug: the traceback is printed, then one line;
- 4: an output file could not be written (a full disk, no permission,
  a closed stdout): one line naming it, and no half-written file left;
- 130: stopped by Ctrl-C or SIGTERM.

Importing this module (every script's first import from the package)
refuses, in one line and with exit code 2, a locale whose encoding is not
UTF-8 (``LC_ALL=C`` without Python's UTF-8 mode): pydrake then cannot
import and says only "initialization failed".
"""

import argparse
import contextlib
import errno
import locale
import math
import os
import signal
import sys
import traceback
from pathlib import Path

from gazedrake.output_files import WriteFailed

EXIT_DONE, EXIT_TRIAL_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_INTERNAL, EXIT_WRITE_FAILED, EXIT_INTERRUPTED = 3, 4, 130

EXIT_CODES_TEXT = (
    "Exit codes: 0 done; 2 a bad argument or scenario value (one line, "
    "before anything runs); 3 an internal error (a bug: a traceback, then "
    "one line); 4 an output could not be written (full disk, no "
    "permission, a closed stdout; nothing half-written is left); 130 "
    "stopped by Ctrl-C or SIGTERM.")
"""The exit codes for a script's --help (``run_experiment.py`` adds 1)."""

STUDY_EXIT_CODE_TEXT = ("Exit code 1: a trial of the study failed (each is named; the finished "
                        "ones are kept, and --retry-failed runs the failed ones again).")
"""The one more exit code of ``run_experiment.py``, for its --help."""

WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG)
"""The errors of a write that no input can cause: the disk, not a bug."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line (no usage block), exit code 2."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def output_path(text: str) -> Path:
    """An argparse type for an output file or folder: not empty (an empty
    path would write into the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)


def input_path(text: str) -> Path:
    """An argparse type for an input file: not empty (an empty path is the
    current folder, not a file)."""
    return output_path(text)


def bounded(kind, low, high):
    """An argparse type: a number of ``kind`` (int or float) in
    [low, high]; NaN and infinities are refused."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, "
                f"got {text[:40]!r}") from None
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(
                f"must be in [{low:,}, {high:,}], got {text[:40]}")
        return value
    parse.__name__ = kind.__name__
    return parse


def run_main(main, argv=None, prog: str = "") -> int:
    """Runs ``main(argv)`` and turns how it ends into an exit code: its own
    return value, 4 with one line for an output that could not be written
    (stdout closed too), 130 for Ctrl-C or SIGTERM, and 3 for any other
    exception (a bug: the traceback, then one line saying so)."""
    try:
        with _sigterm_as_interrupt():
            return main(argv)
    except BrokenPipeError:
        _silence_stdout()
        print(f"{prog}: error: cannot write to stdout: it was closed (a pipe whose reader ended); "
              "every file written is whole", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except WriteFailed as error:
        print(f"{prog}: error: {error.strerror}", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except OSError as error:
        if error.errno not in WRITE_ERRNOS:
            return _internal_error(error, prog)
        where = f" {error.filename}" if error.filename else ""
        print(f"{prog}: error: cannot write{where}: {error.strerror}",
              file=sys.stderr)
        return EXIT_WRITE_FAILED
    except KeyboardInterrupt:
        print(f"\n{prog}: stopped", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:   # a bug: reported as one, with its own code
        return _internal_error(error, prog)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt while the block runs, so that it
    ends a script as Ctrl-C does (exit code 130, outputs whole); the
    previous handler is restored after. Only the main thread sets
    handlers."""
    try:
        saved = signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:   # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, saved)


def _interrupt(*_):
    raise KeyboardInterrupt


def _silence_stdout():
    """Points stdout at /dev/null, so that Python's flush at exit does not
    fail again on the closed pipe."""
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _internal_error(error: Exception, prog: str) -> int:
    """Prints the traceback of a bug and one line saying it is one."""
    traceback.print_exception(error)
    message = " ".join(f"{type(error).__name__}: {error}".split())[:300]
    print(f"{prog}: internal error (a bug, exit code {EXIT_INTERNAL}): "
          f"{message}", file=sys.stderr)
    return EXIT_INTERNAL


def _refuse_a_locale_without_utf8():
    """Exits with one line naming the locale when its encoding is not UTF-8
    and Python's UTF-8 mode is off: pydrake reads its own sources in the
    locale's encoding and fails to import (see the module docstring)."""
    encoding = locale.getpreferredencoding(False)
    if sys.flags.utf8_mode or encoding.lower().replace("-", "") == "utf8":
        return
    name = os.environ.get("LC_ALL") or os.environ.get("LC_CTYPE") or os.environ.get("LANG") or "unset"
    prog = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "gazedrake"
    print(f"{prog}: error: the locale ({name}) encodes text as {encoding}, and pydrake needs UTF-8: "
          "run with LC_ALL=C.UTF-8 (or PYTHONUTF8=1)", file=sys.stderr)
    sys.exit(EXIT_USAGE)


_refuse_a_locale_without_utf8()
