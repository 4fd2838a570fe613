"""Runs one trial of the gaze-allocation task and writes its records: the
command line of ``gazedrake.commands.simulate`` (also ``gazedrake
simulate``); ``--help`` tells its arguments and exit codes."""

import sys

from gazedrake.commands import simulate


def main(argv=None) -> int:
    """The command under this script's name."""
    return simulate.main(argv, prog="simulate.py")


if __name__ == "__main__":
    sys.exit(main())
