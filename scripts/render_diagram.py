"""Renders the block diagram of the default scenario's Diagram to SVG
(needs graphviz's ``dot``): top to bottom, short names, the same bytes on
every run. By default it only checks diagrams/gaze_station.svg (exit code 1
when it is out of date); ``--write`` rewrites it, ``--output FILE`` writes
elsewhere.

Usage: python scripts/render_diagram.py [--write | --output FILE]
"""

import argparse
import sys
import tempfile
from pathlib import Path

from gazedrake.command_line import EXIT_CODES_TEXT, OneLineParser, output_path, run_main
from gazedrake.diagram import MakeGazeStation
from gazedrake.output_files import write_whole
from gazedrake.scenario import DEFAULT_SCENARIO_FILE, LoadScenario
from gazedrake.trial import WriteDiagramSvg

DIAGRAM = Path(__file__).resolve().parent.parent / "diagrams" / \
    "gaze_station.svg"


def _arguments(argv):
    parser = OneLineParser(
        prog="render_diagram.py", description=__doc__.split("\n\n")[0],
        epilog=EXIT_CODES_TEXT + " Exit code 1: the diagram is out of date.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--write", action="store_true",
                        help=f"rewrite {DIAGRAM.name} when it changed")
    target.add_argument("--output", type=output_path,
                        help="write the SVG to this file instead")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    """The command line; every way it ends has its exit code (``--help``):
    an output that cannot be written is one line and exit code 4."""
    return run_main(_main, argv, "render_diagram.py")


def _main(argv) -> int:
    args = _arguments(argv)
    station = MakeGazeStation(LoadScenario(filename=DEFAULT_SCENARIO_FILE))
    with tempfile.TemporaryDirectory() as folder:
        fresh = Path(folder) / "diagram.svg"
        if not WriteDiagramSvg(station, fresh):
            print("skipped: graphviz 'dot' is not installed")
            return 1
        svg = fresh.read_bytes()
    if args.output is not None:
        write_whole(args.output, svg)
        print(f"wrote {args.output}")
        return 0
    if DIAGRAM.exists() and DIAGRAM.read_bytes() == svg:
        print(f"{DIAGRAM.name} is up to date")
        return 0
    if args.write:
        write_whole(DIAGRAM, svg)
        print(f"wrote {DIAGRAM.relative_to(DIAGRAM.parent.parent)}")
        return 0
    print(f"{DIAGRAM.name} is out of date: run with --write to update it")
    return 1


if __name__ == "__main__":
    sys.exit(main())
