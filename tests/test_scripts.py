"""Every script answers --help; the diagram and model generators check by
default and write only when asked; the diagram text is the same on every
build, and the diagram reads on one screen at README width."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import deterministic_scenario

from gazedrake.diagram import MakeGazeStation
from gazedrake.trial import ReadableDot

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))


def _run(script, *arguments):
    return subprocess.run(
        [sys.executable, str(script), *arguments], capture_output=True,
        text=True, timeout=120, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)})


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_every_script_answers_help(script):
    result = _run(script, "--help")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage:")


def test_diagram_text_is_the_same_on_every_build():
    texts = [ReadableDot(MakeGazeStation(deterministic_scenario())
                         .diagram.GetGraphvizString(max_depth=1))
             for _ in range(2)]
    assert texts[0] == texts[1]
    assert "rankdir=TB" in texts[0]
    assert "gazedrake." not in texts[0]   # class names without modules


README_WIDTH_PX = 830
"""The width a README's image gets on a code host's page (GitHub's column),
which scales a wider SVG down to it."""
SCREEN_HEIGHT_PX = 900
SMALLEST_READABLE_TEXT_PX = 10.0


def test_the_committed_block_diagram_reads_on_one_screen_at_readme_width():
    """Scaled to README width, the diagram is at most a screen tall and its
    text (graphviz's 14 pt) at least 10 px."""
    svg = (ROOT / "diagrams" / "gaze_station.svg").read_text()
    width, height = (float(v) for v in re.search(r'<svg width="([\d.]+)pt" height="([\d.]+)pt"', svg).groups())
    scale = min(1.0, README_WIDTH_PX / (width * 4 / 3))      # 1 pt = 4/3 px
    assert height * 4 / 3 * scale <= SCREEN_HEIGHT_PX, f"{width:g} x {height:g} pt"
    assert 14 * 4 / 3 * scale >= SMALLEST_READABLE_TEXT_PX, f"{width:g} x {height:g} pt"


@pytest.mark.parametrize("script", ["render_diagram.py", "make_models.py"])
def test_generators_find_the_committed_files_up_to_date(script):
    tracked = {"render_diagram.py": [ROOT / "diagrams" / "gaze_station.svg"],
               "make_models.py": sorted((ROOT / "models").glob("*.?df"))}
    before = {p: p.stat().st_mtime_ns for p in tracked[script]}
    result = _run(ROOT / "scripts" / script)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "up to date" in result.stdout
    assert {p: p.stat().st_mtime_ns for p in tracked[script]} == before
