"""What the scripts share: one-line argument errors, argument types with
physical ranges, and one exit code per kind of ending.

Exit codes (every script that runs trials or learns a model):

- 0: done;
- 1: every trial of a study failed (``run_experiment.py``);
- 2: a bad argument or scenario value, refused in one line before
  anything is built or written;
- 3: an internal error, a bug: the traceback is printed, then one line;
- 4: an output file could not be written (a full disk, no permission):
  one line naming it, and no half-written file left;
- 130: stopped by Ctrl-C or SIGTERM.
"""

import argparse
import errno
import math
import sys
import traceback
from pathlib import Path

from gazedrake.output_files import WriteFailed

EXIT_DONE, EXIT_ALL_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_INTERNAL, EXIT_WRITE_FAILED, EXIT_INTERRUPTED = 3, 4, 130

EXIT_CODES_TEXT = (
    "Exit codes: 0 done; 2 a bad argument or scenario value (one line); 3 an "
    "internal error (a bug: a traceback, then one line); 4 an output could "
    "not be written (full disk, no permission; nothing half-written is "
    "left); 130 stopped by Ctrl-C or SIGTERM.")
"""The exit codes for a script's --help (``run_experiment.py`` adds 1)."""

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
    return value, 4 with one line for an output that could not be written,
    130 for Ctrl-C, and 3 for any other exception (a bug: the traceback,
    then one line saying so)."""
    try:
        return main(argv)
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


def _internal_error(error: Exception, prog: str) -> int:
    """Prints the traceback of a bug and one line saying it is one."""
    traceback.print_exception(error)
    message = " ".join(f"{type(error).__name__}: {error}".split())[:300]
    print(f"{prog}: internal error (a bug, exit code {EXIT_INTERNAL}): "
          f"{message}", file=sys.stderr)
    return EXIT_INTERNAL
