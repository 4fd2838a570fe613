"""Every input the scripts refuse, beyond tests/test_bad_input.py's: one
row per case, each run through the script's main() and checked for its
exit code, one line of output naming the argument or field, and nothing
written. Then what a study does with what it cannot refuse up front: the
workers it starts, an unreadable results file, a second study in the same
folder, a full disk and an internal error."""

import errno
import os

import pytest
from conftest import InstantPool, load_script

from gazedrake import experiment as ex
from gazedrake.commands import simulate as simulate_command
from gazedrake.commands import study as study_command
from gazedrake.experiment import results_file, runner
from gazedrake.experiment.worker import TrialOutcome, spec_row
from gazedrake.output_files import FolderLock, WriteFailed, append_whole, write_whole

SCRIPTS = {name: load_script(name) for name in (
    "simulate", "run_experiment", "learn_policy", "learn_observation_model")}
OUT = "{out}"
"""Stands for the test's output path in a row's arguments."""
STUDY = ["--trials", "1", "--duration", "2", "--workers", "1",
         "--no-progress", "--no-logs", "--output", OUT]

ALIAS_BOMB = ("arms: {option_mean_durations: [&a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1], "
              + ", ".join(f"&{b} [{', '.join([f'*{a}'] * 10)}]" for a, b in zip("abcdefgh", "bcdefghi"))
              + "]}")
"""Nine nested lists of ten aliases each: 10^9 numbers once expanded."""

SCENARIO_REFUSED = [
    # (--set text, the field named): the scenario as a whole, beyond
    # tests/test_bad_input.py's single fields
    # the YAML path
    ("base: &b {grasp_sensitivity: 0.02}\ntask: {<<: *b}", "task (line 2): merge key <<"),
    ("task: !!python/object/apply:os.system ['echo hello']", "task (line 1): tag !!python/object/apply"),
    ("task: {grasp_sensitivity: !!python/name:os.getpid ''}", "task.grasp_sensitivity (line 1): tag"),
    ("task: {grasp_sensitivity: " + "[" * 5000 + "]" * 5000 + "}",
     "task.grasp_sensitivity (line 1): nested deeper than 16"),
    (ALIAS_BOMB, "arms.option_mean_durations (line 1): expands to more than 10,000 values"),
    ("task: &a {grasp_sensitivity: *a}", "task.grasp_sensitivity (line 1): alias *a"),
    ("arms: {option_mean_durations: [" + ", ".join(["1"] * 5000) + "]}",
     "arms.option_mean_durations needs 5 values"),
    ("camera: {name: " + "x" * 100_000 + "}", "camera.name must be 1 to 64"),
    # what building the diagram refused
    ("camera: {name: ''}", "camera.name"),
    ("camera: {renderer_class: RenderEngineNone}", "camera.renderer_class"),
    ("camera: {renderer_class: RenderEngineGl}", "camera.renderer_class"),
    ("camera: {clipping_far: 0.05}", "camera.clipping_far"),
    ("camera: {z_far: 20.0}", "camera.z_near"),
    ("perception: {diffusion_std: 10}", "perception.diffusion_std"),
    # a task that cannot be done as declared
    ("workspace: {container_xy: [0.24, 0.0]}", "workspace.container_xy [0.24, 0.0]: the container is "
     "within 5 cm of the table's midline"),
    ("workspace: {container_xy: [0.26, -0.1]}", "workspace.container_xy [0.26, -0.1]: the container "
     "overlaps the right spawn region"),
    ("workspace: {spawn_x: [0.36, 0.42]}", "workspace.spawn_x/spawn_y with arms.hover_offset: no "
     "palm-down posture of the right arm"),
    ("arms: {hover_offset: [0.0, -0.5, 0.06]}", "arms.hover_offset must be in [-0.1, 0.15] m"),
    ("arms: {hover_offset: [0.0, -0.1, 0.14]}", "workspace.spawn_x/spawn_y with arms.hover_offset"),
    ("arms: {hover_offset: [0.0, -0.05, 0.02]}", "arms.hover_offset is 0.02 m up, below arms.grasp_height"),
    ("arms: {release_height: 3}", "arms.release_height must be in [0.04, 0.3] m"),
    ("arms: {release_offset: [0.0, -0.05]}", "arms.release_offset must be in [-0.03, 0.03] m"),
    ("arms: {release_height: 0.3}", "workspace.container_xy with arms.release_offset and arms.release_height"),
    ("arms: {reach_error_std: 1}", "arms.reach_error_std must be in [0, 0.01] m"),
    ("table: {top_height: 0.03}", "workspace.rest_xy with arms.release_height"),
    # physical ranges
    ("replay: {frames_per_second: 1.0e-300}", "replay.frames_per_second must be in [0.1, 100]"),
    ("arms: {option_mean_durations: [2.65, 2.95, 3.25, 2.87, 1.0e6]}", "arms.option_mean_durations"),
    ("arms: {duration_spread: 5}", "arms.duration_spread"),
    ("arms: {grasp_height: 1}", "arms.grasp_height must be in [0.02, 0.1] m"),
    ("gaze: {neck_time: 1.0e-9}", "gaze.neck_time"),
    ("arbiter: {fixed_decision_time: 1.0e9}", "arbiter.fixed_decision_time"),
    ("arbiter: {n_imaginary_observations: 1000000}", "arbiter.n_imaginary_observations"),
    ("perception: {observation_noise: 1.0e300}", "perception.observation_noise"),
    ("perception: {unseen_interval: 1.0e-6}", "perception.unseen_interval"),
    ("workspace: {min_object_spacing: 0.01}", "workspace.min_object_spacing"),
    ("table: {centre_xy: [5.0, 0.0]}", "table.centre_xy must be in [-1, 1] m"),
    ("perception: {n_particles: 2000000}", "perception.n_particles must be in [10, 1,000,000]"),
]

REFUSED = [
    # (script, arguments, exit code, fragment of the one line)
    ("run_experiment", ["--study", "paper", "--workers", "100000", "--output", OUT], 2, "--workers 100000"),
    ("run_experiment", ["--study", "paper", "--values", "1", *STUDY], 2, "--values"),
    ("run_experiment", ["--study", "paper", "--decision-times", "zero", *STUDY], 2, "--decision-times"),
    ("run_experiment", ["--study", "noise", "--extra-strategies", "uncertainty", *STUDY], 2,
     "--extra-strategies"),
    ("run_experiment", ["--study", "paper", "--fovs", "30", *STUDY], 2, "--fovs"),
    ("run_experiment", ["--study", "paper", "--detector", "rendered", *STUDY], 2, "--detector"),
    ("run_experiment", ["--study", "noise", "--results", "{out}/results", *STUDY], 2, "--results"),
    ("run_experiment", ["--study", "hand_eye", "--report-only"], 2, "--report-only"),
    ("run_experiment", ["--study", "paper", "--sensitivities", "1e300", *STUDY], 2, "--sensitivities"),
    ("run_experiment", ["--study", "paper", "--duration", "1e9", "--output", OUT], 2, "--duration"),
    ("run_experiment", ["--study", "paper", "--trials", "100000000", "--output", OUT], 2, "--trials"),
    ("run_experiment", ["--study", "paper", "--output", ""], 2, "--output"),
    ("learn_policy", ["--episodes", "0", "--output", "{out}/q.npz"], 2, "--episodes"),
    ("learn_policy", ["--episodes", "1000000000000", "--output", "{out}/q.npz"], 2, "--episodes"),
    ("learn_policy", ["--episodes", "1e12", "--output", "{out}/q.npz"], 2, "--episodes"),
    ("learn_policy", ["--output", ""], 2, "--output"),
    ("learn_policy", ["--output", "{out}/q.txt"], 2, "--output"),
    ("learn_observation_model", ["--points", "-5", "--output", "{out}/m.npz"], 2, "--points"),
    ("learn_observation_model", ["--points", "0", "--output", "{out}/m.npz"], 2, "--points"),
    ("learn_observation_model", ["--observation-noise", "nan", "--output", "{out}/m.npz"], 2,
     "--observation-noise"),
    ("learn_observation_model", ["--observation-noise", "1e300", "--output", "{out}/m.npz"], 2,
     "--observation-noise"),
    ("learn_observation_model", ["--field-of-view", "inf", "--output", "{out}/m.npz"], 2, "--field-of-view"),
    ("learn_observation_model", ["--workers", "100000", "--output", "{out}/m.npz"], 2, "--workers"),
    ("learn_observation_model", ["--output", ""], 2, "--output"),
    ("simulate", ["--output", "", "--check"], 2, "--output"),
    ("simulate", ["--scenario", "{fifo}", "--check", "--output", OUT], 2, "not a regular file"),
    ("simulate", ["--set", "task: {grasp_sensitivity: 1.0e300}", "--check", "--output", OUT], 2,
     "task.grasp_sensitivity"),
    ("run_experiment", ["--study", "paper", "--scenario", "{fifo}", *STUDY], 2, "not a regular file"),
    *[("simulate", ["--set", text, "--check", "--output", OUT], 2, fragment)
      for text, fragment in SCENARIO_REFUSED],
    ("simulate", ["--set", "camera: {name: " + "x" * 2_000_000 + "}", "--check", "--output", OUT],
     2, "override is larger than 1 MB"),
    ("run_experiment", ["--study", "paper", "--set", "arms: {release_height: 3}", *STUDY], 2,
     "arms.release_height"),
    ("run_experiment", ["--study", "paper", "--set", "workspace: {spawn_x: [0.36, 0.42]}", *STUDY],
     2, "workspace.spawn_x/spawn_y with arms.hover_offset"),
]


def _run(script, argv, capsys):
    """Exit code and the lines of stderr of ``script``'s main(argv)."""
    try:
        code = SCRIPTS[script].main(argv)
    except SystemExit as stop:
        code = stop.code
    return code, capsys.readouterr().err.strip().splitlines()


def _written(folder):
    """Every file under ``folder`` (none if it does not exist)."""
    return sorted(p for p in folder.rglob("*") if p.is_file()) if folder.exists() else []


@pytest.mark.parametrize("script, argv, code, fragment", REFUSED,
                         ids=[f"{s} {' '.join(a)[:80]}" for s, a, _, _ in REFUSED])
def test_a_refused_input_is_one_line_naming_it_and_nothing_written(
        tmp_path, capsys, script, argv, code, fragment):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    argv = [a.replace("{out}", str(out)).replace("{fifo}", str(fifo)) for a in argv]
    got, lines = _run(script, argv, capsys)
    assert got == code, lines[:3]
    assert len(lines) == 1, lines[:3]
    assert fragment in lines[0], lines
    assert len(lines[0]) < 400   # never an unbounded value
    assert _written(out) == []


# --- what a study does with what it cannot refuse up front -----------------

class _InstantPool(InstantPool):
    """Records its size and fails every spec."""

    sizes = []

    def __init__(self, workers, tasks_per_worker=20):
        super().__init__(workers, tasks_per_worker)
        _InstantPool.sizes.append(workers)

    def outcome(self, key, spec):
        return TrialOutcome(spec_row(spec, key, "error", "instant"))


SPECS = ex.ConditionGrid(strategies=("random",), sensitivities=(0.01,), trials=3,
                         duration=2.0).paper(oracle=False)


@pytest.fixture
def instant_pool(monkeypatch):
    monkeypatch.setattr(runner, "LocalPool", _InstantPool)
    _InstantPool.sizes = []
    return _InstantPool


def test_workers_never_exceed_the_trials_left(instant_pool, tmp_path):
    path = tmp_path / "results.csv"
    ex.run_trials(SPECS[:1], workers=100_000, progress=False, csv_path=path)
    ex.run_trials(SPECS, workers=100_000, progress=False, csv_path=path)
    assert instant_pool.sizes == [1, 2]


def test_more_workers_than_cores_is_allowed_when_asked_for(instant_pool, tmp_path, capsys):
    code, _ = _run("run_experiment", ["--study", "decision_time", "--values", "zero", "--strategies",
                                      "random", "--trials", "1", "--duration", "2", "--no-progress",
                                      "--workers", str(10 * os.cpu_count()), "--more-workers-than-cores",
                                      "--output", str(tmp_path)], capsys)
    assert code == 1   # every (instant) trial failed
    assert instant_pool.sizes == [1]


@pytest.mark.parametrize("content, reason", [
    (b"name,age\nada,36\n", "another file's header"),
    (bytes(range(256)) * 4, "not a text file"),
    (None, "is a folder"),
])
def test_an_unreadable_results_file_is_set_aside_and_the_study_starts_clean(
        instant_pool, tmp_path, capsys, content, reason):
    path = tmp_path / "results.csv"
    if content is None:
        path.mkdir()
        (path / "inside").write_text("kept")
    else:
        path.write_bytes(content)
    rows = ex.run_trials(SPECS, workers=1, progress=False, csv_path=path)
    assert len(rows) == len(SPECS)
    assert len(ex.read_rows(path)) == len(SPECS)
    aside = tmp_path / "results.csv.unreadable"
    if content is None:
        assert (aside / "inside").read_text() == "kept"
    else:
        assert aside.read_bytes() == content
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and reason in lines[0] and "results.csv.unreadable" in lines[0]


def test_a_second_unreadable_file_gets_its_own_name(instant_pool, tmp_path, capsys):
    path = tmp_path / "results.csv"
    for number in (1, 2):
        path.write_text(f"foreign,{number}\n")
        ex.run_trials(SPECS, workers=1, progress=False, csv_path=path, retry_failed=True)
    assert (tmp_path / "results.csv.unreadable").read_text() == "foreign,1\n"
    assert (tmp_path / "results.csv.unreadable-2").read_text() == "foreign,2\n"


def test_report_only_on_an_unreadable_file_is_one_line(tmp_path, capsys):
    (tmp_path / "results.csv").write_bytes(b"\xff\xfe\x00garbage")
    code, lines = _run("run_experiment", ["--study", "fig5", "--report-only", "--results",
                                          str(tmp_path)], capsys)
    assert code == 2 and len(lines) == 1 and "not a text file" in lines[0]


def test_a_second_study_in_the_same_folder_is_refused(tmp_path, capsys, instant_pool):
    with FolderLock(tmp_path):
        code, lines = _run("run_experiment", ["--study", "decision_time", "--values", "zero",
                                              "--strategies", "random", *STUDY[:-1], str(tmp_path)],
                           capsys)
    assert code == 2 and len(lines) == 1, lines
    assert "another study" in lines[0] and str(os.getpid()) in lines[0]
    assert instant_pool.sizes == []
    assert sorted(p.name for p in tmp_path.iterdir()) == [".lock"]


def test_the_lock_is_released_when_the_study_ends(tmp_path, capsys, instant_pool):
    argv = ["--study", "decision_time", "--values", "zero", "--strategies", "random",
            *STUDY[:-1], str(tmp_path)]
    assert _run("run_experiment", argv, capsys)[0] == 1
    with FolderLock(tmp_path):
        pass


def _full_disk(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_leaves_no_half_written_file(tmp_path, monkeypatch):
    target = tmp_path / "summary.md"
    target.write_text("before")
    monkeypatch.setattr(os, "fsync", _full_disk)
    with pytest.raises(WriteFailed, match="summary.md: No space left"):
        write_whole(target, "after")
    assert target.read_text() == "before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.md"]


def test_a_full_disk_cuts_a_failed_append_back(tmp_path, monkeypatch):
    path = tmp_path / "results.csv"
    path.write_text("line 1\n")
    with path.open("a") as stream:
        monkeypatch.setattr(os, "fsync", _full_disk)
        with pytest.raises(WriteFailed, match="results.csv"):
            append_whole(stream, "line 2 cut short\n")
    assert path.read_text() == "line 1\n"


def test_a_full_disk_in_a_study_is_one_line_and_exit_code_4(tmp_path, capsys, monkeypatch):
    script = SCRIPTS["run_experiment"]
    real_write = results_file.ResultsFile.write

    def write_then_fill(self, row):
        monkeypatch.setattr(os, "fsync", _full_disk)
        real_write(self, row)
    monkeypatch.setattr(runner, "LocalPool", _InstantPool)
    monkeypatch.setattr(results_file.ResultsFile, "write", write_then_fill)
    code, lines = _run("run_experiment", ["--study", "decision_time", "--values", "zero",
                                          "--strategies", "random", *STUDY[:-1], str(tmp_path)],
                       capsys)
    assert script is SCRIPTS["run_experiment"]
    assert code == 4 and len(lines) == 1, lines
    assert "results.csv: No space left on device" in lines[0]
    assert ex.read_rows(tmp_path / "results.csv") == []
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part.csv")]


def test_a_full_disk_when_the_trial_log_is_written_leaves_none(tmp_path, monkeypatch):
    from gazedrake.trial_log import TrialLog
    log = TrialLog()
    monkeypatch.setattr(os, "fsync", _full_disk)
    with pytest.raises(WriteFailed):
        log.write(tmp_path / "trial_log.jsonl", summary={})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("script, argv, command, patched", [
    ("simulate", ["--duration", "1", "--no-replay", "--output", OUT], simulate_command, "_run"),
    ("run_experiment", ["--study", "decision_time", "--values", "zero", "--strategies", "random",
                        *STUDY], study_command, "_run_studies"),
])
def test_an_internal_error_has_its_own_exit_code(tmp_path, capsys, monkeypatch, script, argv, command,
                                                 patched):
    def bug(*args, **kwargs):
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(command, patched, bug)
    argv = [a.replace("{out}", str(tmp_path / "out")) for a in argv]
    code, lines = _run(script, argv, capsys)
    assert code == 3
    assert lines[0].startswith("Traceback")
    assert "internal error (a bug, exit code 3): ZeroDivisionError: a bug" in lines[-1]


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_help_gives_every_exit_code(script, capsys):
    with pytest.raises(SystemExit):
        SCRIPTS[script].main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "3 an internal error" in text and "4 " in text and "2 a bad argument" in text


# --- every number of the scenario has a physical range ---------------------

OTHERWISE_BOUNDED = {
    "task.initial_objects": "[0, task.max_objects]",
    "task.max_objects": "the memory a trial would need",
    "workspace.spawn_x": "on the table and reached palm-down",
    "workspace.spawn_y": "on the table and reached palm-down",
    "workspace.container_xy": "on the table, off the midline, clear of the spawn regions",
    "workspace.rest_xy": "on the table and reached palm-down",
    "workspace.min_object_spacing": "an object's diameter to the spawn region's diagonal",
}
"""The numbers whose bounds depend on other fields, checked by their own
checks (``ValidateScenario``, ``CheckWorkspaceReach``)."""


def _field_docstrings() -> dict:
    """(class name, field name) -> the docstring written under the field in
    gazedrake/scenario/schema.py."""
    import ast
    import inspect

    from gazedrake.scenario import schema
    found = {}
    for node in ast.parse(inspect.getsource(schema)).body:
        if isinstance(node, ast.ClassDef):
            for field, after in zip(node.body, node.body[1:]):
                if (isinstance(field, ast.AnnAssign) and isinstance(after, ast.Expr)
                        and isinstance(after.value, ast.Constant)):
                    found[node.name, field.target.id] = after.value.value
    return found


def _number_fields():
    """(dotted name, config class, field) of every number of the Scenario's
    own sections."""
    import dataclasses as dc

    from gazedrake.scenario import Scenario
    for section in dc.fields(Scenario):
        if dc.is_dataclass(section.type):
            for field in dc.fields(section.type):
                if field.type in (int, float, list[float]):
                    yield f"{section.name}.{field.name}", section.type, field


def test_every_number_of_the_scenario_has_a_range_and_its_reason():
    docstrings = _field_docstrings()
    unbounded = []
    for name, config, field in _number_fields():
        if name in OTHERWISE_BOUNDED:
            continue
        if "range" not in field.metadata or "Range" not in docstrings[config.__name__, field.name]:
            unbounded.append(name)
    assert unbounded == []


def test_every_range_is_enforced():
    from gazedrake.scenario import Scenario, ScenarioError, ValidateScenario
    for name, _, field in _number_fields():
        if "range" not in field.metadata:
            continue
        low, high, _ = field.metadata["range"]
        for bad in (high * 2 + 1, low - 1 if low <= 0 else low / 2):
            scenario = Scenario()
            section, attribute = name.split(".")
            value = getattr(getattr(scenario, section), attribute)
            bad = type(low)(bad) if not isinstance(value, list) else [bad] * len(value)
            setattr(getattr(scenario, section), attribute, bad)
            with pytest.raises(ScenarioError, match=name.replace(".", r"\.")):
                ValidateScenario(scenario, check_files=False)
