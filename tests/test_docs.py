"""The manual builds in strict mode (so a broken link, anchor or image
fails it), every page in its nav exists and is built, and every image a
built page shows is in the site."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs", reason="mkdocs is not installed: pip install -e '.[docs]'")
pytest.importorskip("material", reason="mkdocs-material is not installed: pip install -e '.[docs]'")
yaml = pytest.importorskip("yaml", reason="PyYAML (a dependency of mkdocs) is not installed")

REPOSITORY = Path(__file__).resolve().parents[1]
CONFIG = REPOSITORY / "mkdocs.yml"
IMAGE_SOURCE = re.compile(r'<img[^>]*\ssrc="([^"]+)"')


def build(site: Path, config: Path = CONFIG) -> subprocess.CompletedProcess:
    """``mkdocs build --strict`` of ``config`` into ``site``."""
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(config), "--site-dir", str(site)],
        capture_output=True, text=True, timeout=300, cwd=REPOSITORY, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})


def nav_pages(config: dict) -> list[str]:
    """The Markdown files the nav names, in order (nested sections too)."""
    pages = []

    def walk(entries):
        for entry in entries:
            value = next(iter(entry.values())) if isinstance(entry, dict) else entry
            if isinstance(value, list):
                walk(value)
            elif value.endswith(".md"):
                pages.append(value)
    walk(config["nav"])
    return pages


def built_page(site: Path, page: str) -> Path:
    """Where mkdocs writes ``page`` (directory URLs: setup.md -> setup/index.html)."""
    stem = page.removesuffix(".md")
    return site / ("index.html" if stem == "index" else f"{stem}/index.html")


@pytest.fixture(scope="module")
def config() -> dict:
    return yaml.safe_load(CONFIG.read_text())


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("site")
    result = build(folder)
    assert result.returncode == 0, result.stderr[-3000:]
    return folder


def test_the_manual_is_built_strict(config):
    assert config["strict"] is True
    assert set(config["validation"].values()) == {"warn"}, "strict mode fails only on what warns"


def test_every_page_in_the_nav_exists_and_is_built(config, site):
    pages = nav_pages(config)
    assert "index.md" in pages and len(pages) >= 9
    for page in pages:
        assert (REPOSITORY / "docs" / page).is_file(), page
        html = built_page(site, page).read_text()
        assert "<h1" in html, page


def test_every_page_of_the_docs_folder_is_in_the_nav(config):
    written = {path.relative_to(REPOSITORY / "docs").as_posix() for path in (REPOSITORY / "docs").rglob("*.md")}
    assert written == set(nav_pages(config))


def test_every_image_a_page_shows_is_in_the_site(config, site):
    shown = 0
    for page in nav_pages(config):
        html_file = built_page(site, page)
        for source in IMAGE_SOURCE.findall(html_file.read_text()):
            assert (html_file.parent / source).resolve().is_file(), f"{page}: {source}"
            shown += 1
    assert shown >= 3   # the block diagram twice, the Fig. 4 analogue


@pytest.mark.parametrize("broken, named", [("[a page](no_such_page.md)", "no_such_page.md"),
                                           ("[an anchor](setup.md#no-such-heading)", "#no-such-heading"),
                                           ("![an image](images/no_such_image.png)", "no_such_image.png")])
def test_a_broken_link_fails_the_build(tmp_path, broken, named):
    docs = tmp_path / "docs"
    shutil.copytree(REPOSITORY / "docs", docs, symlinks=False)
    with (docs / "index.md").open("a") as page:
        page.write(f"\n{broken}\n")
    config = tmp_path / "mkdocs.yml"
    config.write_text(CONFIG.read_text().replace("docs_dir: docs", f"docs_dir: {docs}"))
    result = build(tmp_path / "site", config)
    assert result.returncode != 0
    warnings = [line for line in result.stderr.splitlines() if line.startswith("WARNING")]
    assert len(warnings) == 1 and named in warnings[0], result.stderr[-2000:]
