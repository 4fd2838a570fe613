"""An observation model records the sensor it was learnt for (detector,
field of view, resolution, noise), and a scenario refuses a model of
another sensor in one line naming both and the command that learns the
right one; the committed models record the settings they were learnt at;
the studies give every cell the model of its own setting."""

import numpy as np
import pytest
from conftest import EYE, load_script

from gazedrake.experiment import specs
from gazedrake.perception.model.observation_model import (
    FORMAT_VERSION,
    LearntSetting,
    ObservationModel,
    read_learnt_setting,
)
from gazedrake.scenario import (
    DEFAULT_SCENARIO_FILE,
    LoadScenario,
    RepositoryPath,
    ScenarioError,
    learnt_setting,
    observation_model_file,
    observation_model_path,
)

DEFAULT = LearntSetting("projection", 38.6, 320, 240, 1.0)

simulate = load_script("simulate")


def _model_file(tmp_path, setting) -> str:
    path = tmp_path / "model.npz"
    ObservationModel.synthetic(EYE).save(path)
    model = ObservationModel.load(path)
    model.setting = setting
    model.save(path)
    return str(path)


def test_the_setting_round_trips_through_the_file(tmp_path):
    path = _model_file(tmp_path, DEFAULT)
    assert read_learnt_setting(path) == DEFAULT
    assert ObservationModel.load(path).setting == DEFAULT
    with np.load(path) as data:
        assert int(data["format_version"]) == FORMAT_VERSION


def test_a_file_without_a_setting_loads_with_none(tmp_path):
    path = tmp_path / "old.npz"
    ObservationModel.synthetic(EYE).save(path)
    assert read_learnt_setting(path) is None
    assert ObservationModel.load(path).setting is None


def test_settings_match_up_to_rounding_only():
    assert DEFAULT.matches(LearntSetting("projection", 38.6 + 1e-9, 320, 240, 1.0))
    for other in (LearntSetting("rendered", 38.6, 320, 240, 1.0), LearntSetting("projection", 30.9, 320, 240, 1.0),
                  LearntSetting("projection", 38.6, 160, 120, 1.0), LearntSetting("projection", 38.6, 320, 240, 0.5)):
        assert not DEFAULT.matches(other)


@pytest.mark.parametrize("override, fragments", [
    ("camera: {focal: !FovDegrees {y: 30.9}}",
     ["field of view 38.6 deg", "field of view 30.9 deg", "--field-of-view 30.9",
      "observation_model_rendered_fov30.9_noise1.npz"]),
    ("perception: {detector: projection, observation_noise: 2.0}",
     ["observation noise 1,", "observation noise 2;", "--observation-noise 2.0",
      "observation_model_projection_noise2.npz"]),
    ("perception: {detector: projection, projection_model_file: models/observation_model_v2.npz}",
     ["was learnt for rendered detector", "the scenario has projection detector", "--detector projection"]),
    ("camera: {focal: !FovDegrees {y: 45.0}, width: 160, height: 120}",
     ["320x240", "160x120", "--image-size 160 120"]),
])
def test_a_model_of_another_setting_is_refused_in_one_line(override, fragments):
    with pytest.raises(ScenarioError) as error:
        LoadScenario(filename=DEFAULT_SCENARIO_FILE, data=override)
    message = str(error.value)
    assert "\n" not in message and "learn_observation_model.py" in message
    for fragment in fragments:
        assert fragment in message


def test_a_model_recording_no_setting_is_refused(tmp_path):
    path = tmp_path / "old.npz"
    ObservationModel.synthetic(EYE).save(path)
    with pytest.raises(ScenarioError, match="records no setting"):
        LoadScenario(data=f"perception: {{model_file: {path}}}")


def test_the_check_accepts_a_model_of_the_scenarios_setting(tmp_path):
    path = _model_file(tmp_path, LearntSetting("rendered", 30.9, 320, 240, 1.0))
    scenario = LoadScenario(data=f"camera: {{focal: !FovDegrees {{y: 30.9}}}}\nperception: {{model_file: {path}}}")
    assert scenario.perception.model_file == path


def test_simulate_refuses_a_mismatched_model_with_exit_code_2(tmp_path, capsys):
    try:
        code = simulate.main(["--set", "camera: {focal: !FovDegrees {y: 30.9}}", "--check", "--output",
                              str(tmp_path)])
    except SystemExit as exit_:
        code = exit_.code
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1
    assert "perception.model_file" in lines[0] and "--field-of-view 30.9" in lines[0]


@pytest.mark.parametrize("detector, noise", [("rendered", 1.0), ("projection", 1.0), ("projection", 0.5),
                                             ("projection", 2.0)])
def test_committed_models_record_the_setting_of_the_paper_scenario(detector, noise):
    scenario = LoadScenario(filename=DEFAULT_SCENARIO_FILE, check_files=False,
                            data=f"perception: {{detector: {detector}, observation_noise: {noise!r}}}")
    path = observation_model_path(learnt_setting(scenario))
    assert read_learnt_setting(RepositoryPath(path)) == learnt_setting(scenario)


def test_every_map_cell_names_the_model_of_its_own_setting():
    grid = specs.ConditionGrid(sensitivities=(0.01,), trials=1)
    fovs = specs.map_fovs(38.6)
    assert fovs == (23.2, 30.9, 38.6, 46.3)
    for detector in ("projection", "rendered"):
        for spec in grid.map(fovs, (0.5, 1.0, 2.0), detector):
            scenario = specs.build_scenario(spec, check_files=False)
            assert scenario.perception.detector == detector
            assert observation_model_file(scenario.perception) == observation_model_path(learnt_setting(scenario))


@pytest.mark.parametrize("sweep, levels", [("noise", (0.0, 0.5, 2.0)), ("field_of_view", (30.0, 50.0))])
def test_the_noise_and_fov_sweeps_name_the_model_of_each_level(sweep, levels):
    grid = specs.ConditionGrid(sensitivities=(0.01,), trials=1)
    for base in ("", "perception: {detector: projection}"):
        for spec in getattr(grid, sweep)(levels):
            scenario = specs.build_scenario(spec, base, check_files=False)
            assert observation_model_file(scenario.perception) == observation_model_path(learnt_setting(scenario))
