"""The learnt files a Scenario names: which field names the observation
model of its detector (the detector registry says), the sensor a model
must have been learnt for (``LearntSetting``), where the model of a
setting lives and the command that learns it."""

import dataclasses as dc

from gazedrake.perception.detection.registry import detector_kind
from gazedrake.perception.model.observation_model import LearntSetting
from gazedrake.scenario.schema import CAMERA_FOV_Y_DEG, DEFAULT_IMAGE_SIZE, PerceptionConfig


def observation_model_field(perception: PerceptionConfig) -> str:
    """The ``perception`` field that names the model file learnt with its
    detector (the detector's ``DetectorKind.model_field``)."""
    return detector_kind(perception.detector).model_field


def observation_model_file(perception: PerceptionConfig) -> str:
    """The model file learnt with ``perception``'s detector."""
    return getattr(perception, observation_model_field(perception))


def learnt_setting(scenario) -> LearntSetting:
    """The sensor an observation model must have been learnt for to serve
    ``scenario``: its detector, vertical field of view, resolution and
    observation noise."""
    camera = scenario.camera
    return LearntSetting(scenario.perception.detector, float(camera.focal.y),
                         int(camera.width), int(camera.height),
                         float(scenario.perception.observation_noise))


def observation_model_path(setting: LearntSetting) -> str:
    """Where the model of ``setting`` lives, relative to the repository
    root: the PerceptionConfig default for the default camera and noise,
    ``models/observation_model_<detector>_noise<F>.npz`` for another noise
    with the default camera, else
    ``models/observation_model_<detector>_fov<DEG>[_<W>x<H>]_noise<F>.npz``
    (the resolution only when it is not the default's)."""
    default = LearntSetting(setting.detector, CAMERA_FOV_Y_DEG,
                            *DEFAULT_IMAGE_SIZE, 1.0)
    if setting.matches(default):
        return observation_model_file(PerceptionConfig(detector=setting.detector))
    noise = f"noise{setting.observation_noise:g}"
    size = (setting.image_width, setting.image_height)
    if setting.matches(dc.replace(default,
                                  observation_noise=setting.observation_noise)):
        return f"models/observation_model_{setting.detector}_{noise}.npz"
    camera = f"fov{setting.fov_y_deg:g}" + (
        "" if size == DEFAULT_IMAGE_SIZE else f"_{size[0]}x{size[1]}")
    return f"models/observation_model_{setting.detector}_{camera}_{noise}.npz"


def learn_model_command(setting: LearntSetting, path: str,
                        workers: int = 2) -> list[str]:
    """The command that learns the model of ``setting`` into ``path``."""
    command = ["scripts/learn_observation_model.py", "--detector",
               setting.detector, "--field-of-view", repr(setting.fov_y_deg),
               "--observation-noise", repr(setting.observation_noise)]
    if (setting.image_width, setting.image_height) != DEFAULT_IMAGE_SIZE:
        command += ["--image-size", str(setting.image_width),
                    str(setting.image_height)]
    return command + ["--output", path, "--workers", str(workers)]
