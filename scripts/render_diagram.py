"""Renders the block diagram of the default scenario's Diagram to
diagrams/gaze_station.svg (needs graphviz's ``dot``).

Usage: python scripts/render_diagram.py
"""

import sys
from pathlib import Path

from gazedrake.diagram import MakeGazeStation
from gazedrake.scenario import DEFAULT_SCENARIO_FILE, LoadScenario
from gazedrake.trial import WriteDiagramSvg

DIAGRAM = Path(__file__).resolve().parent.parent / "diagrams" / \
    "gaze_station.svg"


def main():
    station = MakeGazeStation(LoadScenario(filename=DEFAULT_SCENARIO_FILE))
    if not WriteDiagramSvg(station, DIAGRAM):
        print("skipped: graphviz 'dot' is not installed")
        return 1
    print(f"wrote {DIAGRAM.relative_to(DIAGRAM.parent.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
