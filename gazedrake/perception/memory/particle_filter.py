"""Particle-filter visual memory (paper Sec. II-B, II-D-2, II-D-3).

Each entity (object or container) on the table has a belief over its (x, y)
centre, approximated by weighted particles. Beliefs are born on first sight,
re-weighted by the learnt observation model on every later sight, resampled
when the weights degenerate and then roughened (``roughen``), blurred by 1 cm
Gaussian noise whenever they go unseen for 3 s, pinned to the palm while
grasped, and dropped when the object is placed.

Sightings from one camera pose share the pose's error (the joint readings,
``triangulation.pose_key``), so they are not independent: a belief counts its
sightings per pose, and the n-th one from a pose it was already seen from is
weighted by ``repeat_weight`` w (the information it adds beyond the earlier
ones when a fraction rho of the error variance is shared): its likelihood
is the model's Gaussian with the covariance inflated to cov / w
(``repeat_log_likelihood``), a normalised density, so that an imagined
sighting drawn from that same Gaussian gives posteriors whose average is the
prior (``decision.gaze_values``).

The per-entity functions are pure: they return a new ``EntityBelief`` and never
modify their input, so the gaze arbiter can apply imaginary observations to a
belief without touching the memory. ``VisualMemory`` owns the current beliefs
and the clock. All randomness comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable, Sequence

import numpy as np

from gazedrake.perception.estimation.triangulation import pose_key
from gazedrake.perception.memory import particle_kernels
from gazedrake.perception.model.observation_model import ObservationModel

MIN_LOG_LIKELIHOOD = math.log(np.finfo(float).tiny)
"""A particle explains an observation when its log-likelihood is at least this
(about -708: the likelihood itself is a positive normal float, not zero)."""

ENTITY_KINDS = ("object", "container")

Detection = tuple[int, str, np.ndarray, float]
"""(entity_id, kind, estimate_xy (2,), centre height z) from the triangulator."""


@dataclasses.dataclass(frozen=True)
class EntityBelief:
    """Belief over one entity's (x, y) centre; ``height`` is its known centre z.

    ``weights`` sum to one. ``last_seen`` is when it was last observed (or held,
    or released); ``last_diffused`` is when the unseen-diffusion clock last
    restarted. ``held`` marks an object in a hand: its particles sit at the palm.
    Treat the arrays as read-only: the functions below build new beliefs
    (and ``mean`` and ``position3`` are computed once per belief).
    """

    entity_id: int
    kind: str
    height: float
    particles: np.ndarray
    weights: np.ndarray
    last_seen: float
    last_diffused: float
    held: bool = False
    pose_sightings: tuple = ()
    """(pose key, sightings from that pose) of the poses it was seen from,
    most recent last, at most MAX_POSES_REMEMBERED."""

    def __post_init__(self):
        if self.kind not in ENTITY_KINDS:
            raise ValueError(f"kind must be one of {ENTITY_KINDS}, got {self.kind!r}")
        if self.particles.ndim != 2 or self.particles.shape[1] != 2:
            raise ValueError("particles must have shape (P, 2)")
        if self.weights.shape != self.particles.shape[:1]:
            raise ValueError("weights must have shape (P,)")

    @property
    def n_particles(self) -> int:
        return self.weights.size

    @functools.cached_property
    def mean(self) -> np.ndarray:
        """Weighted mean (2,), read-only. Computed once per belief: the
        decisions ask a belief for it many times (a trial's ~700 beliefs
        some 14,000 times)."""
        return _readonly(self.weights @ self.particles)

    @property
    def covariance(self) -> np.ndarray:
        """Weighted (population) covariance (2, 2) of the particles."""
        centred = self.particles - self.mean
        return (centred * self.weights[:, None]).T @ centred

    @functools.cached_property
    def position3(self) -> np.ndarray:
        """Mean centre in 3-D, (x, y, height), read-only; computed once per belief."""
        return _readonly(np.append(self.mean, self.height))


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


MAX_POSES_REMEMBERED = 16
"""Poses a belief remembers its sightings from; older ones are forgotten
(by then the belief has diffused)."""


def repeat_weight(n, shared_fraction) -> np.ndarray:
    """Weight of the n-th sighting (n >= 1) of an entity from one pose.

    With an error e = s + f_k, s shared by every sighting from the pose
    (variance rho * v) and f_k fresh (1 - rho) * v, n sightings tell as
    much as one of variance v (rho + (1 - rho) / n); the n-th adds the
    difference of precisions 1 / (rho + (1 - rho) / n) - 1 / (rho + (1 -
    rho) / (n - 1)), in units of one sighting's. Weighting its
    log-likelihood by this keeps the belief from shrinking below the shared
    error: 1 for the first, 0 for a repeat when all of the error is shared.
    """
    n, rho = np.broadcast_arrays(np.asarray(n, dtype=float), np.asarray(shared_fraction, dtype=float))
    weights = particle_kernels.repeat_weights(np.ascontiguousarray(n).ravel(), np.ascontiguousarray(rho).ravel())
    return weights.reshape(n.shape)


MIN_REPEAT_WEIGHT = 1e-6
"""The smallest repeat weight a likelihood takes: a sighting whose whole
error is shared (weight 0) would have an infinite covariance; at this
weight it moves no belief measurably."""


def repeat_log_likelihood(log_likelihood, log_normaliser, weight) -> np.ndarray:
    """log N(omega; mu, cov / w) from log N(omega; mu, cov) (``log_likelihood``)
    and that Gaussian's log normaliser, log N(mu; mu, cov): a sighting of
    repeat weight w (floored at ``MIN_REPEAT_WEIGHT``) is a sighting whose
    error covariance is cov / w. In two dimensions, w (ll - c) + c + log w."""
    w = np.maximum(weight, MIN_REPEAT_WEIGHT)
    return w * (log_likelihood - log_normaliser) + log_normaliser + np.log(w)


def sightings_from(belief: EntityBelief, key: int) -> int:
    """How often ``belief`` was seen from the pose ``key``."""
    return dict(belief.pose_sightings).get(key, 0)


def with_sighting(belief: EntityBelief, key: int) -> tuple:
    """``pose_sightings`` after one more sighting from the pose ``key``."""
    counts = dict(belief.pose_sightings)
    count = counts.pop(key, 0) + 1
    return (tuple(counts.items()) + ((key, count),))[-MAX_POSES_REMEMBERED:]


def roughening_scale(n_particles: int) -> float:
    """Kernel scale h of ``roughen``: Silverman's rule for a 2-D density,
    (4 / (4 n))^(1/6) = n^(-1/6) (0.355 for 500 particles)."""
    return float(n_particles) ** (-1.0 / 6.0)


def roughen(particles: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Resampled (equal-weight) particles (..., P, 2) spread by a Gaussian
    kernel that keeps their mean and covariance (Liu and West's shrinkage):
    x' = a x + (1 - a) mean + h N(0, cov), a = sqrt(1 - h^2). Resampling
    leaves many copies of few particles; without this the cloud collapses
    and its mass within a radius is overconfident."""
    particles = np.asarray(particles, dtype=float)
    h = roughening_scale(particles.shape[-2])
    normals = rng.standard_normal(particles.shape)
    rows = (-1,) + particles.shape[-2:]
    spread = particle_kernels.roughened(np.ascontiguousarray(particles).reshape(rows), normals.reshape(rows),
                                        h, math.sqrt(1.0 - h * h))
    return spread.reshape(particles.shape)


def _uniform(n: int) -> np.ndarray:
    return np.full(n, 1.0 / n)


MAX_COORDINATE = 1e7
"""Largest |x| or |y| of a position (m): far beyond anything the robot
sees, and far below the values (1e308) whose particles overflow to inf."""


def _finite_xy(xy) -> np.ndarray:
    xy = np.asarray(xy, dtype=float).reshape(2)
    x, y = xy.tolist()
    if not (abs(x) <= MAX_COORDINATE and abs(y) <= MAX_COORDINATE):
        raise ValueError(f"position must be finite and within "
                         f"{MAX_COORDINATE:g} m, got {xy}")
    return xy


def seed_particles(
    estimate: np.ndarray,
    height: float,
    fixation: np.ndarray,
    model: ObservationModel,
    n_particles: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Particles (P, 2) that could have produced ``estimate``: estimate - error sample.

    The error Gaussian is looked up at (fixation, estimate): the truth is
    unknown, and the estimate is the best stand-in for it.
    """
    estimate = _finite_xy(estimate)
    here = np.broadcast_to(np.append(estimate, height), (n_particles, 3))
    return 2.0 * estimate - model.sample(fixation, here, rng)


def birth(
    entity_id: int,
    kind: str,
    estimate: np.ndarray,
    height: float,
    fixation: np.ndarray,
    model: ObservationModel,
    n_particles: int,
    rng: np.random.Generator,
    time: float,
) -> EntityBelief:
    """New belief for an entity first seen at ``estimate``, with uniform weights."""
    particles = seed_particles(estimate, height, fixation, model, n_particles, rng)
    return EntityBelief(int(entity_id), kind, float(height), particles, _uniform(n_particles), time, time,
                        pose_sightings=((pose_key(fixation), 1),))


def effective_sample_size(weights: np.ndarray) -> np.ndarray:
    """1 / sum(w^2) over the last axis: P for uniform weights, 1 for a single particle."""
    weights = np.asarray(weights, dtype=float)
    rows = np.ascontiguousarray(weights).reshape(-1, weights.shape[-1])
    return particle_kernels.effective_sample_sizes(rows).reshape(weights.shape[:-1])


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: indices (..., P) drawn with one uniform offset per row.

    Rows of ``weights`` (..., P) are independent filters; each row draws P
    evenly spaced points u_j = (U + j) / P and picks the particle whose
    cumulative-weight interval holds u_j. Zero-weight particles are never picked.
    Every row needs finite, non-negative weights with a positive sum.
    """
    weights = np.asarray(weights, dtype=float)
    rows = np.ascontiguousarray(weights).reshape(-1, weights.shape[-1])
    uniforms = rng.random((rows.shape[0], 1))
    return particle_kernels.systematic_indices(rows, uniforms[:, 0]).reshape(weights.shape)


def reweight(weights: np.ndarray, log_likelihoods: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Posterior weights and which rows the observation is explained in, over the last axis.

    Multiplies ``weights`` (..., P) by exp(``log_likelihoods``) and normalises
    in log space, so tiny likelihoods do not underflow. Non-finite
    log-likelihoods count as zero likelihood. A row is explained when some
    particle of positive weight reaches MIN_LOG_LIKELIHOOD; unexplained rows
    keep their input weights (the caller re-seeds them).
    """
    weights, log_likelihoods = np.broadcast_arrays(np.asarray(weights, dtype=float),
                                                   np.asarray(log_likelihoods, dtype=float))
    rows = (-1, weights.shape[-1])
    posterior, explained = particle_kernels.reweighted(np.ascontiguousarray(weights).reshape(rows),
                                                       np.ascontiguousarray(log_likelihoods).reshape(rows),
                                                       MIN_LOG_LIKELIHOOD)
    return posterior.reshape(weights.shape), explained.reshape(weights.shape[:-1])


def update(
    belief: EntityBelief,
    observation: np.ndarray,
    fixation: np.ndarray,
    model: ObservationModel,
    rng: np.random.Generator,
) -> EntityBelief:
    """Belief after observing the entity at ``observation`` (2,) while fixating ``fixation`` (3,)."""
    return update_many([belief], [observation], fixation, model, rng)[0]


def update_many(
    beliefs: Sequence[EntityBelief],
    observations: Iterable[np.ndarray],
    fixation: np.ndarray,
    model: ObservationModel,
    rng: np.random.Generator,
) -> list[EntityBelief]:
    """``update`` for several entities seen in one fixation, with one batched model query.

    Per entity: weights times the likelihood of its observation under each
    particle (cell looked up at the fixation and that particle), raised to
    the ``repeat_weight`` of this sighting from this pose, normalised; if no
    particle explains the observation the belief is re-seeded around it
    with uniform weights; otherwise it is systematically resampled and
    roughened when the effective sample size falls below P / 2. All beliefs
    must have the same P.
    """
    return _update_many(beliefs, observations, fixation, model, rng)


def _update_many(beliefs, observations, fixation, model, rng, **changes) -> list[EntityBelief]:
    """``update_many``, with further ``changes`` to every updated belief
    made in the same copy (the memory's clocks)."""
    if not beliefs:
        return []
    observations = np.stack([_finite_xy(o) for o in observations])
    n = beliefs[0].n_particles
    if any(b.n_particles != n for b in beliefs):
        raise ValueError("update_many needs beliefs with equal particle counts")
    particles = np.stack([b.particles for b in beliefs])
    positions = np.empty(particles.shape[:2] + (3,))
    positions[..., :2] = particles
    positions[..., 2] = np.array([[b.height] for b in beliefs])
    positions = positions.reshape(-1, 3)
    cells = model.cell_index(fixation, positions)
    ll = model.log_likelihood(np.repeat(observations, n, axis=0), fixation, positions, cells=cells)
    key = pose_key(fixation)
    repeats = [sightings_from(b, key) + 1 for b in beliefs]
    if max(repeats) > 1:  # a first sighting from a pose weighs 1 whatever the shared fraction
        ll = repeat_log_likelihood(ll, model.log_normalisers[cells],
                                   repeat_weight(np.repeat(repeats, n), model.shared_fractions[cells]))
    weights, explained = reweight(np.stack([b.weights for b in beliefs]), ll.reshape(len(beliefs), n))
    degenerate = np.flatnonzero(explained & (effective_sample_size(weights) < n / 2))
    if degenerate.size:
        picks = systematic_resample(weights[degenerate], rng)
        particles[degenerate] = roughen(particles[degenerate[:, None], picks], rng)
        weights[degenerate] = 1.0 / n
    for i in np.flatnonzero(~explained):
        b = beliefs[i]
        particles[i] = seed_particles(observations[i], b.height, fixation, model, n, rng)
        weights[i] = 1.0 / n
    return [dataclasses.replace(b, particles=p, weights=w, pose_sightings=with_sighting(b, key), **changes)
            for b, p, w in zip(beliefs, particles, weights)]


def diffuse(belief: EntityBelief, sigma: float, rng: np.random.Generator) -> EntityBelief:
    """Belief with N(0, sigma^2 I) noise added to every particle."""
    noise = sigma * rng.standard_normal(belief.particles.shape)
    return dataclasses.replace(belief, particles=belief.particles + noise)


def pinned(belief: EntityBelief, xy: np.ndarray, time: float, held: bool) -> EntityBelief:
    """Belief with every particle at ``xy`` (known exactly), uniform weights, clocks at ``time``."""
    particles = np.broadcast_to(_finite_xy(xy), belief.particles.shape).copy()
    return dataclasses.replace(
        belief, particles=particles, weights=_uniform(belief.n_particles),
        last_seen=time, last_diffused=time, held=held, pose_sightings=(),
    )


MIN_MASS_OUTSIDE_A_MISS = 0.05
"""The least share of a belief outside a missed reach's region for the
miss to be read as plain evidence (``excluded``); below it the belief was
confidently wrong and is widened first."""


def in_region(particles: np.ndarray, centre, half_width: float, square: bool) -> np.ndarray:
    """(P,) whether each particle (P, 2) lies in the disc of radius
    ``half_width`` about ``centre`` (x, y), or in the square of that half
    side when ``square`` (boundaries included, as the reach rules)."""
    offset = np.asarray(particles, dtype=float) - np.asarray(centre, dtype=float).reshape(2)
    if square:
        return np.all(np.abs(offset) <= half_width, axis=1)
    return offset[:, 0] ** 2 + offset[:, 1] ** 2 <= half_width**2


def excluded(belief: EntityBelief, centre, half_width: float, square: bool,
             rng: np.random.Generator) -> EntityBelief:
    """The belief after a reach that found the entity not in the region
    (``in_region``) where a move would have ended on it: Bayes' rule with
    a likelihood of 0 inside and 1 outside, so the particles inside lose
    their weight. When less than ``MIN_MASS_OUTSIDE_A_MISS`` of the belief
    lay outside, it was confidently wrong (a sighting's shared error, say)
    and its few particles outside would carry it: every particle is first
    spread by N(0, half_width^2 I) about its place and weighed alike, so
    that the belief widens about where it was, and a look is worth its
    value again, before those inside are dropped."""
    particles = belief.particles
    weights = np.where(in_region(particles, centre, half_width, square), 0.0, belief.weights)
    if weights.sum() < MIN_MASS_OUTSIDE_A_MISS:
        particles = particles + half_width * rng.standard_normal(particles.shape)
        weights = np.where(in_region(particles, centre, half_width, square), 0.0, 1.0)
    total = weights.sum()
    weights = weights / total if total > 0.0 else _uniform(belief.n_particles)
    return dataclasses.replace(belief, particles=particles, weights=weights)


class VisualMemory:
    """The robot's visual memory: one particle-filter belief per entity seen so far.

    ``diffusion_std`` and ``unseen_interval`` give the paper's rule "if an
    entity is not seen for 3 s, Gaussian noise with zero mean and 1 cm std is
    added": noise is added once ``unseen_interval`` after the entity was last
    seen and again after every further ``unseen_interval`` it stays unseen
    (n due applications are drawn at once as one N(0, n sigma^2 I) step, which
    has the same distribution). Held objects never diffuse.

    Time only moves forward; every time-stamped call first advances the clock.
    """

    def __init__(
        self,
        model: ObservationModel,
        n_particles: int = 500,
        *,
        rng: np.random.Generator,
        diffusion_std: float,
        unseen_interval: float,
    ):
        if n_particles < 1 or unseen_interval <= 0 or diffusion_std < 0:
            raise ValueError("need n_particles >= 1, unseen_interval > 0, diffusion_std >= 0")
        self.model = model
        self.n_particles = n_particles
        self.rng = rng
        self.diffusion_std = diffusion_std
        self.unseen_interval = unseen_interval
        self.time = -math.inf
        self._beliefs: dict[int, EntityBelief] = {}

    @classmethod
    def restored(cls, model, n_particles, *, rng, beliefs, time,
                 diffusion_std, unseen_interval) -> VisualMemory:
        """A memory holding ``beliefs`` at ``time``: how a system whose
        state is an immutable snapshot of beliefs applies one event."""
        memory = cls(model, n_particles, rng=rng,
                     diffusion_std=diffusion_std,
                     unseen_interval=unseen_interval)
        memory.time = time
        memory._beliefs = {b.entity_id: b for b in beliefs}
        return memory

    def next_diffusion_time(self) -> float:
        """When the next unseen-diffusion falls due (inf: none can)."""
        due = [b.last_diffused + self.unseen_interval
               for b in self._beliefs.values() if not b.held]
        return min(due, default=math.inf)

    def __len__(self) -> int:
        return len(self._beliefs)

    def __contains__(self, entity_id: int) -> bool:
        return entity_id in self._beliefs

    def __getitem__(self, entity_id: int) -> EntityBelief:
        return self._beliefs[entity_id]

    def beliefs(self) -> list[EntityBelief]:
        """All beliefs, sorted by entity id."""
        return [self._beliefs[k] for k in sorted(self._beliefs)]

    def advance_to(self, time: float) -> None:
        """Move the clock to ``time``, diffusing every non-held belief whose unseen interval(s) elapsed."""
        if not math.isfinite(time):
            raise ValueError(f"time must be finite, got {time}")
        if time < self.time:
            raise ValueError(f"time runs forward: {time} < {self.time}")
        self.time = time
        for entity_id, b in self._beliefs.items():
            due = 0 if b.held else math.floor((time - b.last_diffused) / self.unseen_interval + 1e-9)
            if due > 0:
                diffused = diffuse(b, self.diffusion_std * math.sqrt(due), self.rng)
                self._beliefs[entity_id] = dataclasses.replace(
                    diffused, last_diffused=b.last_diffused + due * self.unseen_interval
                )

    def observe(self, time: float, fixation: np.ndarray, detections: Iterable[Detection]) -> None:
        """Incorporate the entities detected in one fixation at ``time``.

        Unknown ids are born, known ones updated (one batched model query),
        and both get ``last_seen = time``. Detections of a held object are
        ignored: its position is the palm, known better than any estimate.
        """
        self.advance_to(time)
        detections = list(detections)
        ids = [int(d[0]) for d in detections]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate entity ids in one observation: {ids}")
        born = [
            birth(i, kind, estimate, height, fixation, self.model, self.n_particles, self.rng, time)
            for i, (_, kind, estimate, height) in zip(ids, detections)
            if i not in self._beliefs
        ]
        tracked = [
            (self._beliefs[i], d[2]) for i, d in zip(ids, detections)
            if i in self._beliefs and not self._beliefs[i].held
        ]
        updated = _update_many([b for b, _ in tracked], [o for _, o in tracked], fixation, self.model, self.rng,
                               last_seen=time, last_diffused=time)
        for b in updated:
            self._beliefs[b.entity_id] = b
        for b in born:
            self._beliefs[b.entity_id] = b

    def hold(self, entity_id: int, palm_xy: np.ndarray, time: float) -> None:
        """A grasped object's belief is the palm: all particles at ``palm_xy``, held, not diffused.

        Call again whenever the palm moves; each call refreshes ``last_seen``.
        """
        self.advance_to(time)
        b = self._beliefs[entity_id]
        if b.kind != "object":
            raise ValueError(f"only objects can be held, entity {entity_id} is a {b.kind}")
        self._beliefs[entity_id] = pinned(b, palm_xy, time, held=True)

    def release(self, entity_id: int, xy: np.ndarray, time: float) -> None:
        """An object dropped on the table at ``xy`` (the palm position): pinned there, no longer held."""
        self.advance_to(time)
        self._beliefs[entity_id] = pinned(self._beliefs[entity_id], xy, time, held=False)

    def exclude(self, entity_id: int, centre, half_width: float, square: bool, time: float) -> None:
        """A reach that missed ``entity_id`` where its belief put it: see
        ``excluded``. A held object is known in the hand and keeps its
        belief."""
        self.advance_to(time)
        b = self._beliefs[entity_id]
        if not b.held:
            self._beliefs[entity_id] = excluded(b, centre, half_width, square, self.rng)

    def remove(self, entity_id: int) -> None:
        """Forget an entity (a placed object leaves the table and the memory)."""
        del self._beliefs[entity_id]
