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
from gazedrake.decision.strategies import STRATEGY_NAMES
from gazedrake.perception.observation_model import LearntSetting, read_learnt_setting
from gazedrake.task_model import OPTION_MEAN_DURATIONS

MAX_TRIAL_SECONDS = 86400.0
"""The longest trial accepted: one simulated day."""

MAX_OBSERVATION_NOISE = 10.0
"""The largest ``perception.observation_noise``: ten times the default
noise puts the centroid noise at 200 px at the image corner, most of a
320-pixel image."""


def _range(low, high, unit: str) -> dict:
    """A field's physical range (``low`` to ``high`` in ``unit``, a list
    field's every item), as dataclass field metadata; ``ValidateScenario``
    refuses a value outside it. The field's docstring gives the reason."""
    return {"range": (low, high, unit)}


@dc.dataclass
class TableConfig:
    """The table the robot works at (a box welded to the world)."""

    centre_xy: list[float] = dc.field(default_factory=lambda: [0.27, 0.0],
                                      metadata=_range(-1.0, 1.0, "m"))
    """Centre of the table top in the world x-y plane (m). The only place the
    robot knows without looking. Range -1 to 1 m: the palms reach about
    0.45 m from the shoulders; a table farther is out of every reach (what
    lies on it is checked by IK, see ``robot.workspace_reach``)."""

    top_height: float = dc.field(default=0.0,
                                 metadata=_range(-0.05, 0.03, "m"))
    """Height of the top surface in the world frame (m). The top's size is
    the model's (``models/table.sdf``). Range -5 to 3 cm, a coarse bound:
    whether the palms reach every goal of the scenario's workspace at its
    height is checked by IK before a trial (``workspace_reach``; with the
    default workspace, -6 to 2 cm are reached, 2.5 cm is not)."""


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
    overlap. Range: from an object's diameter (4 cm; closer, two objects
    would overlap) to the spawn region's diagonal (farther, a region holds
    one object)."""


@dc.dataclass
class TaskConfig:
    """The pick-and-place task and its magnet grasp."""

    grasp_sensitivity: float = dc.field(default=0.01,
                                        metadata=_range(0.0005, 0.04, "m"))
    """Largest palm-to-object offset in the table plane at which the magnet
    grasp holds, and at which reaching options count as successful (m). The
    paper runs 0.01 and 0.02. Range 0.5 mm to 4 cm: from a sixth of the
    arm's 3 mm reach error (the map runs 0.5 cm) to the objects' 4 cm
    diameter (a magnet that held farther would hold the air beside an
    object)."""

    spawn_period: float = dc.field(default=60.0,
                                   metadata=_range(0.0, MAX_TRIAL_SECONDS, "s"))
    """A new object appears every this many seconds (s). Range: from the
    shortest option's mean duration (faster spawns flood the table before
    an arm can act) to a day (``MAX_TRIAL_SECONDS``: longer never spawns)."""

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

    seconds_per_trial: float = dc.field(default=300.0,
                                        metadata=_range(0.0, MAX_TRIAL_SECONDS, "s"))
    """Length of one trial on the simulator clock (s). Range 0 s to a day
    (``MAX_TRIAL_SECONDS``; the paper's trials are 300 s)."""


@dc.dataclass
class ArmConfig:
    """The option controllers of both arms (Table II)."""

    option_mean_durations: list[float] = dc.field(
        default_factory=lambda: OPTION_MEAN_DURATIONS.tolist(),
        metadata=_range(0.1, 60.0, "s"))
    """Mean durations of moveToObject, moveToTable, moveToContainer,
    graspObject and releaseObject (s, Table II). Range 0.1 s to a minute
    each: Table II's are 1 to 3.3 s; no arm move of the iCub is faster than
    its controllers' 0.1 s trajectories, and one of a minute is no
    reach."""

    duration_spread: float = dc.field(default=0.1,
                                      metadata=_range(0.0, 1.0, ""))
    """Relative spread of option durations: each is the mean times a
    log-normal factor with this sigma and unit mean. Range 0 to 1: a sigma
    of 1 already spreads a 3 s option from 0.4 s to 21 s (95%)."""

    reach_error_std: float = dc.field(default=0.003,
                                      metadata=_range(0.0, 0.01, "m"))
    """Standard deviation per axis of the palm's error in the table plane at
    the end of a move (m); about 0.5 cm mean radial error with the default
    as the iCub controllers have. Range 0 to 1 cm: at 1 cm per axis the
    palm misses a 1 cm sensitivity most times; beyond, it misses the 4 cm
    object itself, and no arm that does is an iCub's."""

    hover_offset: list[float] = dc.field(
        default_factory=lambda: [0.0, -0.05, 0.06],
        metadata=_range(-0.1, 0.15, "m"))
    """Where moveToObject leaves the right palm, from the object's centre
    (m; the left arm's is mirrored): 6 cm up and 5 cm to the outside, so
    that the hand does not hide the object from the eye (directly above,
    it hides up to 97% of it). Range -10 to 15 cm per axis, and at least
    ``grasp_height`` up: graspObject moves the palm from here down onto
    the object in a short move (Table II's 2.9 s), and every hover over the
    spawn regions must be reached palm-down (checked by IK before a
    trial)."""

    grasp_height: float = dc.field(default=0.03,
                                   metadata=_range(0.02, 0.1, "m"))
    """Palm height above an object's centre for graspObject (m). Range 2 to
    10 cm: at the objects' 2 cm radius the palm touches the top; a magnet
    10 cm above holds nothing."""

    release_height: float = dc.field(default=0.08,
                                     metadata=_range(0.04, 0.3, "m"))
    """Palm height above the table for moveToContainer and moveToTable (m).
    Range 4 to 30 cm: above the containers' 3 cm walls with an object held,
    and within the arm's reach over the container and the rest point
    (checked by IK before a trial)."""

    retarget_distance: float = dc.field(default=0.002,
                                        metadata=_range(0.0, 0.02, "m"))
    """A move re-plans when its goal moves further than this (m). Range 0
    to 2 cm: a goal that moved farther than the paper's largest grasp
    sensitivity must be re-planned or the move misses it."""


@dc.dataclass
class GazeConfig:
    """The gaze controller (iKinGazeCtrl trajectory times)."""

    eyes_time: float = dc.field(default=0.25, metadata=_range(0.01, 5.0, "s"))
    """Duration of the eyes' min-jerk move (s). Range 10 ms to 5 s: a human
    saccade takes 20-200 ms; a gaze move of 5 s is longer than any
    option."""

    neck_time: float = dc.field(default=0.75, metadata=_range(0.01, 5.0, "s"))
    """Duration of the neck's min-jerk move (s); the gaze is settled and the
    image is read when both have finished. Range 10 ms to 5 s, as
    ``eyes_time``."""

    min_fixation_time: float = dc.field(default=0.3,
                                        metadata=_range(0.0, 5.0, "s"))
    """Shortest time from one fixation command to reading its image (s):
    the eyes' saccade, the image transfer and the detection. A fixation of
    the point already fixated costs this much and no more. Range 0 to 5 s,
    as ``eyes_time``."""


@dc.dataclass
class ArbiterConfig:
    """The gaze arbiter."""

    strategy: str = "reward"
    """Gaze strategy by name: "reward" (the paper's, eqs. 4-8),
    "reward_horizon" (its value over both arms' next two decisions,
    without the winner's curse), "random"
    and "round_robin" (its baselines), "uncertainty", "reward_uncertainty",
    "full_information", "static" (always the table centre), or
    "arm_targets" (scripted: each arm's target in turn)."""

    decision_time: str = "measured"
    """What a decision costs on the simulator clock: "measured" (the
    wall-clock time of the strategy's computation, as in the paper),
    "fixed" (``fixed_decision_time``), "zero", or "paper" (the paper's
    figures, section III: ``paper_decision_time`` for the strategies that
    weigh imagined observations, nothing for the baselines)."""

    fixed_decision_time: float = dc.field(default=0.0,
                                          metadata=_range(0.0, 60.0, "s"))
    """Seconds charged per decision when ``decision_time`` is "fixed".
    Range 0 s to a minute: a trial of 300 s then holds five decisions;
    longer, the arms wait on a gaze that never comes."""

    paper_decision_time: float = dc.field(default=0.5,
                                          metadata=_range(0.0, 60.0, "s"))
    """Seconds charged per decision of a deliberating strategy (reward and
    its variants) when ``decision_time`` is "paper": the paper's "0.5
    seconds or more"; the baselines are charged nothing. Range 0 s to a
    minute, as ``fixed_decision_time``."""

    n_imaginary_observations: int = dc.field(default=20,
                                             metadata=_range(1, 1000, ""))
    """Imaginary observations per candidate fixation (eq. 8). Range 1 to
    1,000: a decision's cost grows with it, and at 1,000 one takes 50 times
    the default's."""


@dc.dataclass
class PerceptionConfig:
    """How the robot knows where things are."""

    mode: str = "particle_filter"
    """"particle_filter" (the paper's visual memory fed by the camera) or
    "oracle" (ground truth: gaze cannot matter; the upper bound)."""

    observation_noise: float = dc.field(
        default=1.0, metadata=_range(0.0, MAX_OBSERVATION_NOISE, ""))
    """Scales every triangulation noise source together: 0 = noiseless
    geometry, 1 = the default noise (``perception.triangulation``). Range
    0 to ``MAX_OBSERVATION_NOISE``."""

    min_visible_fraction: float = dc.field(default=0.5,
                                           metadata=_range(0.0, 1.0, ""))
    """An object blob with less than this fraction of the pixels a whole
    object would have is not used: an arm hides part of it (or the image
    border cuts it) and its centroid is biased (up to 2 cm measured).
    Range 0 to 1: a fraction."""

    n_particles: int = dc.field(default=500,
                                metadata=_range(1, 1_000_000, ""))
    """Particles per entity. Range 1 to a million; the memory a trial would
    need is checked as well (``estimated_memory_mb``)."""

    diffusion_std: float = dc.field(default=0.01,
                                    metadata=_range(0.0, 0.05, "m"))
    """Std of the noise added to an entity unseen for ``unseen_interval``
    (m; the paper's 1.0 cm). Range 0 to 5 cm: at 5 cm a step a belief
    unseen for a minute already spreads over several spawn regions; at
    10 m (tried) it leaves the table at its first diffusion and the trial
    fails."""

    unseen_interval: float = dc.field(default=3.0,
                                      metadata=_range(0.1, 300.0, "s"))
    """Seconds unseen after which (and every further such interval) the
    diffusion is added (the paper's 3 s). Range 0.1 s to 300 s, the
    paper's trial: unseen for longer is unseen for the whole trial."""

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

    frames_per_second: float = dc.field(default=10.0,
                                        metadata=_range(0.1, 100.0, ""))
    """Frames per simulated second in the recorded replay. Range 0.1 to
    100: a frame every 10 s still shows each option; above 100 (the iCub
    controllers' 10 ms period) the replay grows without showing more."""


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
        raise ScenarioError(f"{name} must be in [{_number(low)}, "
                            f"{_number(high)}]{unit}, got {value}")


def _number(value) -> str:
    """A bound as people write it: 1,000,000 for an int, 0.05 for a float."""
    return f"{value:,}" if isinstance(value, int) else f"{value:g}"


def _check_choice(name, value, choices):
    if value not in choices:
        raise ScenarioError(f"{name} must be one of {', '.join(choices)}; "
                            f"got {_short(value)}")


def _check_vector(name, values, size):
    if len(values) != size:
        raise ScenarioError(f"{name} needs {size} values, got "
                            f"{_short(list(values))}")
    if not np.all(np.isfinite(values)):
        raise ScenarioError(f"{name} must be finite, got {list(values)}")


def _check_range(name, values):
    _check_vector(name, values, 2)
    if not values[0] <= values[1]:
        raise ScenarioError(f"{name} must be [low, high], got {values}")


def _check_task(scenario):
    task = scenario.task
    shortest = min(scenario.arms.option_mean_durations)
    if not (np.isfinite(task.spawn_period) and task.spawn_period >= shortest):
        raise ScenarioError(
            f"task.spawn_period must be at least the shortest option "
            f"({shortest:g} s): faster spawns flood the table; got "
            f"{task.spawn_period}")
    _check_positive("task.max_objects", task.max_objects)
    if not 0 <= task.initial_objects <= task.max_objects:
        raise ScenarioError("task.initial_objects must be in "
                            f"[0, task.max_objects], got "
                            f"{task.initial_objects}")


def _check_arms(scenario):
    """The arms' lists have their lengths, and the hover is above the grasp
    (graspObject moves down onto the object); the ranges are the fields'
    (``_check_field_ranges``)."""
    arms = scenario.arms
    _check_vector("arms.option_mean_durations", arms.option_mean_durations, 5)
    _check_vector("arms.hover_offset", arms.hover_offset, 3)
    if not arms.hover_offset[2] >= arms.grasp_height:
        raise ScenarioError(
            f"arms.hover_offset is {arms.hover_offset[2]:g} m up, below "
            f"arms.grasp_height {arms.grasp_height:g} m: graspObject moves "
            "down from the hover onto the object")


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
    _check_container_place(workspace)
    diagonal = np.hypot(np.ptp(workspace.spawn_x), np.ptp(workspace.spawn_y))
    _check_between("workspace.min_object_spacing",
                   workspace.min_object_spacing, 2 * OBJECT_RADIUS,
                   round(diagonal, 4), " m (from an object's diameter to the "
                   "spawn region's diagonal)")


def _check_container_place(workspace):
    """The right container and its mirror image, the left one, stand apart
    (off the table's midline) and clear of both spawn regions (an object
    must not spawn in or under a container)."""
    from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS
    half = CONTAINER_SIZE[0] / 2
    x, y = workspace.container_xy
    if abs(y) < half:
        raise ScenarioError(
            f"workspace.container_xy {[x, y]}: the container is within "
            f"{half * 100:g} cm of the table's midline, where it and its "
            "mirror image (the left container) would overlap")
    for sign, side in ((1, "right"), (-1, "left")):
        low_y, high_y = sorted(sign * v for v in workspace.spawn_y)
        clear = OBJECT_RADIUS + half
        if (workspace.spawn_x[0] - clear < x < workspace.spawn_x[1] + clear
                and low_y - clear < y < high_y + clear):
            raise ScenarioError(
                f"workspace.container_xy {[x, y]}: the container overlaps "
                f"the {side} spawn region (workspace.spawn_x/spawn_y), so "
                "objects would spawn in it")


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
    _check_camera_names(camera)
    _check_between("camera.clipping_near", camera.clipping_near,
                   *CLIPPING_NEAR_RANGE, " m")
    _check_between("camera.clipping_far", camera.clipping_far,
                   *CLIPPING_FAR_RANGE, " m")
    if not camera.clipping_near <= camera.z_near < camera.z_far \
            <= camera.clipping_far:
        raise ScenarioError(
            f"camera.z_near {camera.z_near:g} and camera.z_far "
            f"{camera.z_far:g} m must lie within the clipping planes "
            f"({camera.clipping_near:g} to {camera.clipping_far:g} m)")
    _check_positive("camera.fps", camera.fps)


CLIPPING_NEAR_RANGE = (0.001, 0.2)
"""``camera.clipping_near`` (m): the table's nearest corner is about 0.3 m
from the eye; a nearer plane beyond 0.2 m would cut the arms reaching
there."""

CLIPPING_FAR_RANGE = (1.0, 1000.0)
"""``camera.clipping_far`` (m): the table's farthest corner is under 1 m
from the eye; a plane nearer than that cuts the scene the strategies
assume is seen."""

CAMERA_NAME = re.compile(r"^[A-Za-z0-9_]{1,64}$")
"""``camera.name``: Drake names the camera's systems and ports after it (and
the diagram file shows it), so a letter, digit or underscore, 64 at
most."""

RENDERER_CLASSES = ("", "RenderEngineVtk", "RenderEngineGl")
"""``camera.renderer_class``: Drake's engines that render in this process
("" is Drake's default, VTK; RenderEngineGl needs an X display).
RenderEngineGltfClient is left out: it needs a render server."""


def _check_camera_names(camera):
    if not CAMERA_NAME.match(camera.name):
        raise ScenarioError("camera.name must be 1 to 64 letters, digits or "
                            f"underscores, got {_short(camera.name)}")
    if camera.renderer_class not in RENDERER_CLASSES:
        raise ScenarioError(
            "camera.renderer_class must be RenderEngineVtk, RenderEngineGl "
            f"or empty (Drake's default), got {_short(camera.renderer_class)}")


def _check_decisions(scenario):
    _check_choice("arbiter.decision_time", scenario.arbiter.decision_time,
                  DECISION_TIME_MODES)
    _check_choice("arbiter.strategy", scenario.arbiter.strategy,
                  STRATEGY_NAMES)
    _check_choice("perception.mode", scenario.perception.mode,
                  PERCEPTION_MODES)
    _check_choice("policy.name", scenario.policy.name, POLICY_NAMES)
    _check_positive("arbiter.n_imaginary_observations",
                    scenario.arbiter.n_imaginary_observations)


def _check_perception(scenario):
    _check_choice("perception.detector", scenario.perception.detector,
                  ("rendered", "projection"))
    _check_positive("perception.n_particles",   # the memory check's
                    scenario.perception.n_particles)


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


def field_range(dotted_name: str) -> tuple:
    """The (low, high, unit) range of a Scenario field such as
    ``"task.grasp_sensitivity"`` (see ``_range``)."""
    section, name = dotted_name.split(".")
    config = {f.name: f.type for f in dc.fields(Scenario)}[section]
    return {f.name: f for f in dc.fields(config)}[name].metadata["range"]


def _check_field_ranges(scenario):
    """Every field with a range (``_range``) holds a value in it (each item
    of a list field)."""
    for section in dc.fields(scenario):
        config = getattr(scenario, section.name)
        if not dc.is_dataclass(config):
            continue
        for field in dc.fields(config):
            if "range" not in field.metadata:
                continue
            low, high, unit = field.metadata["range"]
            value = getattr(config, field.name)
            for item in value if isinstance(value, list) else [value]:
                _check_between(f"{section.name}.{field.name}", item, low,
                               high, f" {unit}" if unit else "")


def ValidateScenario(scenario: Scenario, *, check_files=True) -> Scenario:
    """Checks the values a YAML schema cannot (ranges, lengths, places on
    the table, the memory a trial would need, the learnt files); returns
    the scenario. ``check_files=False`` for the tools that make them."""
    if not 0 <= scenario.random_seed < 2**63:
        raise ScenarioError("random_seed must be in [0, 2**63), got "
                            f"{scenario.random_seed}")
    _check_arms(scenario)
    _check_field_ranges(scenario)
    _check_task(scenario)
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
    if data and len(data) > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"override is larger than "
                            f"{MAX_SCENARIO_BYTES >> 20} MB")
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


MAX_SCENARIO_BYTES = 1 << 20
"""A scenario file or ``--set`` text of at most 1 MB: the full scenario
written out is about 3 kB."""


def _read_scenario_file(filename) -> str:
    """The text of a scenario file; one-line errors for a folder, a FIFO or
    device (which would block or never end), a file too large, unreadable
    or not UTF-8 text."""
    path = Path(filename)
    if path.is_dir():
        raise ScenarioError(f"scenario {path} is a directory, not a file")
    if path.exists() and not path.is_file():
        raise ScenarioError(f"scenario {path} is not a regular file (a FIFO "
                            "or a device)")
    try:
        if path.stat().st_size > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"scenario {path} is larger than "
                                f"{MAX_SCENARIO_BYTES >> 20} MB")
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
                    f"duplicate key {_short(key)} (line {key_node.start_mark.line + 1})")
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


MAX_YAML_DEPTH = 16
"""Deepest nesting of a scenario text: the deepest field of the schema
(``camera.X_PB.rotation.deg``) is five levels down. Deeper texts are
refused before they are built (PyYAML builds them by recursion)."""

MAX_YAML_VALUES = 10_000
"""Most values a scenario text may stand for, an alias counted at each of
its uses: every field written out is about 100 values. Aliases that expand
to more (an alias bomb) are refused before anything is built."""

YAML_TAG_PREFIX = "tag:yaml.org,2002:"
"""How PyYAML spells YAML's own tags (``!!str`` is ``tag:yaml.org,2002:str``)."""

_PLAIN_TAG = re.compile(r"^!\w+$|^tag:yaml\.org,2002:(str|int|float|bool|"
                        r"null|map|seq)$")
"""The tags a scenario may carry: Drake's variant tags (``!FovDegrees``)
and YAML's plain types (``!!str``); not ``!!python/...`` or ``!!merge``."""


@dc.dataclass
class _OpenNode:
    """A collection being read by ``_YamlShape``."""

    anchor: str | None
    is_mapping: bool
    values: int = 1
    """Values it stands for so far (itself, its items, aliases expanded)."""
    key: str | None = None
    """A mapping's key whose value is being read (None between values)."""


class _YamlShape:
    """Reads a scenario text's YAML events, which builds nothing, and
    refuses in one line naming the field and line what the YAML loader
    would turn into a foreign or unbounded value: a tag other than
    ``_PLAIN_TAG``, a merge key, nesting deeper than ``MAX_YAML_DEPTH``, a
    recursive alias, and more than ``MAX_YAML_VALUES`` values once aliases
    are expanded."""

    def __init__(self):
        self.anchor_values, self.open_nodes = {}, []

    def check(self, text: str):
        for event in yaml.parse(text, Loader=_ScenarioYamlLoader):
            self._read(event, event.start_mark.line + 1)

    def _where(self, line) -> str:
        keys = [node.key for node in self.open_nodes if node.key is not None]
        return f"{'.'.join(keys) or 'scenario'} (line {line})"

    def _fail(self, line, problem):
        raise ScenarioError(f"{self._where(line)}: {problem}")

    def _read(self, event, line):
        tag = getattr(event, "tag", None)
        if tag is not None and not _PLAIN_TAG.match(tag):
            self._fail(line, f"tag {_cut(tag.replace(YAML_TAG_PREFIX, '!!'))}"
                       " is not allowed: a scenario holds plain values and "
                       "Drake's tags such as !FovDegrees")
        parent = self.open_nodes[-1] if self.open_nodes else None
        if (parent is not None and parent.is_mapping and parent.key is None
                and not isinstance(event, yaml.CollectionEndEvent)):
            self._read_key(event, parent, line)
            return
        if isinstance(event, yaml.CollectionStartEvent):
            self.open_nodes.append(_OpenNode(
                event.anchor, isinstance(event, yaml.MappingStartEvent)))
            if len(self.open_nodes) > MAX_YAML_DEPTH:
                self._fail(line, f"nested deeper than {MAX_YAML_DEPTH} "
                           "levels")
        elif isinstance(event, yaml.CollectionEndEvent):
            node = self.open_nodes.pop()
            self._add_value(node.anchor, node.values, line)
        elif isinstance(event, yaml.AliasEvent):
            values = self.anchor_values.get(event.anchor)
            if values is None:
                self._fail(line, f"alias *{_cut(event.anchor)} refers to no "
                           "anchor before it (or to its own value)")
            self._add_value(None, values, line)
        elif isinstance(event, yaml.ScalarEvent):
            self._add_value(event.anchor, 1, line)

    def _read_key(self, event, mapping, line):
        if not isinstance(event, yaml.ScalarEvent):
            self._fail(line, "a key must be a plain name")
        if event.value == "<<" and event.implicit[0]:
            self._fail(line, "merge key << is not supported: write the "
                       "fields out")
        mapping.key = _cut(event.value, 40)

    def _add_value(self, anchor, values, line):
        """A finished value: remembered under its anchor, counted in its
        parent, whose key it closes."""
        if anchor is not None:
            self.anchor_values[anchor] = values
        if self.open_nodes:
            parent = self.open_nodes[-1]
            parent.values += values
            if parent.values > MAX_YAML_VALUES:
                self._fail(line, f"expands to more than {MAX_YAML_VALUES:,} "
                           "values (aliases counted at each use)")
            parent.key = None


def _parse_yaml(text: str, label: str) -> dict:
    """The raw mapping of a scenario text; one-line errors."""
    try:
        _YamlShape().check(text)
        raw = yaml.load(text, Loader=_ScenarioYamlLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f" (line {mark.line + 1})" if mark else ""
        raise ScenarioError(f"{label}: not valid YAML{where}: "
                            f"{_cut(str(error.problem), 200)}") from error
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
                            f"mapping, got {_short(raw)}")
    for key, value in raw.items():
        name = f"{path}{key}"
        if key == "_tag":
            continue
        if key not in fields:
            raise ScenarioError(f"unknown field {_cut(name, 80)}")
        kind = _unwrap(fields[key], value)
        if value is None or kind is None:
            continue
        if _schema_fields(kind) is not None and kind is not Transform:
            _check_fields(value, kind, name + ".")
        elif kind in _PLAIN_TYPES and (
                isinstance(value, bool) and kind is not bool
                or not isinstance(value, _PLAIN_TYPES[kind])):
            raise ScenarioError(f"{name} must be {kind.__name__}, got "
                                f"{_short(value)}")
        elif kind == list[float] and not (
                isinstance(value, list) and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool)
                    for v in value)):
            raise ScenarioError(f"{name} must be a list of numbers, got "
                                f"{_short(value)}")


def _one_line(error: Exception) -> str:
    """The error's message on one line, at most 300 characters."""
    return _cut(" ".join(str(error).split()), 300)


def _cut(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters: a message names a bad value
    without printing a large one whole."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _short(value) -> str:
    """``repr(value)`` cut to 60 characters (``_cut``)."""
    return _cut(repr(value))


def ScenarioToYaml(scenario: Scenario) -> str:
    """The scenario as YAML, every field written out (for logs and data
    files that must record what made them)."""
    return yaml_dump_typed(scenario)


REPOSITORY_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIO_FILE = REPOSITORY_ROOT / "scenarios" / "paper.yaml"


def RepositoryPath(relative: str) -> Path:
    """A Scenario's file path (relative to the repository root)."""
    return REPOSITORY_ROOT / relative
