"""The schema of a ``Scenario``: its sections, every field's default (the
paper's set-up) and physical range (``physical_range``, the reason in the
field's docstring). Plain data on the bottom floor: it imports only
Drake's config types and the task model's numbers. The names a field
takes from a registry (detectors, strategies) are checked against it by
``validation``; the learnt files a scenario names are found by
``learnt_files``.

World frame: x forward, y left, z up, origin at the iCub root (the iCub root
frame turned by 180 degrees about z; see ``robot.icub_kinematics``).
"""

import dataclasses as dc

from pydrake.common.schema import Transform
from pydrake.systems.sensors import CameraConfig

from gazedrake.repository import REPOSITORY_ROOT
from gazedrake.task_model import OPTION_MEAN_DURATIONS

MAX_TRIAL_SECONDS = 86400.0
"""The longest trial accepted: one simulated day."""

MAX_OBSERVATION_NOISE = 10.0
"""The largest ``perception.observation_noise``: ten times the default
noise puts the centroid noise at 200 px at the image corner, most of a
320-pixel image."""


def physical_range(low, high, unit: str) -> dict:
    """A field's physical range (``low`` to ``high`` in ``unit``, a list
    field's every item), as dataclass field metadata; ``ValidateScenario``
    refuses a value outside it. The field's docstring gives the reason."""
    return {"range": (low, high, unit)}


@dc.dataclass
class TableConfig:
    """The table the robot works at (a box welded to the world)."""

    centre_xy: list[float] = dc.field(default_factory=lambda: [0.27, 0.0],
                                      metadata=physical_range(-1.0, 1.0, "m"))
    """Centre of the table top in the world x-y plane (m). The only place the
    robot knows without looking. Range -1 to 1 m: the palms reach about
    0.45 m from the shoulders; a table farther is out of every reach (what
    lies on it is checked by IK, see ``gazedrake.workspace_reach``)."""

    top_height: float = dc.field(default=0.0,
                                 metadata=physical_range(-0.05, 0.03, "m"))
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
                                        metadata=physical_range(0.0005, 0.04, "m"))
    """Largest palm-to-object offset in the table plane at which the magnet
    grasp holds, and at which reaching options count as successful (m). The
    paper runs 0.01 and 0.02. Range 0.5 mm to 4 cm: from a sixth of the
    arm's 3 mm reach error (the map runs 0.5 cm) to the objects' 4 cm
    diameter (a magnet that held farther would hold the air beside an
    object)."""

    spawn_period: float = dc.field(default=60.0,
                                   metadata=physical_range(0.0, MAX_TRIAL_SECONDS, "s"))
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
                                        metadata=physical_range(0.0, MAX_TRIAL_SECONDS, "s"))
    """Length of one trial on the simulator clock (s). Range 0 s to a day
    (``MAX_TRIAL_SECONDS``; the paper's trials are 300 s)."""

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
        default_factory=lambda: OPTION_MEAN_DURATIONS.tolist(),
        metadata=physical_range(0.1, 60.0, "s"))
    """Mean durations of moveToObject, moveToTable, moveToContainer,
    graspObject and releaseObject (s, Table II). Range 0.1 s to a minute
    each: Table II's are 1 to 3.3 s; no arm move of the iCub is faster than
    its controllers' 0.1 s trajectories, and one of a minute is no
    reach."""

    duration_spread: float = dc.field(default=0.1,
                                      metadata=physical_range(0.0, 1.0, ""))
    """Relative spread of option durations: each is the mean times a
    log-normal factor with this sigma and unit mean. Range 0 to 1: a sigma
    of 1 already spreads a 3 s option from 0.4 s to 21 s (95%)."""

    reach_error_std: float = dc.field(default=0.003,
                                      metadata=physical_range(0.0, 0.01, "m"))
    """Standard deviation per axis of the palm's error in the table plane at
    the end of a move (m); about 0.5 cm mean radial error with the default
    as the iCub controllers have. Range 0 to 1 cm: at 1 cm per axis the
    palm misses a 1 cm sensitivity most times; beyond, it misses the 4 cm
    object itself, and no arm that does is an iCub's."""

    hover_offset: list[float] = dc.field(
        default_factory=lambda: [0.0, -0.05, 0.06],
        metadata=physical_range(-0.1, 0.15, "m"))
    """Where moveToObject leaves the right palm, from the object's centre
    (m; the left arm's is mirrored): 6 cm up and 5 cm to the outside, so
    that the hand does not hide the object from the eye (directly above,
    it hides up to 97% of it). Range -10 to 15 cm per axis, and at least
    ``grasp_height`` up: graspObject moves the palm from here down onto
    the object in a short move (Table II's 2.9 s), and every hover over the
    spawn regions must be reached palm-down (checked by IK before a
    trial)."""

    grasp_height: float = dc.field(default=0.03,
                                   metadata=physical_range(0.02, 0.1, "m"))
    """Palm height above an object's centre for graspObject (m). Range 2 to
    10 cm: at the objects' 2 cm radius the palm touches the top; a magnet
    10 cm above holds nothing."""

    release_height: float = dc.field(default=0.08,
                                     metadata=physical_range(0.04, 0.3, "m"))
    """Palm height above the table for moveToContainer and moveToTable (m).
    Range 4 to 30 cm: above the containers' 3 cm walls with an object held,
    and within the arm's reach over the container and the rest point
    (checked by IK before a trial)."""

    release_offset: list[float] = dc.field(
        default_factory=lambda: [0.0, -0.02],
        metadata=physical_range(-0.03, 0.03, "m"))
    """Where moveToContainer leaves the right palm, in the table plane,
    from its container's estimated centre (m; the left arm's is mirrored):
    2 cm to the outside, so that the hand does not hide its own container
    from the eye (over the centre a belief 4 cm off toward the eye puts the
    palm where it hides 55% of the box and the triangulator drops the
    blob; 2 cm to the outside at least 90% stays seen,
    ``tests/test_setup_premises.py``), as ``hover_offset`` does for
    objects. The arms' policies and the gaze predict a release aimed there
    (``qmdp.SuccessModel.release_offset``). Range -3 to 3 cm per axis: the
    palm stays at least 2 cm inside the 10 x 10 cm footprint of a
    container known exactly."""

    retarget_distance: float = dc.field(default=0.002,
                                        metadata=physical_range(0.0, 0.02, "m"))
    """A move re-plans when its goal moves further than this (m). Range 0
    to 2 cm: a goal that moved farther than the paper's largest grasp
    sensitivity must be re-planned or the move misses it."""


@dc.dataclass
class GazeConfig:
    """The gaze controller (iKinGazeCtrl trajectory times)."""

    eyes_time: float = dc.field(default=0.25, metadata=physical_range(0.01, 5.0, "s"))
    """Duration of the eyes' min-jerk move (s). Range 10 ms to 5 s: a human
    saccade takes 20-200 ms; a gaze move of 5 s is longer than any
    option."""

    neck_time: float = dc.field(default=0.75, metadata=physical_range(0.01, 5.0, "s"))
    """Duration of the neck's min-jerk move (s); the gaze is settled and the
    image is read when both have finished. Range 10 ms to 5 s, as
    ``eyes_time``."""

    min_fixation_time: float = dc.field(default=0.3,
                                        metadata=physical_range(0.0, 5.0, "s"))
    """Shortest time from one fixation command to reading its image (s):
    the eyes' saccade, the image transfer and the detection. A fixation of
    the point already fixated costs this much and no more. Range 0 to 5 s,
    as ``eyes_time``."""


@dc.dataclass
class ArbiterConfig:
    """The gaze arbiter."""

    strategy: str = "reward"
    """Gaze strategy by name: one of the registry's
    (``decision.strategies.strategy_names()``; ``simulate.py --help`` lists
    them with a line each), "reward" being the paper's (eqs. 4-8)."""

    decision_time: str = "measured"
    """What a decision costs on the simulator clock: "measured" (the
    wall-clock time of the strategy's computation, as in the paper),
    "fixed" (``fixed_decision_time``), "zero", or "paper" (the paper's
    figures, section III: ``paper_decision_time`` for the strategies that
    weigh imagined observations, ``sprague_ballard_fixation_time`` for
    Sprague and Ballard's, nothing for the baselines)."""

    fixed_decision_time: float = dc.field(default=0.0,
                                          metadata=physical_range(0.0, 60.0, "s"))
    """Seconds charged per decision when ``decision_time`` is "fixed".
    Range 0 s to a minute: a trial of 300 s then holds five decisions;
    longer, the arms wait on a gaze that never comes."""

    paper_decision_time: float = dc.field(default=0.5,
                                          metadata=physical_range(0.0, 60.0, "s"))
    """Seconds charged per decision of a deliberating strategy (reward and
    its variants) when ``decision_time`` is "paper": the paper's "0.5
    seconds or more"; the baselines are charged nothing. Range 0 s to a
    minute, as ``fixed_decision_time``."""

    n_imaginary_observations: int = dc.field(default=20,
                                             metadata=physical_range(1, 1000, ""))
    """Imaginary observations per candidate fixation (eq. 8). Range 1 to
    1,000: a decision's cost grows with it, and at 1,000 one takes 50 times
    the default's."""

    sprague_ballard_fixation_time: float = dc.field(default=0.3,
                                                    metadata=physical_range(0.0, 10.0, "s"))
    """Sprague and Ballard's fixed fixation duration (s; their model's
    300 ms): under the "paper" decision-time mode a look of the
    "sprague_ballard" strategy holds the eyes on the current fixation this
    long after its image is read, before the next gaze shift starts, as
    the paper's 0.5 s does for the strategies that deliberate; the other
    modes charge it as they charge every strategy. Range 0 to 10 s: a
    fixation longer than that leaves the arms waiting on a gaze that
    hardly moves."""


@dc.dataclass
class PerceptionConfig:
    """How the robot knows where things are."""

    mode: str = "particle_filter"
    """"particle_filter" (the paper's visual memory fed by the camera) or
    "oracle" (ground truth: gaze cannot matter; the upper bound)."""

    observation_noise: float = dc.field(
        default=1.0, metadata=physical_range(0.0, MAX_OBSERVATION_NOISE, ""))
    """Scales every triangulation noise source together: 0 = noiseless
    geometry, 1 = the default noise (``perception.estimation.triangulation``). Range
    0 to ``MAX_OBSERVATION_NOISE``."""

    min_visible_fraction: float = dc.field(default=0.5,
                                           metadata=physical_range(0.0, 1.0, ""))
    """An object blob with less than this fraction of the pixels a whole
    object would have is not used: an arm hides part of it (or the image
    border cuts it) and its centroid is biased (up to 2 cm measured).
    Range 0 to 1: a fraction."""

    n_particles: int = dc.field(default=500,
                                metadata=physical_range(10, 1_000_000, ""))
    """Particles per entity. Range 10 to a million: fewer cannot hold a
    belief's mean and covariance through resampling; the memory a trial
    would need is checked as well (``estimated_memory_mb``)."""

    diffusion_std: float = dc.field(default=0.01,
                                    metadata=physical_range(0.0, 0.05, "m"))
    """Std of the noise added to an entity unseen for ``unseen_interval``
    (m; the paper's 1.0 cm). Range 0 to 5 cm: at 5 cm a step a belief
    unseen for a minute already spreads over several spawn regions; at
    10 m (tried) it leaves the table at its first diffusion and the trial
    fails."""

    unseen_interval: float = dc.field(default=3.0,
                                      metadata=physical_range(0.1, 300.0, "s"))
    """Seconds unseen after which (and every further such interval) the
    diffusion is added (the paper's 3 s). Range 0.1 s to 300 s, the
    paper's trial: unseen for longer is unseen for the whole trial."""

    detector: str = "rendered"
    """How a fixation's image is read: the name of a registered detector
    (``perception.detection.registry``, where each says what it reads and which
    field below names its observation model file; ``validation`` checks
    the name). The default reads the camera's rendered label image."""

    model_file: str = "models/observation_model_v2.npz"
    """The observation model learnt with the rendered detector, relative
    to the repository root."""

    projection_model_file: str = "models/observation_model_projection_v2.npz"
    """The observation model learnt with the projection detector."""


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
    grasp it leads to, discounted over the move; ``arm_model.goal_values``).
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

DEFAULT_IMAGE_SIZE = (320, 240)
"""The iCub right eye's image (width, height) in pixels."""


def _default_camera() -> CameraConfig:
    """The iCub (Gazebo model) right-eye camera: 320x240, 38.6 degrees
    vertical (``CAMERA_FOV_Y_DEG``)."""
    return CameraConfig(
        name="right_eye", width=DEFAULT_IMAGE_SIZE[0],
        height=DEFAULT_IMAGE_SIZE[1],
        focal=CameraConfig.FovDegrees(y=CAMERA_FOV_Y_DEG),
        clipping_near=0.04, clipping_far=10.0,
        X_PB=Transform(base_frame="humanoid::right_eye_camera"),
        renderer_name="vtk", renderer_class="RenderEngineVtk",
        rgb=True, label=True, depth=False)


@dc.dataclass
class ReplayConfig:
    """The Meshcat replay."""

    frames_per_second: float = dc.field(default=10.0,
                                        metadata=physical_range(0.1, 100.0, ""))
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


def field_range(dotted_name: str) -> tuple:
    """The (low, high, unit) range of a Scenario field such as
    ``"task.grasp_sensitivity"`` (see ``physical_range``)."""
    section, name = dotted_name.split(".")
    config = {f.name: f.type for f in dc.fields(Scenario)}[section]
    return {f.name: f for f in dc.fields(config)}[name].metadata["range"]


DEFAULT_SCENARIO_FILE = REPOSITORY_ROOT / "scenarios" / "paper.yaml"
"""The paper's set-up, the scripts' default scenario."""
