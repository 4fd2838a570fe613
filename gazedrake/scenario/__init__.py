"""The one input of the diagram: a ``Scenario``, loaded from YAML.

Every field has a default that reproduces the paper's set-up (section III:
5-minute trials, a new object every 60 s and after every placement, 1 cm
grasp sensitivity, Table II option times, iCub_SIM camera). A scenario file
names only what it changes; ``LoadScenario`` fills in the rest and checks the
values, so that a bad file gives one line that names the field.

By concern: ``schema`` (the sections, their defaults and physical ranges:
plain data), ``learnt_files`` (the learnt files a scenario names and the
command that learns one), ``validation`` (``ValidateScenario``: ranges,
names against the registries, places on the table, memory, learnt files)
and ``loading``
(``LoadScenario`` through Drake's ``yaml_load_typed``, and
``ScenarioToYaml``). This package exports what the rest of the project
uses, and the decision-time modes a scenario may give (the strategies it
may name are ``decision.strategies.strategy_names()``).
"""

from gazedrake.decision.decision_time import DECISION_TIME_MODES
from gazedrake.perception.model.observation_model import LearntSetting
from gazedrake.repository import REPOSITORY_ROOT, RepositoryPath
from gazedrake.scenario.learnt_files import (
    learn_model_command,
    learnt_setting,
    observation_model_field,
    observation_model_file,
    observation_model_path,
)
from gazedrake.scenario.loading import MAX_SCENARIO_BYTES, LoadScenario, ScenarioToYaml
from gazedrake.scenario.schema import (
    CAMERA_FOV_Y_DEG,
    DEFAULT_SCENARIO_FILE,
    MAX_OBSERVATION_NOISE,
    MAX_TRIAL_SECONDS,
    PERCEPTION_MODES,
    POLICY_NAMES,
    ArbiterConfig,
    ArmConfig,
    GazeConfig,
    PerceptionConfig,
    PolicyConfig,
    ReplayConfig,
    Scenario,
    ScenarioError,
    TableConfig,
    TaskConfig,
    WorkspaceConfig,
    field_range,
)
from gazedrake.scenario.validation import ValidateScenario, available_memory_mb, estimated_memory_mb

__all__ = [
    "CAMERA_FOV_Y_DEG", "DECISION_TIME_MODES", "DEFAULT_SCENARIO_FILE",
    "MAX_OBSERVATION_NOISE", "MAX_SCENARIO_BYTES", "MAX_TRIAL_SECONDS",
    "PERCEPTION_MODES", "POLICY_NAMES", "REPOSITORY_ROOT",
    "ArbiterConfig", "ArmConfig", "GazeConfig", "LearntSetting",
    "LoadScenario", "PerceptionConfig", "PolicyConfig", "ReplayConfig",
    "RepositoryPath", "Scenario", "ScenarioError", "ScenarioToYaml",
    "TableConfig", "TaskConfig", "ValidateScenario", "WorkspaceConfig",
    "available_memory_mb", "estimated_memory_mb", "field_range",
    "learn_model_command", "learnt_setting", "observation_model_field",
    "observation_model_file", "observation_model_path",
]
