"""The pages a person looks at, in a real browser: a saved Meshcat replay
and a page of the manual, each opened in headless Chromium (WebGL through
SwiftShader, no GPU or display), checked from the screenshot. The replay
must show the table, the robot and the containers in their model colours,
not a blank canvas; the manual's page must show text. Each check is also
run on a blank page, which it must reject."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPOSITORY, deterministic_scenario
from PIL import Image

CHROMIUM = next(filter(None, map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium binary on the PATH (Debian's package "
                                "chromium; scripts/setup.sh installs it when run as root)")

WINDOW = (800, 600)
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--hide-scrollbars", "--use-gl=angle", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--virtual-time-budget=10000")
"""Headless, as root (no sandbox), WebGL on the CPU (SwiftShader), and ten
seconds of page time for Meshcat to unpack its scene before the shot."""

COLOUR_TOLERANCE = 0.08
"""How far (largest difference of linear-light chromaticity) a pixel may
be from a model colour and still count as it: shading and specular light
move a surface's colour by about this much."""

BLANK_PAGE = "<!DOCTYPE html><html><body style='margin:0'><canvas width=800 height=600></canvas></body></html>"


def _model_colour(file: str, pattern: str) -> tuple[float, float, float]:
    """The first colour ``pattern`` (a regex with one group of numbers)
    finds in ``models/<file>``."""
    found = re.search(pattern, (REPOSITORY / "models" / file).read_text())
    return tuple(float(value) for value in found.group(1).split()[:3])


SCENE_COLOURS = {
    "the table": (_model_colour("table.sdf", r"<diffuse>([^<]+)</diffuse>"), 0.05),
    "the robot's chest": (_model_colour("humanoid.urdf", r'name="chest".*?<color rgba="([^"]+)"'), 0.01),
    "the containers": (_model_colour("container.sdf", r"<diffuse>([^<]+)</diffuse>"), 0.005),
}
"""Each part of the scene the replay must show: its colour in the model
files and the least share of the window it fills seen from across the
table (the table about 17%, the chest 3%, the containers 1.3% at 800x600)."""


def screenshot(url: str, folder: Path) -> np.ndarray:
    """The page at ``url`` as Chromium draws it in a WINDOW, as RGB values
    in [0, 1]."""
    picture = folder / "screenshot.png"
    run = subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--window-size={WINDOW[0]},{WINDOW[1]}",
                          f"--user-data-dir={folder / 'profile'}", f"--screenshot={picture}", url],
                         capture_output=True, text=True, timeout=180)
    assert run.returncode == 0 and picture.exists(), run.stderr[-2000:]
    return np.asarray(Image.open(picture).convert("RGB"), dtype=float) / 255.0


def _linear(srgb: np.ndarray) -> np.ndarray:
    """sRGB values as linear light (the space three.js lights a surface in)."""
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def _chromaticity(linear: np.ndarray) -> np.ndarray:
    """Each colour's share of red, green and blue: the same for a surface
    lit brighter or dimmer."""
    return linear / np.maximum(linear.sum(axis=-1, keepdims=True), 1e-9)


def colour_share(image: np.ndarray, colour) -> float:
    """The share of the image's pixels that show ``colour`` (a model's sRGB
    colour), shaded by any amount."""
    target = _chromaticity(_linear(np.asarray(colour)))
    distance = np.abs(_chromaticity(_linear(image)) - target).max(axis=-1)
    return float((distance < COLOUR_TOLERANCE).mean())


def scene_problems(image: np.ndarray) -> list[str]:
    """What a screenshot of the replay lacks: each part of the scene whose
    colour fills less than its share, with the share it fills."""
    problems = []
    for part, (colour, least) in SCENE_COLOURS.items():
        share = colour_share(image, colour)
        if share < least:
            problems.append(f"{part}: {share:.2%} of the window in its colour, less than {least:.1%}")
    return problems


def text_problems(image: np.ndarray) -> list[str]:
    """What a screenshot of a page of text lacks: a light background
    (most of the page) with dark ink on it (a small share: letters)."""
    luminance = image @ np.array([0.2126, 0.7152, 0.0722])
    ink, background = float((luminance < 0.45).mean()), float((luminance > 0.9).mean())
    problems = []
    if not 0.003 <= ink <= 0.3:
        problems.append(f"ink covers {ink:.2%} of the page, not the 0.3% to 30% of text")
    if background < 0.4:
        problems.append(f"a light background covers {background:.2%} of the page, less than 40%")
    return problems


@pytest.fixture(scope="module")
def replay_file(tmp_path_factory) -> Path:
    """The replay a short trial saves, as ``simulate`` writes it."""
    from pydrake.geometry import Meshcat, MeshcatParams

    from gazedrake.replay import CompactReplayHtml
    from gazedrake.trial import RunTrial

    meshcat = Meshcat(MeshcatParams(host="localhost"))
    RunTrial(deterministic_scenario(seconds_per_trial=1.0), meshcat=meshcat)
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    path.write_text(CompactReplayHtml(meshcat.StaticHtml()))
    return path


@pytest.fixture(scope="module")
def docs_page(tmp_path_factory) -> Path:
    """The manual's method page, built."""
    pytest.importorskip("material", reason="mkdocs-material is not installed: pip install -e '.[docs]'")
    site = tmp_path_factory.mktemp("site")
    build = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                           capture_output=True, text=True, timeout=300, cwd=REPOSITORY,
                           env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert build.returncode == 0, build.stderr[-2000:]
    return site / "method" / "index.html"


@pytest.fixture(scope="module")
def blank_page(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("blank") / "blank.html"
    path.write_text(BLANK_PAGE)
    return path


def test_the_replay_draws_the_robot_the_table_and_the_containers(replay_file, tmp_path):
    assert scene_problems(screenshot(replay_file.as_uri(), tmp_path)) == []


def test_a_blank_canvas_is_not_taken_for_the_scene(blank_page, tmp_path):
    assert len(scene_problems(screenshot(blank_page.as_uri(), tmp_path))) == len(SCENE_COLOURS)


def test_a_page_of_the_manual_shows_text(docs_page, tmp_path):
    assert text_problems(screenshot(docs_page.as_uri(), tmp_path)) == []


def test_a_blank_page_is_not_taken_for_text(blank_page, tmp_path):
    assert text_problems(screenshot(blank_page.as_uri(), tmp_path)) != []
