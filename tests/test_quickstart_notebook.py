"""The quickstart notebook (notebooks/quickstart.ipynb) runs from top to
bottom as a reader runs it, so that it cannot rot: nbclient executes it in
a fresh kernel, an error in any cell fails the test, and the executed
notebook shows what it promises (a trial's summary, the Meshcat replay
inline, the study's plot). The committed notebook carries no outputs, and
what it writes goes to a temporary folder, never into the repository."""

import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed: pip install -e '.[test]'")
nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed: pip install -e '.[test]'")
pytest.importorskip("ipykernel", reason="ipykernel is not installed: pip install -e '.[test]'")

REPOSITORY = Path(__file__).resolve().parents[1]
NOTEBOOK = REPOSITORY / "notebooks" / "quickstart.ipynb"

WATCHED = (NOTEBOOK.parent, REPOSITORY / "results", REPOSITORY / "out")
"""Where a notebook that wrote into the repository would write: its own
folder (its working folder) and the commands' default output folders."""

CELL_TIMEOUT = 900
"""Seconds one cell may take: generous, for a machine whose kernels are
not compiled yet (the notebook takes well under a minute on a warm one)."""

WORKSPACE_LINE = re.compile(r"files go to (\S+)")


def code_cells(notebook) -> list:
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def outputs(notebook) -> list:
    return [output for cell in code_cells(notebook) for output in cell.outputs]


def printed(notebook) -> str:
    return "".join(output.text for output in outputs(notebook) if output.output_type == "stream")


def shown(notebook, mime_type: str) -> list[str]:
    """Every output of ``mime_type`` the notebook displays."""
    return [output.data[mime_type] for output in outputs(notebook) if mime_type in output.get("data", {})]


def files_under(folders) -> dict[Path, int]:
    """Every file under ``folders`` and when it was last written (ns)."""
    return {path: path.stat().st_mtime_ns for folder in folders for path in folder.rglob("*") if path.is_file()}


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook, executed in a kernel whose temporary folder is the
    test's, with the notebook's folder as the working folder; and that
    folder, and whether the repository's files stayed as they were."""
    temporary = tmp_path_factory.mktemp("quickstart")
    before = files_under(WATCHED)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("TMPDIR", str(temporary))
        notebook = nbformat.read(NOTEBOOK, as_version=4)
        nbclient.NotebookClient(notebook, timeout=CELL_TIMEOUT, kernel_name="python3",
                                resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    return notebook, temporary, files_under(WATCHED) == before


def test_the_committed_notebook_carries_no_outputs():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(notebook)
    assert code_cells(notebook)
    for cell in code_cells(notebook):
        assert cell.outputs == [] and cell.execution_count is None, cell.source[:80]


def test_the_notebook_runs_a_trial_shows_its_replay_and_the_study_plot(executed):
    notebook, _, _ = executed
    assert printed(notebook).count("objects placed:") == 2   # the reward trial and the notebook's strategy
    assert "| widest_belief |" in printed(notebook)          # its row in the study's table
    replays = [html for html in shown(notebook, "text/html") if "<iframe srcdoc=" in html]
    assert len(replays) == 1 and "meshcat" in replays[0].lower()
    assert len(shown(notebook, "image/png")) == 1


def test_the_notebook_writes_into_a_temporary_folder_only(executed):
    notebook, temporary, repository_unchanged = executed
    workspace = Path(WORKSPACE_LINE.search(printed(notebook)).group(1))
    assert workspace.is_relative_to(temporary)
    assert (workspace / "replay.html").is_file()
    assert repository_unchanged, f"the notebook wrote under {', '.join(map(str, WATCHED))}"
