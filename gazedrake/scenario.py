"""The one input of the diagram: a ``Scenario``, loaded from YAML.

Every field has a default that reproduces the paper's set-up (section III:
5-minute trials, a new object every 60 s and after every placement, 1 cm
grasp sensitivity, Table II option times, iCub_SIM camera). A scenario file
names only what it changes; ``LoadScenario`` fills in the rest and checks the
values, so that a bad file gives one line that names the field.

World frame: x forward, y left, z up, origin at the iCub root (the iCub root
frame turned by 180 degrees about z; see ``robot.icub_kinematics``).
"""

import dataclasses as dc
import re
import types
import typing
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load_typed
from pydrake.systems.sensors import CameraConfig

from gazedrake.decision.arbiter import DECISION_TIME_MODES
from gazedrake.decision.goal_values import GOAL_CHOICES
from gazedrake.decision.strategies import STRATEGY_NAMES
from gazedrake.perception.observation_model import LearntSetting, read_learnt_setting
from gazedrake.task_model import OPTION_MEAN_DURATIONS


@dc.dataclass
class TableConfig:
    """The table the robot works at (a box welded to the world)."""

    centre_xy: list[float] = dc.field(default_factory=lambda: [0.27, 0.0])
    """Centre of the table top in the world x-y plane (m). The only place the
    robot knows without looking."""

    top_height: float = 0.0
    """Height of the top surface in the world frame (m). The top's size is
    the model's (``models/table.sdf``)."""


@dc.dataclass
class WorkspaceConfig:
    """Where things are on the table, for the right side; the left side is
    its mirror image in y. The spawn region lies inside the region the right
    palm reaches palm-down (tests/test_arm_ik.py checks it by IK)."""

    spawn_x: list[float] = dc.field(default_factory=lambda: [0.22, 0.30])
    """Range of x where new objects appear (m)."""

    spawn_y: list[float] = dc.field(default_factory=lambda: [-0.16, -0.04])
    """Range of y where new objects appear on the right side (m)."""

    container_xy: list[float] = dc.field(
        default_factory=lambda: [0.24, -0.24])
    """Centre of the right container (m)."""

    rest_xy: list[float] = dc.field(default_factory=lambda: [0.16, -0.24])
    """Where moveToTable takes the right palm (m): beside the container on
    the robot's side of it, 8 cm up, where the arm hides neither the spawn
    region nor the container from the eye (over the spawn region it hid
    new objects for 20-30 s; tests/test_setup_premises.py renders it)."""

    min_object_spacing: float = 0.06
    """Smallest distance between a new object and any object on the table
    (m). A spawn region with no such spot is full: the new object goes to
    the other side's, and when both are full (about four objects each) the
    spawn is skipped and logged as ``spawn_skipped``, so objects never
    overlap."""


@dc.dataclass
class TaskConfig:
    """The pick-and-place task and its magnet grasp."""

    grasp_sensitivity: float = 0.01
    """Largest palm-to-object offset in the table plane at which the magnet
    grasp holds, and at which reaching options count as successful (m). The
    paper runs 0.01 and 0.02."""

    spawn_period: float = 60.0
    """A new object appears every this many seconds (s)."""

    initial_objects: int = 2
    """Objects on the table at time zero."""

    max_objects: int = 80
    """Size of the object pool: the most objects in play (on the table or
    in a hand) at once. Placed objects' slots are reused, so this bounds
    what is on the table, not what a trial can spawn; a trial long enough
    to have more in play (one more per ``spawn_period``) gets a larger
    pool. A spawn the pool cannot serve (dropped objects keep their slots)
    is logged as ``spawn_skipped`` and counted in the summary, as is one
    for which neither spawn region has room (``min_object_spacing``)."""

    seconds_per_trial: float = 300.0
    """Length of one trial on the simulator clock (s)."""

    working_arms: list[str] = dc.field(
        default_factory=lambda: ["right", "left"])
    """The arms at work: both (the paper's task), or one ("right" or
    "left") for the single-arm task of one motor system with several
    goals: the other arm rests beside the table all trial (its policy
    always waits, and the gaze strategies serve it nothing) and new
    objects appear only on the working arm's side."""


@dc.dataclass
class ArmConfig:
    """The option controllers of both arms (Table II)."""

    option_mean_durations: list[float] = dc.field(
        default_factory=lambda: OPTION_MEAN_DURATIONS.tolist())
    """Mean durations of moveToObject, moveToTable, moveToContainer,
    graspObject and releaseObject (s, Table II)."""

    duration_spread: float = 0.1
    """Relative spread of option durations: each is the mean times a
    log-normal factor with this sigma and unit mean."""

    reach_error_std: float = 0.003
    """Standard deviation per axis of the palm's error in the table plane at
    the end of a move (m); about 0.5 cm mean radial error with the default
    as the iCub controllers have."""

    hover_offset: list[float] = dc.field(
        default_factory=lambda: [0.0, -0.05, 0.06])
    """Where moveToObject leaves the right palm, from the object's centre
    (m; the left arm's is mirrored): 6 cm up and 5 cm to the outside, so
    that the hand does not hide the object from the eye (directly above,
    it hides up to 97% of it)."""

    grasp_height: float = 0.03
    """Palm height above an object's centre for graspObject (m)."""

    release_height: float = 0.08
    """Palm height above the table for moveToContainer and moveToTable (m)."""

    retarget_distance: float = 0.002
    """A move re-plans when its goal moves further than this (m)."""


@dc.dataclass
class GazeConfig:
    """The gaze controller (iKinGazeCtrl trajectory times)."""

    eyes_time: float = 0.25
    """Duration of the eyes' min-jerk move (s)."""

    neck_time: float = 0.75
    """Duration of the neck's min-jerk move (s); the gaze is settled and the
    image is read when both have finished."""

    min_fixation_time: float = 0.3
    """Shortest time from one fixation command to reading its image (s):
    the eyes' saccade, the image transfer and the detection. A fixation of
    the point already fixated costs this much and no more."""


@dc.dataclass
class ArbiterConfig:
    """The gaze arbiter."""

    strategy: str = "reward"
    """Gaze strategy by name: "reward" (the paper's, eqs. 4-8),
    "reward_horizon" (its value over both arms' next two decisions,
    without the winner's curse), "random"
    and "round_robin" (its baselines), "uncertainty", "reward_uncertainty",
    "full_information", "sprague_ballard" (Sprague and Ballard's expected
    loss per goal), "static" (always the table centre), or
    "arm_targets" (scripted: each arm's target in turn)."""

    decision_time: str = "measured"
    """What a decision costs on the simulator clock: "measured" (the
    wall-clock time of the strategy's computation, as in the paper),
    "fixed" (``fixed_decision_time``), "zero", or "paper" (the paper's
    figures, section III: ``paper_decision_time`` for the strategies that
    weigh imagined observations, nothing for the baselines)."""

    fixed_decision_time: float = 0.0
    """Seconds charged per decision when ``decision_time`` is "fixed"."""

    paper_decision_time: float = 0.5
    """Seconds charged per decision of a deliberating strategy (reward and
    its variants) when ``decision_time`` is "paper": the paper's "0.5
    seconds or more"; the baselines are charged nothing."""

    n_imaginary_observations: int = 20
    """Imaginary observations per candidate fixation (eq. 8)."""

    sprague_ballard_fixation_time: float = 0.3
    """Sprague and Ballard's fixed fixation duration (s; their model's
    300 ms): a look of the "sprague_ballard" strategy holds the eyes on
    the current fixation at least this long after its image is read, as
    a decision time, before the next gaze shift starts (0 to 10 s; the
    longer of this and the decision-time mode's charge)."""


@dc.dataclass
class PerceptionConfig:
    """How the robot knows where things are."""

    mode: str = "particle_filter"
    """"particle_filter" (the paper's visual memory fed by the camera) or
    "oracle" (ground truth: gaze cannot matter; the upper bound)."""

    observation_noise: float = 1.0
    """Scales every triangulation noise source together: 0 = noiseless
    geometry, 1 = the default noise (``perception.triangulation``)."""

    min_visible_fraction: float = 0.5
    """An object blob with less than this fraction of the pixels a whole
    object would have is not used: an arm hides part of it (or the image
    border cuts it) and its centroid is biased (up to 2 cm measured)."""

    n_particles: int = 500
    """Particles per entity."""

    diffusion_std: float = 0.01
    """Std of the noise added to an entity unseen for ``unseen_interval``
    (m; the paper's 1.0 cm)."""

    unseen_interval: float = 3.0
    """Seconds unseen after which (and every further such interval) the
    diffusion is added (the paper's 3 s)."""

    detector: str = "rendered"
    """How a fixation's image is read: "rendered" (the camera's label
    image, blobs cut by the border and by the arms) or "projection" (the
    paper's own: the true entity centres projected, with the same border
    and arm cuts computed, no rendering; much faster)."""

    model_file: str = "models/observation_model_v2.npz"
    """The observation model learnt with the rendered detector, relative
    to the repository root."""

    projection_model_file: str = "models/observation_model_projection_v2.npz"
    """The observation model learnt with the projection detector."""

    def observation_model_file(self) -> str:
        """The model file learnt with this scenario's detector."""
        return (self.projection_model_file if self.detector == "projection"
                else self.model_file)


@dc.dataclass
class PolicyConfig:
    """How each arm picks its next option."""

    name: str = "qmdp"
    """"qmdp" (the paper's Q-MDP choice over the belief, eqs. 2-3) or
    "scripted" (the fixed pick-and-place sequence)."""

    q_file: str = "models/arm_policy.npz"
    """The arm's learnt Q-values (``scripts/learn_policy.py``), relative to
    the repository root."""

    goal_choice: str = "nearest"
    """Which object on its side an arm moves to: "nearest" (the estimate
    nearest the palm, the paper's task) or "value" (the goal of largest
    expected discounted return under its belief: Q-MDP's value of the
    grasp it leads to, discounted over the move; ``decision.goal_values``).
    The gaze strategies predict the arm's next goal by the same rule."""

    calibration_grasps: bool = False
    """A calibration device, not a strategy: true makes an arm grasp
    whenever its hand is over an object, whatever its belief predicts
    (``control.calibration_policy``), so that the beliefs' low-confidence
    predictions get tested (``benchmarks/calibration.py``)."""


CAMERA_FOV_Y_DEG = 38.6
"""Vertical field of view of the right eye (deg): the iCub Gazebo model's
camera (icub-models visuomanip: 50 degrees horizontal at 320x240, fx = fy =
343.12). The paper gives none; its premise (section I-A: "not all different
motor systems can be assisted by a single fixation") holds at this value
and not at iCub_SIM's 50 degrees vertical, where a fixation near the table
centre sees both arms' spawn regions whole and part of both containers
(tests/test_setup_premises.py)."""


_DEFAULT_IMAGE_SIZE = (320, 240)
"""The iCub right eye's image (width, height) in pixels."""


def _default_camera() -> CameraConfig:
    """The iCub (Gazebo model) right-eye camera: 320x240, 38.6 degrees
    vertical (``CAMERA_FOV_Y_DEG``)."""
    return CameraConfig(
        name="right_eye", width=_DEFAULT_IMAGE_SIZE[0],
        height=_DEFAULT_IMAGE_SIZE[1],
        focal=CameraConfig.FovDegrees(y=CAMERA_FOV_Y_DEG),
        clipping_near=0.04, clipping_far=10.0,
        X_PB=Transform(base_frame="humanoid::right_eye_camera"),
        renderer_name="vtk", renderer_class="RenderEngineVtk",
        rgb=True, label=True, depth=False)


@dc.dataclass
class ReplayConfig:
    """The Meshcat replay."""

    frames_per_second: float = 10.0
    """Frames per simulated second in the recorded replay."""


@dc.dataclass
class Scenario:
    """Everything that defines one trial and the diagram that runs it."""

    random_seed: int = 0
    """Seeds every random draw of the trial (spawns, option durations, reach
    errors, observation noise, strategies)."""

    table: TableConfig = dc.field(default_factory=TableConfig)
    workspace: WorkspaceConfig = dc.field(default_factory=WorkspaceConfig)
    task: TaskConfig = dc.field(default_factory=TaskConfig)
    arms: ArmConfig = dc.field(default_factory=ArmConfig)
    gaze: GazeConfig = dc.field(default_factory=GazeConfig)
    arbiter: ArbiterConfig = dc.field(default_factory=ArbiterConfig)
    perception: PerceptionConfig = dc.field(default_factory=PerceptionConfig)
    policy: PolicyConfig = dc.field(default_factory=PolicyConfig)
    camera: CameraConfig = dc.field(default_factory=_default_camera)
    replay: ReplayConfig = dc.field(default_factory=ReplayConfig)


PERCEPTION_MODES = ("particle_filter", "oracle")
POLICY_NAMES = ("qmdp", "scripted")


class ScenarioError(ValueError):
    """A scenario file or value that cannot be used; the message is one
    line naming the field."""


TABLE_HEIGHT_RANGE = (-0.05, 0.03)
"""Table heights (m) at which every workspace goal of the default scenario
is reached palm-down by IK (``tests/test_arm_ik.py``'s goals; checked at
-0.1, -0.05, -0.03, 0.03, 0.05: reached from -0.05 to 0.03 only)."""

MAX_TRIAL_SECONDS = 86400.0
"""The longest trial accepted: one simulated day."""

MAX_REPLAY_FPS = 100.0
"""The iCub controllers' 10 ms period, the finest motion worth a frame."""

MAX_CAMERA_PIXELS = 4096 * 4096

BASE_MEMORY_MB = 320.0
MEMORY_MB_PER_POOL_OBJECT = 0.55
BYTES_PER_IMAGINED_PARTICLE = 32.0
"""Memory model of one trial process, measured with 15 s trials (peak RSS,
``resource.getrusage``): 310 MB with the defaults, 479 MB with a pool of
400 objects, and about 32 bytes per particle and imaginary observation of
every remembered entity in the gaze values' working arrays."""


def _check_positive(name, value, allow_zero=False):
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = "non-negative" if allow_zero else "positive"
        raise ScenarioError(f"{name} must be {bound}, got {value}")


def _check_between(name, value, low, high, unit=""):
    if not (np.isfinite(value) and low <= value <= high):
        raise ScenarioError(f"{name} must be in [{low:g}, {high:g}]{unit}, "
                            f"got {value}")


def _check_choice(name, value, choices):
    if value not in choices:
        raise ScenarioError(f"{name} must be one of {', '.join(choices)}; "
                            f"got {value!r}")


def _check_vector(name, values, size):
    if len(values) != size:
        raise ScenarioError(f"{name} needs {size} values, got {values}")
    if not np.all(np.isfinite(values)):
        raise ScenarioError(f"{name} must be finite, got {values}")


def _check_range(name, values):
    _check_vector(name, values, 2)
    if not values[0] <= values[1]:
        raise ScenarioError(f"{name} must be [low, high], got {values}")


def _check_task(scenario):
    task = scenario.task
    _check_positive("task.grasp_sensitivity", task.grasp_sensitivity)
    shortest = min(scenario.arms.option_mean_durations)
    if not (np.isfinite(task.spawn_period) and task.spawn_period >= shortest):
        raise ScenarioError(
            f"task.spawn_period must be at least the shortest option "
            f"({shortest:g} s): faster spawns flood the table; got "
            f"{task.spawn_period}")
    _check_between("task.seconds_per_trial", task.seconds_per_trial, 0.0,
                   MAX_TRIAL_SECONDS, " s")
    _check_positive("task.max_objects", task.max_objects)
    arms = task.working_arms
    if not arms or len(set(arms)) != len(arms) or not set(arms) <= {
            "right", "left"}:
        raise ScenarioError("task.working_arms must be [right, left], "
                            f"[right] or [left]; got {arms}")
    if not 0 <= task.initial_objects <= task.max_objects:
        raise ScenarioError("task.initial_objects must be in "
                            f"[0, task.max_objects], got "
                            f"{task.initial_objects}")


def _check_timing(scenario):
    gaze = scenario.gaze
    _check_positive("gaze.eyes_time", gaze.eyes_time)
    _check_positive("gaze.neck_time", gaze.neck_time)
    _check_positive("gaze.min_fixation_time", gaze.min_fixation_time, True)
    _check_between("replay.frames_per_second",
                   scenario.replay.frames_per_second, 0.1,
                   MAX_REPLAY_FPS, " (more makes the replay huge)")


def _check_arms(scenario):
    arms = scenario.arms
    _check_positive("arms.duration_spread", arms.duration_spread, True)
    _check_positive("arms.reach_error_std", arms.reach_error_std, True)
    _check_vector("arms.option_mean_durations", arms.option_mean_durations, 5)
    for value in arms.option_mean_durations:
        _check_positive("arms.option_mean_durations", value)
    _check_vector("arms.hover_offset", arms.hover_offset, 3)
    _check_positive("arms.grasp_height", arms.grasp_height)
    _check_positive("arms.release_height", arms.release_height)
    _check_positive("arms.retarget_distance", arms.retarget_distance, True)


def _table_bounds(scenario) -> np.ndarray:
    from gazedrake.world.scene import table_bounds
    return table_bounds(scenario)


def _check_on_table(name, xy_right, bounds, margin=0.0):
    """``xy_right`` and its mirror image lie on the table top."""
    for y in (xy_right[1], -xy_right[1]):
        if not (bounds[0, 0] + margin <= xy_right[0] <= bounds[0, 1] - margin
                and bounds[1, 0] + margin <= y <= bounds[1, 1] - margin):
            raise ScenarioError(
                f"{name} {list(xy_right)} (or its mirror image) is off the "
                f"table (x {bounds[0].round(3).tolist()}, y "
                f"{bounds[1].round(3).tolist()})")


def _check_workspace(scenario):
    from gazedrake.world.scene_models import OBJECT_RADIUS
    table, workspace = scenario.table, scenario.workspace
    _check_vector("table.centre_xy", table.centre_xy, 2)
    _check_between("table.top_height", table.top_height,
                   *TABLE_HEIGHT_RANGE, " m (where the arms reach)")
    _check_range("workspace.spawn_x", workspace.spawn_x)
    _check_range("workspace.spawn_y", workspace.spawn_y)
    _check_vector("workspace.container_xy", workspace.container_xy, 2)
    _check_vector("workspace.rest_xy", workspace.rest_xy, 2)
    bounds = _table_bounds(scenario)
    for x in workspace.spawn_x:
        for y in workspace.spawn_y:
            _check_on_table("workspace.spawn_x/spawn_y corner", [x, y],
                            bounds, OBJECT_RADIUS)
    _check_on_table("workspace.container_xy", workspace.container_xy, bounds)
    _check_on_table("workspace.rest_xy", workspace.rest_xy, bounds)
    diagonal = np.hypot(np.ptp(workspace.spawn_x), np.ptp(workspace.spawn_y))
    _check_between("workspace.min_object_spacing",
                   workspace.min_object_spacing, 0.0, round(diagonal, 4),
                   " m (at most the spawn region's diagonal)")


def _check_camera(camera):
    for name in ("width", "height"):
        if not 0 < getattr(camera, name) <= 4096:
            raise ScenarioError(f"camera.{name} must be in [1, 4096], got "
                                f"{getattr(camera, name)}")
    if not isinstance(camera.focal, CameraConfig.FovDegrees):
        raise ScenarioError("camera.focal must be !FovDegrees (the gaze "
                            "strategies read the field of view in degrees)")
    for axis in ("x", "y"):
        value = getattr(camera.focal, axis)
        if value is not None and not (np.isfinite(value)
                                      and 0 < value < 180):
            raise ScenarioError(f"camera.focal.{axis} must be in (0, 180) "
                                f"degrees, got {value}")
    if camera.focal.y is None:
        raise ScenarioError("camera.focal.y is needed (degrees)")
    _check_positive("camera.clipping_near", camera.clipping_near)
    if not camera.clipping_far > camera.clipping_near:
        raise ScenarioError("camera.clipping_far must be beyond "
                            f"camera.clipping_near, got {camera.clipping_far}")
    _check_positive("camera.fps", camera.fps)


def _check_decisions(scenario):
    _check_choice("arbiter.decision_time", scenario.arbiter.decision_time,
                  DECISION_TIME_MODES)
    _check_positive("arbiter.fixed_decision_time",
                    scenario.arbiter.fixed_decision_time, True)
    _check_positive("arbiter.paper_decision_time",
                    scenario.arbiter.paper_decision_time, True)
    _check_choice("arbiter.strategy", scenario.arbiter.strategy,
                  STRATEGY_NAMES)
    _check_choice("perception.mode", scenario.perception.mode,
                  PERCEPTION_MODES)
    _check_choice("policy.name", scenario.policy.name, POLICY_NAMES)
    _check_choice("policy.goal_choice", scenario.policy.goal_choice,
                  GOAL_CHOICES)
    _check_between("arbiter.sprague_ballard_fixation_time",
                   scenario.arbiter.sprague_ballard_fixation_time, 0.0, 10.0,
                   " s")
    _check_positive("arbiter.n_imaginary_observations",
                    scenario.arbiter.n_imaginary_observations)


def _check_perception(scenario):
    _check_choice("perception.detector", scenario.perception.detector,
                  ("rendered", "projection"))
    perception = scenario.perception
    _check_positive("perception.observation_noise",
                    perception.observation_noise, True)
    _check_positive("perception.n_particles", perception.n_particles)
    _check_between("perception.min_visible_fraction",
                   perception.min_visible_fraction, 0.0, 1.0)
    _check_positive("perception.diffusion_std", perception.diffusion_std,
                    True)
    _check_positive("perception.unseen_interval", perception.unseen_interval)


def estimated_memory_mb(scenario) -> float:
    """Upper estimate of one trial's peak memory (MB): the process and
    scene, the object pool, and the gaze values' particle arrays as if
    every pool object were remembered at once."""
    from gazedrake.world.scene import object_pool_size
    task, perception = scenario.task, scenario.perception
    pool = object_pool_size(task)
    imagined = ((pool + 2) * perception.n_particles
                * scenario.arbiter.n_imaginary_observations
                * BYTES_PER_IMAGINED_PARTICLE / 2**20)
    return BASE_MEMORY_MB + MEMORY_MB_PER_POOL_OBJECT * pool + imagined


def available_memory_mb() -> float | None:
    """MemAvailable of /proc/meminfo (MB); None where it is unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def _check_memory(scenario):
    from gazedrake.world.scene import object_pool_size
    needed, available = estimated_memory_mb(scenario), available_memory_mb()
    if available is not None and needed > available:
        raise ScenarioError(
            f"perception.n_particles {scenario.perception.n_particles} and "
            f"a pool of {object_pool_size(scenario.task)} objects "
            "(task.max_objects, or what the trial's length needs) would "
            "need about "
            f"{needed / 1024:.1f} GB, more than the {available / 1024:.1f} "
            "GB available")


def _check_files(scenario):
    """The learnt files the diagram will load exist, and the observation
    model was learnt for this scenario's sensor."""
    strategy, perception = scenario.arbiter.strategy, scenario.perception
    needs_model = (perception.mode == "particle_filter"
                   or strategy != "arm_targets")
    needs_q = scenario.policy.name == "qmdp" or strategy != "arm_targets"
    model_field = ("perception.projection_model_file"
                   if perception.detector == "projection"
                   else "perception.model_file")
    for name, relative, needed in (
            (model_field, perception.observation_model_file(), needs_model),
            ("policy.q_file", scenario.policy.q_file, needs_q)):
        if needed and not RepositoryPath(relative).is_file():
            raise ScenarioError(f"{name}: no file {RepositoryPath(relative)}")
    if needs_model:
        _check_model_setting(scenario, model_field)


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
                            *_DEFAULT_IMAGE_SIZE, 1.0)
    if setting.matches(default):
        perception = PerceptionConfig(detector=setting.detector)
        return perception.observation_model_file()
    noise = f"noise{setting.observation_noise:g}"
    size = (setting.image_width, setting.image_height)
    if setting.matches(dc.replace(default,
                                  observation_noise=setting.observation_noise)):
        return f"models/observation_model_{setting.detector}_{noise}.npz"
    camera = f"fov{setting.fov_y_deg:g}" + (
        "" if size == _DEFAULT_IMAGE_SIZE else f"_{size[0]}x{size[1]}")
    return f"models/observation_model_{setting.detector}_{camera}_{noise}.npz"


def learn_model_command(setting: LearntSetting, path: str,
                        workers: int = 2) -> list[str]:
    """The command that learns the model of ``setting`` into ``path``."""
    command = ["scripts/learn_observation_model.py", "--detector",
               setting.detector, "--field-of-view", repr(setting.fov_y_deg),
               "--observation-noise", repr(setting.observation_noise)]
    if (setting.image_width, setting.image_height) != _DEFAULT_IMAGE_SIZE:
        command += ["--image-size", str(setting.image_width),
                    str(setting.image_height)]
    return command + ["--output", path, "--workers", str(workers)]


def _check_model_setting(scenario, model_field):
    """Refuses an observation model learnt for another sensor, in one line
    naming both settings and the command that learns the right one."""
    relative = scenario.perception.observation_model_file()
    stored = read_learnt_setting(RepositoryPath(relative))
    needed = learnt_setting(scenario)
    if stored is not None and stored.matches(needed):
        return
    learnt = ("records no setting" if stored is None
              else f"was learnt for {stored.describe()}")
    command = " ".join(["python"] + learn_model_command(
        needed, observation_model_path(needed)))
    raise ScenarioError(
        f"{model_field}: {relative} {learnt}, the scenario has "
        f"{needed.describe()}; learn its model with: {command}")


def ValidateScenario(scenario: Scenario, *, check_files=True) -> Scenario:
    """Checks the values a YAML schema cannot (ranges, lengths, places on
    the table, the memory a trial would need, the learnt files); returns
    the scenario. ``check_files=False`` for the tools that make them."""
    if not 0 <= scenario.random_seed < 2**63:
        raise ScenarioError("random_seed must be in [0, 2**63), got "
                            f"{scenario.random_seed}")
    _check_arms(scenario)
    _check_task(scenario)
    _check_timing(scenario)
    _check_decisions(scenario)
    _check_perception(scenario)
    _check_workspace(scenario)
    _check_camera(scenario.camera)
    _check_memory(scenario)
    if check_files:
        _check_files(scenario)
    return scenario


def LoadScenario(*, filename=None, data=None, check_files=True) -> Scenario:
    """Loads a scenario from a YAML file and/or string (the string applies
    on top of the file), validates it, and raises ``ScenarioError`` with a
    one-line message that names the field on any problem."""
    scenario = Scenario()
    sources = [(str(filename), _read_scenario_file(filename))] \
        if filename else []
    sources += [("override", data)] if data else []
    for label, text in sources:
        raw = _parse_yaml(text, label)
        _check_fields(raw, Scenario, "")
        try:
            scenario = yaml_load_typed(schema=Scenario, defaults=scenario,
                                       data=yaml_dump(raw))
        except (RuntimeError, TypeError, ValueError,
                yaml.YAMLError) as error:
            raise ScenarioError(f"{label}: {_one_line(error)}") from error
    return ValidateScenario(scenario, check_files=check_files)


def _read_scenario_file(filename) -> str:
    path = Path(filename)
    if path.is_dir():
        raise ScenarioError(f"scenario {path} is a directory, not a file")
    try:
        raw = path.read_bytes()
    except FileNotFoundError as error:
        raise ScenarioError(f"no scenario file {path}") from error
    except OSError as error:
        raise ScenarioError(f"cannot read scenario {path}: "
                            f"{error.strerror}") from error
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"scenario {path} is not a UTF-8 text (YAML) "
                            "file") from error
    if "\x00" in text:
        raise ScenarioError(f"scenario {path} is not a text (YAML) file")
    return text


class _ScenarioYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with Drake's variant tags (as ``_tag``), YAML
    1.2 floats (``1.0e6``, ``1e-3``; YAML 1.1 wants a signed exponent and a
    dot) and duplicate keys refused."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise ScenarioError(
                    f"duplicate key {key!r} (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _construct_tagged(loader, tag, node):
    result = loader.construct_mapping(node)
    result["_tag"] = tag
    return result


_ScenarioYamlLoader.add_multi_constructor("", _construct_tagged)
_ScenarioYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _parse_yaml(text: str, label: str) -> dict:
    """The raw mapping of a scenario text; one-line errors."""
    try:
        raw = yaml.load(text, Loader=_ScenarioYamlLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f" (line {mark.line + 1})" if mark else ""
        raise ScenarioError(f"{label}: not valid YAML{where}: "
                            f"{error.problem}") from error
    except yaml.YAMLError as error:
        raise ScenarioError(f"{label}: not valid YAML: "
                            f"{_one_line(error)}") from error
    except ScenarioError as error:
        raise ScenarioError(f"{label}: {error}") from error
    if raw is None:
        raise ScenarioError(f"{label} is empty: a scenario names at least "
                            "one field (an empty mapping {} takes every "
                            "default)")
    if not isinstance(raw, dict):
        raise ScenarioError(f"{label} must be a mapping of fields, got "
                            f"{type(raw).__name__}")
    return {k: v for k, v in raw.items()
            if not (isinstance(k, str) and k.startswith("_"))}


_PLAIN_TYPES = {float: (int, float), int: (int,), str: (str,),
                bool: (bool,)}


def _schema_fields(schema) -> dict | None:
    """Field name -> type of a dataclass or a pybind11 serializable class
    (``CameraConfig``), None for anything else."""
    if dc.is_dataclass(schema):
        return {f.name: f.type for f in dc.fields(schema)}
    if hasattr(schema, "__fields__"):
        return {f.name: f.type for f in schema.__fields__}
    return None


def _unwrap(kind, value):
    """The type a raw value must match: an Optional's inner type, or the
    member of a variant named by the value's tag."""
    members = typing.get_args(kind) if typing.get_origin(kind) in (
        typing.Union, types.UnionType) else ()
    if not members:
        return kind
    if isinstance(value, dict) and "_tag" in value:
        for member in members:
            if value["_tag"].lstrip("!") == getattr(member, "__name__", ""):
                return member
    options = [m for m in members if m is not type(None)]
    return options[0] if len(options) == 1 else None


def _check_fields(raw, schema, path):
    """Names the first unknown key or wrongly typed value of ``raw``
    against the ``schema`` class, nested ones included (Drake's own
    message omits the path)."""
    fields = _schema_fields(schema)
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path.rstrip('.') or 'scenario'} must be a "
                            f"mapping, got {raw!r}")
    for key, value in raw.items():
        name = f"{path}{key}"
        if key == "_tag":
            continue
        if key not in fields:
            raise ScenarioError(f"unknown field {name}")
        kind = _unwrap(fields[key], value)
        if value is None or kind is None:
            continue
        if _schema_fields(kind) is not None and kind is not Transform:
            _check_fields(value, kind, name + ".")
        elif kind in _PLAIN_TYPES and (
                isinstance(value, bool) and kind is not bool
                or not isinstance(value, _PLAIN_TYPES[kind])):
            raise ScenarioError(f"{name} must be {kind.__name__}, got "
                                f"{value!r}")
        elif kind == list[float] and not (
                isinstance(value, list) and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool)
                    for v in value)):
            raise ScenarioError(f"{name} must be a list of numbers, got "
                                f"{value!r}")


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())


def ScenarioToYaml(scenario: Scenario) -> str:
    """The scenario as YAML, every field written out (for logs and data
    files that must record what made them)."""
    return yaml_dump_typed(scenario)


REPOSITORY_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIO_FILE = REPOSITORY_ROOT / "scenarios" / "paper.yaml"


def RepositoryPath(relative: str) -> Path:
    """A Scenario's file path (relative to the repository root)."""
    return REPOSITORY_ROOT / relative
