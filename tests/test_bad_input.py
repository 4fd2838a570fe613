"""Every bad argument or scenario value of scripts/simulate.py ends in one
line naming it and exit code 2, before anything is simulated; valid
unusual inputs are accepted. One table, run through the script's main()."""

import pytest
from conftest import load_script

from gazedrake.scenario import LoadScenario

simulate = load_script("simulate")


def _set(yaml_text):
    return ["--set", yaml_text]


BAD_INPUTS = [
    # camera
    (_set("camera: {focal: !FovDegrees {y: 0}}"), "camera.focal.y"),
    (_set("camera: {focal: !FovDegrees {y: -10}}"), "camera.focal.y"),
    (_set("camera: {focal: !FovDegrees {y: 180}}"), "camera.focal.y"),
    (_set("camera: {focal: !FovDegrees {y: .nan}}"), "camera.focal.y"),
    (_set("camera: {width: 0}"), "camera.width"),
    (_set("camera: {widht: 320}"), "unknown field camera.widht"),
    (_set("camera: {focal: !FovDegrees {z: 3}}"), "camera.focal.z"),
    (_set("camera: {clipping_near: 0}"), "camera.clipping_near"),
    # seeds
    (_set("random_seed: -1"), "random_seed"),
    (["--seed", "-1"], "--seed"),
    (["--seed", "abc"], "--seed"),
    # table and workspace shapes and values
    (_set("table: {centre_xy: [0.27]}"), "table.centre_xy"),
    (_set("table: {top_height: 0.6}"), "table.top_height"),
    (_set("workspace: {container_xy: [.nan, -0.24]}"),
     "workspace.container_xy"),
    (_set("workspace: {spawn_x: [0.22, 0.9]}"), "workspace.spawn_x"),
    (_set("workspace: {spawn_y: [-0.5, -0.4]}"), "workspace.spawn_x/spawn_y"),
    (_set("workspace: {min_object_spacing: -0.01}"),
     "workspace.min_object_spacing"),
    (_set("workspace: {min_object_spacing: 5.0}"),
     "workspace.min_object_spacing"),
    (_set("arms: {hover_offset: [0.0, -0.05]}"), "arms.hover_offset"),
    (_set("arms: {release_offset: [0.0, -0.02, 0.0]}"), "arms.release_offset"),
    # task and timing
    (_set("task: {spawn_period: 1.0e-9}"), "task.spawn_period"),
    (_set("perception: {min_visible_fraction: 5}"),
     "perception.min_visible_fraction"),
    (_set("event_period: 100"), "unknown field event_period"),  # exact clock
    (_set("replay: {frames_per_second: 1.0e4}"), "replay.frames_per_second"),
    (_set("replay: {frames_per_second: 0}"), "replay.frames_per_second"),
    (_set("replay: {frames_per_second: -5}"), "replay.frames_per_second"),
    (["--duration", "nan"], "--duration"),
    (["--duration", "inf"], "--duration"),
    (["--duration", "1e9"], "--duration"),
    (["--duration", "-1"], "--duration"),
    # memory that the machine does not have, said up front
    (_set("perception: {n_particles: 100000000}"), "perception.n_particles"),
    (_set("task: {max_objects: 10000000}"), "pool of 10000000 objects"),
    # missing learnt files
    (_set("perception: {model_file: models/none.npz}"),
     "perception.model_file"),
    (_set("perception: {detector: projection, projection_model_file: "
          "models/none.npz}"), "perception.projection_model_file"),
    (_set("perception: {detector: painted}"), "perception.detector"),
    (_set("policy: {q_file: models/none.npz}"), "policy.q_file"),
    # YAML itself
    (_set("task: {spawn_period: 30}\ntask: {spawn_period: 40}"),
     "duplicate key 'task'"),
    (_set("task: {grasp_sensitivity: abc}"), "task.grasp_sensitivity"),
    (_set("task: [1, 2]"), "task must be a mapping"),
    (_set("task: {grasp_sensitivity: 0.01"), "not valid YAML"),
    (["--strategy", "best"], "--strategy"),
]


def _run_main(argv, capsys):
    try:
        code = simulate.main(argv)
    except SystemExit as exit_:
        code = exit_.code
    captured = capsys.readouterr()
    return code, captured.err.strip().splitlines()


@pytest.mark.parametrize("argv, fragment", BAD_INPUTS,
                         ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_gives_one_line_naming_it(tmp_path, capsys, argv,
                                            fragment):
    code, lines = _run_main([*argv, "--output", str(tmp_path / "out"),
                             "--check"], capsys)
    assert code == 2
    assert len(lines) == 1, lines
    assert fragment in lines[0]


@pytest.mark.parametrize("content, fragment", [
    (b"", "is empty"),
    (b"  # only a comment\n", "is empty"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", "not a UTF-8 text"),
    (b"random_seed: 1\x00\n", "not a text"),
    (b"- 1\n- 2\n", "must be a mapping"),
])
def test_bad_scenario_file_gives_one_line(tmp_path, capsys, content,
                                          fragment):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_bytes(content)
    code, lines = _run_main(["--scenario", str(scenario), "--check",
                             "--output", str(tmp_path / "out")], capsys)
    assert code == 2 and len(lines) == 1 and fragment in lines[0], lines


def test_scenario_that_is_a_directory_or_missing(tmp_path, capsys):
    for path, fragment in ((tmp_path, "is a directory"),
                           (tmp_path / "none.yaml", "no scenario file")):
        code, lines = _run_main(["--scenario", str(path), "--check"],
                                capsys)
        assert code == 2 and len(lines) == 1 and fragment in lines[0]


def test_output_that_is_a_file_or_cannot_be_created(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for output, fragment in ((a_file, "is a file"),
                             (a_file / "below", "cannot be created")):
        code, lines = _run_main(["--output", str(output), "--check"],
                                capsys)
        assert code == 2 and len(lines) == 1 and fragment in lines[0]
        assert "--output" in lines[0]


def test_meshcat_without_a_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    code, lines = _run_main(["--meshcat", "--check", "--output",
                             str(tmp_path)], capsys)
    assert code == 2 and len(lines) == 1 and "--meshcat" in lines[0]


@pytest.mark.parametrize("text", [
    "task: {spawn_period: 1.0e2}",
    "task: {grasp_sensitivity: 1.0e-2}",
    "task: {grasp_sensitivity: 1e-2}",
    "camera: {focal: !FovDegrees {y: 38.6}, width: 320, height: 240}",
    "{}",
])
def test_valid_unusual_input_is_accepted(tmp_path, capsys, text):
    code, lines = _run_main(["--set", text, "--check", "--output",
                             str(tmp_path)], capsys)
    assert code == 0, lines


def test_yaml_1_2_floats_keep_their_values():
    scenario = LoadScenario(data="task: {spawn_period: 1.0e2, "
                            "grasp_sensitivity: 2e-2}")
    assert scenario.task.spawn_period == 100.0
    assert scenario.task.grasp_sensitivity == 0.02


def test_a_written_scenario_loads_back_unchanged():
    """What the logs and studies record (every field, Drake's tags
    included) is itself a valid scenario file."""
    from gazedrake.scenario import Scenario, ScenarioToYaml
    text = ScenarioToYaml(Scenario())
    assert ScenarioToYaml(LoadScenario(data=text)) == text
