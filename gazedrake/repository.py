"""Where the repository is, for the files it holds (models, scenarios,
scripts): the one place that computes it."""

from pathlib import Path

REPOSITORY_ROOT = Path(__file__).resolve().parents[1]
"""The repository's root folder (the one that holds ``gazedrake/``)."""


def RepositoryPath(relative: str) -> Path:
    """A path given relative to the repository root, as a Scenario gives
    its learnt files."""
    return REPOSITORY_ROOT / relative
