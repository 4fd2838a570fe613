"""The registry of detectors: each detector declared once, in its own
module, and a detector added to the registry alone is valid for a
Scenario, learnt-model checks included, and runs a trial; an unknown name
is refused in one line that names the registered ones."""

import dataclasses as dc
from pathlib import Path

import pytest
from conftest import deterministic_scenario

from gazedrake.perception.detection import projection_detector
from gazedrake.perception.detection import registry as detectors
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.scenario import PerceptionConfig, RepositoryPath, ScenarioError, ValidateScenario
from gazedrake.trial import RunTrial

PERCEPTION = Path(detectors.__file__).parent


@pytest.fixture
def dummy_detector(monkeypatch):
    """The projection detector registered under a new name for the
    test's duration (monkeypatch takes it out again)."""
    kind = dc.replace(projection_detector.DETECTOR, name="dummy",
                      description="the projection detector under another name")
    monkeypatch.setitem(detectors.DETECTORS, kind.name, kind)
    return kind


def _model_learnt_for(detector: str, folder: Path) -> str:
    """The projection detector's committed model, as if learnt with
    ``detector``: the scenario check reads the detector from the file."""
    model = ObservationModel.load(RepositoryPath(PerceptionConfig().projection_model_file))
    renamed = ObservationModel(model.bin_edges, model.means, model.covs, model.counts, model.eye_position,
                               model.metadata, model.shared_fractions,
                               dc.replace(model.setting, detector=detector))
    path = folder / f"observation_model_{detector}.npz"
    renamed.save(path)
    return str(path)


def _fixations(detector: str, model_file: str) -> list:
    scenario = deterministic_scenario(seconds_per_trial=4.0)
    scenario.perception.detector = detector
    scenario.perception.projection_model_file = model_file
    ValidateScenario(scenario)
    return RunTrial(scenario).log.of_kind("fixation")


def test_every_detector_module_is_registered_with_a_model_field_of_the_scenario():
    modules = {path.stem for path in PERCEPTION.glob(f"*{detectors.MODULE_SUFFIX}.py")}
    assert {f"{name}{detectors.MODULE_SUFFIX}" for name in detectors.detector_names()} == modules
    fields = {field.name for field in dc.fields(PerceptionConfig)}
    for kind in detectors.DETECTORS.values():
        assert kind.model_field in fields, kind.name
        assert kind.description and "\n" not in kind.description, kind.name


def test_a_registered_detector_is_valid_for_a_scenario_and_runs_a_trial(dummy_detector, tmp_path):
    """The dummy sees what the detector it wraps sees, fixation for
    fixation, through the registry alone."""
    dummy = _fixations("dummy", _model_learnt_for("dummy", tmp_path))
    wrapped = _fixations("projection", PerceptionConfig().projection_model_file)
    assert len(dummy) > 0
    assert dummy == wrapped


def test_a_registered_detector_needs_a_model_learnt_with_it(dummy_detector):
    scenario = deterministic_scenario()
    scenario.perception.detector = "dummy"
    with pytest.raises(ScenarioError, match="perception.projection_model_file: .* projection detector"):
        ValidateScenario(scenario)


def test_an_unknown_detector_is_refused_in_one_line_naming_the_registered_ones():
    """Also after the dummy was registered: registering does not leak."""
    scenario = deterministic_scenario()
    scenario.perception.detector = "dummy"
    with pytest.raises(ScenarioError) as refused:
        ValidateScenario(scenario, check_files=False)
    with pytest.raises(ValueError) as unknown:
        detectors.detector_kind("dummy")
    for message in (str(refused.value), str(unknown.value)):
        assert "\n" not in message and "dummy" in message
        assert all(name in message for name in detectors.detector_names())
