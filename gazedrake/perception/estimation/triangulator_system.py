"""Triangulator: the Detector's blobs of one fixation -> 3-D estimates."""

import dataclasses as dc
from typing import NamedTuple

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.immutable import Immutable, frozen_array
from gazedrake.perception.detection.fixation_reader import DetectionSet
from gazedrake.perception.estimation.triangulation import (
    NoiseModel,
    estimate_fixation,
    intrinsics_from_camera_config,
    pose_key,
    visible_fraction,
)
from gazedrake.random_streams import stream_rng
from gazedrake.world.scene_models import CONTAINER_SIZE, OBJECT_RADIUS


class EntityEstimate(NamedTuple):
    """One entity's triangulated position."""

    entity_id: int
    estimate_xy: np.ndarray
    """(2,) world x, y (m), read-only."""

    height: float
    """The plane height the ray was intersected with (m)."""


@dc.dataclass(frozen=True)
class ObservationSet(Immutable):
    """What one fixation told the robot about where things are."""

    fixation_id: int = 0
    time: float = -1.0
    point: np.ndarray = dc.field(
        default_factory=lambda: frozen_array([1.0, 0.0, 0.0]))
    """The fixation point."""

    eye_position: np.ndarray = dc.field(
        default_factory=lambda: frozen_array(np.zeros(3)))
    """The right eye's position as the robot believes it (from its noisy
    joint readings)."""

    estimates: tuple = ()
    """``EntityEstimate``s, in the Detector's order (by entity id)."""


def plane_heights(scene) -> dict[int, float]:
    """Entity id -> height of the plane its blob is triangulated onto.

    Objects: their centre, one radius above the table. Containers: half
    their height above the table. A container's blob mixes its floor, the
    walls' faces and their rims. Measured without noise over four fixations
    near and on the containers, the centroid cast onto the mid-height plane
    lands 1 to 6 mm from the base centre in x-y, onto the base plane 6 to
    12 mm and onto the rim plane 13 to 19 mm.
    """
    heights = {e.entity_id: scene.object_height() for e in scene.objects}
    for container in scene.containers.values():
        heights[container.entity_id] = (scene.table_height
                                        + CONTAINER_SIZE[2] / 2)
    return heights


class Triangulator(LeafSystem):
    """Casts each detected blob's centroid onto its entity's plane from the
    camera pose the robot believes, with the noise of ``NoiseModel``. Blobs
    cut by the image border are not used (their centroid is that of the
    visible part: centimetres off for a container), nor are blobs of which
    an arm hides too much.

    .. pydrake_system::

        name: Triangulator
        input_ports:
        - detections
        output_ports:
        - observations

    ``detections``: the Detector's ``DetectionSet`` (fixation, the true head
    angles at image time, the blobs). ``observations``: an
    ``ObservationSet``. The centroid noise of fixation k comes from the
    "observation" stream's k-th generator, the joint-reading error from the
    "joint_reading" generator of the fixation's pose (``pose_key``), so an
    output is a pure function of its input and the seed.
    """

    def __init__(self, *, camera_config, heights, noise: NoiseModel, seed,
                 object_ids=(), min_visible_fraction=0.0):
        """``heights`` maps every entity id the Detector can report to its
        plane height (see ``plane_heights``). A blob touching the image
        border is dropped, and so is one with less than
        ``min_visible_fraction`` of the pixels the whole entity would have
        there (``object_ids`` are spheres, the others containers): a hand
        hides part of it, and the centroid of the part left is off by up to
        the entity's half-size."""
        super().__init__()
        self._object_ids = frozenset(object_ids)
        self._min_visible = min_visible_fraction
        self._intrinsics = intrinsics_from_camera_config(camera_config)
        self._heights = dict(heights)
        self._noise = noise
        self._seed = int(seed)
        self._detections = self.DeclareAbstractInputPort(
            "detections", Value(DetectionSet()))
        self._observations = self.DeclareAbstractOutputPort(
            "observations", lambda: Value(ObservationSet()),
            self._CalcObservations,
            prerequisites_of_calc={self._detections.ticket()})
        self._memo = (None, ObservationSet())
        """The last detections and their observations: Drake recomputes
        this output after every tick; the answer changes only with a new
        fixation's detections (the same input gives the same draws)."""

    def _CalcObservations(self, context, output):
        seen = self._detections.Eval(context)
        if seen is not self._memo[0]:
            self._memo = (seen, self._observations_of(seen))
        output.set_value(self._memo[1])

    def _observations_of(self, seen: DetectionSet) -> ObservationSet:
        rng = stream_rng(self._seed, "observation", seen.fixation_id)
        pose_rng = stream_rng(self._seed, "joint_reading",
                              pose_key(seen.point))
        whole = [d for d in seen.detections if not d.touches_border]
        result = estimate_fixation(
            whole, seen.head_positions, intrinsics=self._intrinsics,
            heights=self._heights, noise=self._noise, rng=rng,
            pose_rng=pose_rng)
        pixels = {d.entity_id: d.pixel_count for d in whole}
        camera = result.believed_camera_pose[:3, 3]
        estimates = tuple(
            EntityEstimate(int(i), frozen_array(p[:2]), float(p[2]))
            for i, p in zip(result.entity_ids, result.estimates)
            if self._visible_fraction(i, pixels[i], p, camera)
            >= self._min_visible)
        return ObservationSet(
            seen.fixation_id, seen.time, seen.point,
            frozen_array(result.believed_camera_pose[:3, 3]), estimates)

    def _visible_fraction(self, entity_id, pixel_count, estimate, camera):
        if entity_id in self._object_ids:
            return visible_fraction(pixel_count, estimate, camera,
                                    self._intrinsics, OBJECT_RADIUS)
        return container_visible_fraction(pixel_count, estimate, camera,
                                          self._intrinsics)


def container_visible_fraction(pixel_count, estimate, camera_position,
                               intrinsics) -> float:
    """A container's blob size against that of the whole box seen from
    ``camera_position``: its top opening and the wall facing the camera
    projected onto the image ((f / d)^2 times their areas foreshortened by
    the viewing direction)."""
    ray = np.asarray(estimate, float) - camera_position
    distance = np.linalg.norm(ray)
    down = abs(ray[2]) / distance
    side = np.sqrt(max(0.0, 1.0 - down**2))
    width, _, height = CONTAINER_SIZE
    area = width * width * down + width * height * side
    expected = (intrinsics.fy / distance) ** 2 * area
    return float(pixel_count / expected)
