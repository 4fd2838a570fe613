"""The console command ``gazedrake`` (installed by pip from pyproject's
``[project.scripts]``): ``gazedrake simulate ...`` runs one trial and
``gazedrake study ...`` a study, with the arguments, help and exit codes of
``scripts/simulate.py`` and ``scripts/run_experiment.py``, whose parsers
they are (``gazedrake.commands``).

A missing or unknown command is one line and exit code 2, as every bad
argument of the scripts is.
"""

import argparse
import sys

from gazedrake.command_line import OneLineParser
from gazedrake.commands import simulate, study

COMMANDS = {
    "simulate": (simulate.main, "run one trial and write its log, replay and diagram"),
    "study": (study.main, "run a study of many trials and summarise it"),
}
"""Each command's entry point (called with its arguments and its name) and
its line of help."""


def _parser() -> OneLineParser:
    parser = OneLineParser(
        prog="gazedrake", description="Task-driven gaze allocation for a two-armed humanoid, simulated on Drake.",
        epilog="commands:\n" + "\n".join(f"  {name:<10}{line}" for name, (_, line) in COMMANDS.items())
        + "\n\n'gazedrake COMMAND --help' tells a command's arguments and exit codes.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=COMMANDS, metavar="COMMAND", help="simulate or study")
    parser.add_argument("arguments", nargs=argparse.REMAINDER, metavar="ARGUMENTS", help="the command's arguments")
    return parser


def main(argv=None) -> int:
    """Runs the command named first in ``argv`` (default: the process's
    arguments) with the rest; returns its exit code."""
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    command, _ = COMMANDS[args.command]
    return command(args.arguments, prog=f"gazedrake {args.command}")
