"""Runs a study of many trials in parallel and summarises it: the command
line of ``gazedrake.commands.study`` (also ``gazedrake study``); ``--help``
tells the studies, their arguments and exit codes."""

import sys

from gazedrake.commands import study


def main(argv=None) -> int:
    """The command under this script's name."""
    return study.main(argv, prog="run_experiment.py")


if __name__ == "__main__":
    sys.exit(main())
