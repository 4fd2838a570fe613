"""``ValidateScenario``: the checks a YAML schema cannot make. Each field's
range (``schema.physical_range``), the lengths of its lists, places on the
table (containers off the midline and clear of the spawn regions), the
camera's names and clipping planes, the memory a trial would need, and the
learnt files it loads, with the sensor their observation model was learnt
for. Every refusal is a ``ScenarioError`` of one line naming the field,
with no more than 60 characters of any value (``short_repr``).
"""

import dataclasses as dc
import re
from pathlib import Path

import numpy as np
from pydrake.systems.sensors import CameraConfig

from gazedrake.arm_model.goal_values import GOAL_CHOICES
from gazedrake.decision.decision_time import DECISION_TIME_MODES
from gazedrake.decision.strategies import strategy_entry, strategy_names
from gazedrake.perception.detection.registry import detector_names
from gazedrake.perception.model.observation_model import read_learnt_setting
from gazedrake.repository import RepositoryPath
from gazedrake.scenario.learnt_file_checks import LearntFileError, check_observation_model_file, check_policy_file
from gazedrake.scenario.learnt_files import (
    learn_model_command,
    learnt_setting,
    observation_model_field,
    observation_model_file,
    observation_model_path,
)
from gazedrake.scenario.schema import PERCEPTION_MODES, POLICY_NAMES, Scenario, ScenarioError

MAX_CAMERA_SIDE = 4096
"""The widest and tallest camera image accepted (pixels)."""

MIN_CAMERA_SIDE = 32
"""The narrowest and lowest camera image accepted (pixels): an object
4 cm across at the table's far edge is then about 2 pixels at the default
field of view; in a smaller image the detector sees no blob."""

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
                            f"got {short_repr(value)}")


def _check_vector(name, values, size):
    if len(values) != size:
        raise ScenarioError(f"{name} needs {size} values, got "
                            f"{short_repr(list(values))}")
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
    arms = task.working_arms
    if not arms or len(set(arms)) != len(arms) or not set(arms) <= {
            "right", "left"}:
        raise ScenarioError("task.working_arms must be [right, left], "
                            f"[right] or [left]; got {short_repr(arms)}")
    if not 0 <= task.initial_objects <= task.max_objects:
        raise ScenarioError("task.initial_objects must be in "
                            f"[0, task.max_objects], got "
                            f"{task.initial_objects}")


def _check_arm_lists(scenario):
    """The arms' lists have their lengths (their items' ranges are the
    fields', ``_check_field_ranges``)."""
    arms = scenario.arms
    _check_vector("arms.option_mean_durations", arms.option_mean_durations, 5)
    _check_vector("arms.hover_offset", arms.hover_offset, 3)
    _check_vector("arms.release_offset", arms.release_offset, 2)


def _check_hover(scenario):
    """The hover is above the grasp: graspObject moves down onto the
    object."""
    arms = scenario.arms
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
    _check_rest_place(workspace)
    diagonal = np.hypot(np.ptp(workspace.spawn_x), np.ptp(workspace.spawn_y))
    if diagonal < 2 * OBJECT_RADIUS:
        raise ScenarioError(
            f"workspace.spawn_x/spawn_y: the spawn region's diagonal {diagonal:.3g} m is shorter than "
            f"an object's diameter ({2 * OBJECT_RADIUS:g} m): no two objects fit in it side by side")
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


def _check_rest_place(workspace):
    """The resting hand waits beside its container, not over it (where the
    arm would hide the container from the eye and stand in the way of
    every release)."""
    from gazedrake.world.scene_models import CONTAINER_SIZE
    offset = np.abs(np.subtract(workspace.rest_xy, workspace.container_xy))
    if np.all(offset < np.asarray(CONTAINER_SIZE[:2]) / 2):
        raise ScenarioError(
            f"workspace.rest_xy {list(workspace.rest_xy)}: the resting hand would stand over the container "
            f"(workspace.container_xy {list(workspace.container_xy)}), hiding it; put it beside the container")


def spawn_region_capacity(workspace) -> int:
    """An upper bound on the objects one spawn region holds at once: points
    ``min_object_spacing`` apart, each the centre of a disc of half that
    radius inside the region grown by it, at most as dense as the
    hexagonal packing (2 / (sqrt(3) s^2) discs per square metre)."""
    spacing = max(workspace.min_object_spacing, 1e-3)
    area = (np.ptp(workspace.spawn_x) + spacing) * (np.ptp(workspace.spawn_y) + spacing)
    return int(area * 2 / (np.sqrt(3) * spacing**2))


def _check_initial_objects(scenario):
    """The initial objects fit in the spawn regions of the working arms
    (the others would be skipped at once, a task other than declared)."""
    regions = len(scenario.task.working_arms)
    room = regions * spawn_region_capacity(scenario.workspace)
    if scenario.task.initial_objects > room:
        raise ScenarioError(
            f"task.initial_objects {scenario.task.initial_objects}: the {regions} spawn region"
            f"{'s' if regions > 1 else ''} hold at most {room} objects "
            f"{scenario.workspace.min_object_spacing:g} m apart (workspace.min_object_spacing)")


def _check_camera(camera):
    for name in ("width", "height"):
        if not MIN_CAMERA_SIDE <= getattr(camera, name) <= MAX_CAMERA_SIDE:
            raise ScenarioError(f"camera.{name} must be in [{MIN_CAMERA_SIDE}, {MAX_CAMERA_SIDE}] pixels, got "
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
    _check_between("camera.fps", camera.fps, *CAMERA_FPS_RANGE, " Hz")


CAMERA_FPS_RANGE = (0.1, 1000.0)
"""``camera.fps`` (Hz): Drake publishes the sensor's images every 1 / fps
seconds of the simulator clock; slower than one image in 10 s the event
clock's steps stand for none, faster than 1 kHz a trial's steps are all
renders."""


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
                            f"underscores, got {short_repr(camera.name)}")
    if camera.renderer_class not in RENDERER_CLASSES:
        raise ScenarioError(
            "camera.renderer_class must be RenderEngineVtk, RenderEngineGl "
            f"or empty (Drake's default), got {short_repr(camera.renderer_class)}")


def _check_decisions(scenario):
    _check_choice("arbiter.decision_time", scenario.arbiter.decision_time,
                  DECISION_TIME_MODES)
    _check_choice("arbiter.strategy", scenario.arbiter.strategy,
                  strategy_names())
    _check_choice("perception.mode", scenario.perception.mode,
                  PERCEPTION_MODES)
    _check_choice("policy.name", scenario.policy.name, POLICY_NAMES)
    _check_choice("policy.goal_choice", scenario.policy.goal_choice,
                  GOAL_CHOICES)
    _check_positive("arbiter.n_imaginary_observations",
                    scenario.arbiter.n_imaginary_observations)


def CheckGivenDecisionTime(scenario) -> None:
    """Refuses a fixed decision time given with a mode that does not charge
    it (``zero`` with 5 s: which was meant?). For the scenario as a user
    wrote it (``LoadScenario``), not for a study's trials, whose mode
    override keeps the base scenario's fixed time, unused."""
    arbiter = scenario.arbiter
    if arbiter.fixed_decision_time and arbiter.decision_time != "fixed":
        raise ScenarioError(
            f"arbiter.fixed_decision_time {arbiter.fixed_decision_time:g} s is charged only when "
            f"arbiter.decision_time is fixed, and it is {short_repr(arbiter.decision_time)}: set one or the other")


def _check_perception(scenario):
    _check_choice("perception.detector", scenario.perception.detector,
                  detector_names())
    _check_positive("perception.n_particles",   # the memory check's
                    scenario.perception.n_particles)
    if scenario.perception.detector == "rendered" and not scenario.camera.label:
        raise ScenarioError("camera.label must be true: the rendered detector reads the label image")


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
    scripted = strategy_entry(strategy).scripted
    needs_model = perception.mode == "particle_filter" or not scripted
    needs_q = scenario.policy.name == "qmdp" or not scripted
    model_field = f"perception.{observation_model_field(perception)}"
    for name, relative, needed, check in (
            (model_field, observation_model_file(perception), needs_model, check_observation_model_file),
            ("policy.q_file", scenario.policy.q_file, needs_q, check_policy_file)):
        if not needed:
            continue
        if not RepositoryPath(relative).is_file():
            raise ScenarioError(f"{name}: no file {RepositoryPath(relative)}")
        try:
            check(RepositoryPath(relative))
        except LearntFileError as error:
            raise ScenarioError(f"{name}: {error}") from error
    if needs_model:
        _check_model_setting(scenario, model_field)


def _check_model_setting(scenario, model_field):
    """Refuses an observation model learnt for another sensor, in one line
    naming both settings and the command that learns the right one."""
    relative = observation_model_file(scenario.perception)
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


def _check_field_ranges(scenario):
    """Every field with a range (``schema.physical_range``) holds a value in it (each item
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
    _check_arm_lists(scenario)
    _check_field_ranges(scenario)
    _check_hover(scenario)
    _check_task(scenario)
    _check_initial_objects(scenario)
    _check_decisions(scenario)
    _check_perception(scenario)
    _check_workspace(scenario)
    _check_camera(scenario.camera)
    _check_memory(scenario)
    if check_files:
        _check_files(scenario)
    return scenario


def one_line(error: Exception) -> str:
    """The error's message on one line, at most 300 characters."""
    return cut_text(" ".join(str(error).split()), 300)


def cut_text(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters: a message names a bad value
    without printing a large one whole."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def short_repr(value) -> str:
    """``repr(value)`` cut to 60 characters (``cut_text``)."""
    return cut_text(repr(value))
