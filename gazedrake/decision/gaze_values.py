"""Value of information of a fixation (paper §II-D-2, eqs. 4-8), vectorised.

An arm's Q-MDP choice (eqs. 2-3) depends on how sure it is that the entity it
will act on lies under the palm. A look can sharpen that belief before the
arm commits; these functions say how much a look is worth to each arm.

Definitions
-----------
Outlook (:class:`gazedrake.messages.ArmOutlook`, published by each arm)
    ``state`` is the ArmState of the decision the arm faces next: if an
    option is under way, the state it ends in when it succeeds at its current
    goal. ``entity_id`` is the entity whose location gates that decision: the
    target object when the next choice is graspObject vs moveToObject (from
    onObject / empty), the container when it is releaseObject (from
    onContainer / grasping), -1 when the next decision is gated by no
    location. ``needs_search``: the arm knows no object on its side, or needs
    its container and has never seen it.

p_location of a belief
    The options re-target to the belief mean, so the hand ends at the mean
    plus the arm's reach error and succeeds when the entity is within the
    sensitivity of the palm (a grasp, §II-A) or the palm is over the
    container's footprint (a release): the weighted success probability of
    its particles (``qmdp.SuccessModel``; with no reach error, the mass
    within the sensitivity of the mean).

V^o (:func:`current_value`)
    max_o of eq. 3 at p_location: ``qmdp.option_values`` gates graspObject,
    and releaseObject while grasping, by p; p = 1 when ``entity_id`` is -1.

V^p (:func:`fixation_values`, eq. 8)
    For a candidate fixation p that sees the gating entity: draw M imaginary
    observations. Each picks a particle g (with replacement, with probability
    its weight; with the uniform weights of a resampled filter this is the
    paper's "particles g_i are uniformly selected") and samples the
    observation model at (p, g at the belief's height). Each observation
    reweights every particle by its likelihood at (p, particle) (eq. 8's
    weight(g, omega)); p_omega is the posterior mass within the sensitivity of
    the posterior mean, and V^p = mean over omega of max_o eq. 3 at p_omega.
    Drawing g by weight makes the mean over omega a Monte Carlo estimate of
    eq. 6's sum weighted by P(omega | bel, p). A candidate that does not see
    the entity leaves the belief as it is: V^p = V^o. Whether it sees the
    entity is decided at the belief mean.

Gain (:class:`ArmGain`, eqs. 4-7)
    gain = max_p V^p - V^o; gaze goes to the arm with the largest gain
    (eq. 4), at its best p (eq. 7).

Search value (:func:`search_value`; the paper is silent)
    An arm with ``needs_search`` cannot act until a new entity turns up. A
    search fixation whose view covers the arm's side finds one with
    probability p_new = 1 - exp(-staleness * rate). Staleness is counted in
    objects: how many the robot expects to have appeared since any part of
    that view was last seen (inf: never), by the task's rule it knows (the
    initial objects, one every spawn period, one after each of its
    placements). Each lands on one side or the other with probability 1/2,
    so with ``NEW_OBJECT_RATE`` = ln 2, p_new = 1 - 2^-staleness is the
    chance that at least one of them is on the arm's side. Finding it now
    rather than after one
    more search cycle is worth V_known - V_unknown, with
    V_known = max_o Q(state with objectsOnTable, o) and
    V_unknown = -1 + gamma**tau * V_known (one more option-like step of
    reward -1 lasting the fixation cycle time tau). The value of the search
    fixation is p_new * (V_known - V_unknown); the arm's V^o is V_unknown, so
    V^p at a covering search point is V_unknown + search value.

Expected uncertainty reduction (:func:`uncertainty_reduction`, for the
``uncertainty`` strategy): trace(cov) - E_omega[trace(cov | omega)] with the
same imaginary observations.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from gazedrake.arm_model.qmdp import (
    SuccessModel,
    location_dependent_options,
    location_probability,
)
from gazedrake.decision import imagination_kernels as kernels
from gazedrake.messages import ArmOutlook
from gazedrake.perception.estimation.triangulation import pose_keys
from gazedrake.perception.memory.particle_filter import MIN_REPEAT_WEIGHT, EntityBelief, repeat_weight
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.task_model import ArmState, TableStatus

NEW_OBJECT_RATE = float(np.log(2.0))
"""Rate of new entities on one side per object expected to have appeared:
each lands on either side with probability 1/2, so 1 - exp(-k rate) =
1 - 2^-k."""

SEARCH_STEP_REWARD = -1.0
"""Reward of the extra search cycle in V_unknown: one option's reward (§II-C)."""


@dataclasses.dataclass(frozen=True, eq=False)
class ArmGain:
    """One arm's V^o (``current``) and V^p per candidate (``values``, (C,))."""

    side: str
    current: float
    values: np.ndarray

    @property
    def best(self) -> int:
        """Index of the candidate with the largest V^p (eq. 7); ties: the first."""
        return int(np.argmax(self.values))

    @property
    def gain(self) -> float:
        """max_p V^p - V^o (eq. 5)."""
        return float(self.values[self.best] - self.current)


def select_arm(gains: Sequence[ArmGain]) -> int:
    """Index of the arm with the largest gain (eq. 4); ties: the first."""
    return int(np.argmax([g.gain for g in gains]))


def best_value(q: np.ndarray, state: ArmState, p_location: float | np.ndarray) -> np.ndarray:
    """max_o of eq. 3 for belief mass(es) ``p_location`` (clipped into [0, 1]).

    The values of ``qmdp.option_values`` with the same arithmetic, without
    its range check (the clip makes every mass valid) and without building
    the (..., 5) table: the options that need the entity under the palm
    share one mixed value, the best of the others is a constant."""
    p = np.clip(np.asarray(p_location, dtype=float), 0.0, 1.0)
    if np.isnan(p).any():
        raise ValueError("p_location must lie in [0, 1]")
    q_row = np.asarray(q, dtype=float)[state.index]
    gated_values, failed, ungated_best = _option_split(q_row.tobytes(), state)
    best = (p[..., None] * gated_values + (1.0 - p[..., None]) * failed).max(axis=-1)
    if ungated_best is not None:
        best = np.maximum(best, ungated_best)
    return best


@functools.lru_cache(maxsize=64)
def _option_split(q_row_bytes: bytes, state: ArmState) -> tuple[np.ndarray, np.float64, np.float64 | None]:
    """``best_value``'s constants of ``state``'s Q row (given as its float64
    bytes, so the cache is exact): the values of the options the location
    gates (read-only), the failed option's value (the row's minimum) and the
    best ungated value (None when every option is gated)."""
    q_row = np.frombuffer(q_row_bytes, dtype=float)
    gated = location_dependent_options(state)
    gated_values = q_row[gated]
    gated_values.setflags(write=False)
    return gated_values, q_row.min(), None if gated.all() else q_row[~gated].max()


def current_value(
    q: np.ndarray, outlook: ArmOutlook, belief: EntityBelief | None, success: SuccessModel
) -> float:
    """V^o: eq. 3's best value now (``belief`` may be None when entity_id is -1)."""
    if outlook.entity_id < 0:
        return float(best_value(q, outlook.state, 1.0))
    return float(best_value(q, outlook.state, location_probability(belief, success)))


def _draw_particles(weights: np.ndarray, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Particle indices of ``shape`` drawn with replacement with probability ``weights``."""
    cumulative = np.cumsum(weights)
    picks = np.searchsorted(cumulative, rng.random(shape) * cumulative[-1], side="right")
    return np.minimum(picks, weights.size - 1)


def imaginary_observations(
    belief: EntityBelief,
    fixations: np.ndarray,
    model: ObservationModel,
    n_observations: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """M imaginary estimates of the entity per fixation, shape (C, M, 2).

    Each picks a particle by weight and draws from the Gaussian the memory
    would weigh it by: the model's at (fixation, that particle at the
    belief's height), as ``model.sample`` draws it, its covariance inflated
    by the look's repeat weight (``repeat_weights``).
    """
    fixations = np.atleast_2d(np.asarray(fixations, dtype=float))
    cells = _particle_cells(belief, fixations, model)
    return _sample_observations(belief, cells, model, n_observations, rng, repeat_weights(belief, fixations, model,
                                                                                           cells))


def _particle_cells(belief: EntityBelief, fixations: np.ndarray, model: ObservationModel) -> np.ndarray:
    """Model cell (C, P) of every (fixation, particle at the belief's height)."""
    positions = np.empty((belief.particles.shape[0], 3))
    positions[:, :2] = belief.particles
    positions[:, 2] = belief.height
    return model.pair_cells(fixations, positions)


def _sample_observations(belief: EntityBelief, cells: np.ndarray, model: ObservationModel, n_observations: int,
                         rng: np.random.Generator, repeat: np.ndarray) -> np.ndarray:
    """``imaginary_observations`` given the cells (C, P) of every (fixation,
    particle) and their repeat weights (C, P)."""
    n_fixations = cells.shape[0]
    picks = _draw_particles(belief.weights, (n_fixations, n_observations), rng)
    xy = belief.particles[picks.ravel()]
    pairs = (np.arange(n_fixations)[:, None], picks)
    spread = 1.0 if np.all(repeat == 1.0) else 1.0 / np.sqrt(repeat[pairs].ravel())
    return model.sample_in_cells(cells[pairs].ravel(), xy, rng, spread).reshape(n_fixations, n_observations, 2)


class ImaginedBeliefs(NamedTuple):
    """Posteriors after each imaginary observation.

    ``particles`` (P', 2) are the belief's particles of positive weight;
    ``weights`` (C, M, P') the normalised posterior weights after observation
    m at fixation c; ``means`` (C, M, 2) the posterior means.
    """

    particles: np.ndarray
    weights: np.ndarray
    means: np.ndarray


def repeat_weights(belief: EntityBelief, fixations: np.ndarray, model: ObservationModel,
                   cells: np.ndarray | None = None) -> np.ndarray:
    """(C, P): the repeat weight the memory would give a look from each
    fixation, per particle (``particle_filter.repeat_weight`` of the
    sighting's number from that pose and the shared fraction of the
    particle's cell, floored at ``MIN_REPEAT_WEIGHT``); ``cells`` (C, P):
    the pairs' cells, when known (``_particle_cells``)."""
    shape = (fixations.shape[0], belief.particles.shape[0])
    if not belief.pose_sightings:
        return np.ones(shape)  # a first sighting weighs 1 whatever the shared fraction
    sightings = dict(belief.pose_sightings)
    repeats = np.array([sightings.get(key, 0) + 1 for key in pose_keys(fixations).tolist()])
    if np.all(repeats <= 1):
        return np.ones(shape)
    cells = _particle_cells(belief, fixations, model) if cells is None else cells
    weights = repeat_weight(np.broadcast_to(repeats[:, None], shape), model.shared_fractions[cells])
    return np.maximum(weights, MIN_REPEAT_WEIGHT)


def imagined_beliefs(
    belief: EntityBelief, fixations: np.ndarray, observations: np.ndarray, model: ObservationModel
) -> ImaginedBeliefs:
    """Posterior of ``belief`` after each observation (C, M, 2) made at its fixation (C, 3).

    weight(g, omega) ∝ weight(g) * N(omega; g + cell mean, cell cov), the cell
    looked up at (fixation, g) as in ``ObservationModel.log_likelihood``. The
    log weights come from one compiled loop over (C, M, P)
    (``imagination_kernels.log_posteriors``), each row shifted so that its
    maximum is 0, then one numpy ``exp`` and a compiled normalisation that
    also gives the means; all in float64. Every imaginary observation is
    drawn from one of the particles, so some particle always explains it
    (reweight's re-seed case does not arise). As in the memory, a look from
    a pose the entity was already seen from weighs each particle by the
    Gaussian with its covariance inflated by the repeat weight
    (``particle_filter.repeat_log_likelihood``).
    """
    fixations = np.atleast_2d(np.asarray(fixations, dtype=float))
    cells = _particle_cells(belief, fixations, model)
    return _posteriors(belief, fixations, np.asarray(observations, dtype=float), model, cells,
                       repeat_weights(belief, fixations, model, cells))


def _posteriors(belief: EntityBelief, fixations: np.ndarray, observations: np.ndarray, model: ObservationModel,
                cells: np.ndarray, repeat: np.ndarray) -> ImaginedBeliefs:
    """``imagined_beliefs`` given the cells (C, P) of every (fixation, particle)
    and their repeat weights (C, P) (``repeat_weights``)."""
    keep = belief.weights > 0
    particles = np.ascontiguousarray(belief.particles[keep], dtype=float)
    repeat = np.asarray(repeat, dtype=float)
    if not keep.all():
        cells = np.ascontiguousarray(cells[:, keep])
        repeat = repeat[:, keep]
    repeat = np.ascontiguousarray(repeat)
    weights = np.empty(observations.shape[:2] + (particles.shape[0],))
    kernels.log_posteriors(np.ascontiguousarray(observations[..., 0]), np.ascontiguousarray(observations[..., 1]),
                           cells, model.cell_precisions, particles, repeat, np.log(belief.weights[keep]), weights)
    np.exp(weights, out=weights)
    means = np.empty(observations.shape)
    kernels.normalise_and_mean(weights, particles, means)
    return ImaginedBeliefs(particles, weights, means)


def imagined_location_probability(imagined: ImaginedBeliefs, success: SuccessModel,
                                  kind: str = "object") -> np.ndarray:
    """p_omega (C, M): posterior success probability of an option aimed at each posterior mean
    (a release at the mean plus the model's release offset: ``SuccessModel.probability``
    of every particle's offset from the aim, weighted by the posterior), one compiled loop
    (``imagination_kernels.success_masses``)."""
    scale, slopes, intercepts = _radial_lines(success) if success.reach_error_std > 0.0 else (0.0, _NO_LINES, _NO_LINES)
    code = kernels.KIND_CONTAINER if kind == "container" else kernels.KIND_OBJECT
    aims = imagined.means
    if kind == "container" and any(success.release_offset):
        aims = aims + np.asarray(success.release_offset)
    return kernels.success_masses(
        np.ascontiguousarray(imagined.weights, dtype=float), np.ascontiguousarray(imagined.particles, dtype=float),
        np.ascontiguousarray(aims, dtype=float), code, float(success.sensitivity),
        float(success.reach_error_std), float(success.container_half_size), scale, slopes, intercepts)


_NO_LINES = np.zeros(1)


@functools.lru_cache(maxsize=8)
def _radial_lines(success: SuccessModel) -> tuple[float, np.ndarray, np.ndarray]:
    """``imagination_kernels.radial_lines`` of the success model's radial table."""
    return kernels.radial_lines(*success._radial_table)


def imagined_trace(imagined: ImaginedBeliefs) -> np.ndarray:
    """trace of each posterior covariance, (C, M)."""
    origin = imagined.particles.mean(axis=0)
    particles = imagined.particles - origin
    means = imagined.means - origin
    second_moment = imagined.weights @ np.einsum("pi,pi->p", particles, particles)
    return second_moment - np.einsum("cmi,cmi->cm", means, means)


def imagine_at(
    belief: EntityBelief, fixations: np.ndarray, model: ObservationModel, n_observations: int,
    rng: np.random.Generator, repeat: np.ndarray | None = None,
) -> ImaginedBeliefs:
    """``imaginary_observations`` at ``fixations`` (C, 3) and the posteriors they give
    (``imagined_beliefs``): the same draws from ``rng`` and the same values, the
    cells of every (fixation, particle) looked up once for both. ``repeat``
    (C, P): the pairs' ``repeat_weights`` when the caller has them."""
    cells = _particle_cells(belief, fixations, model)
    if repeat is None:
        repeat = repeat_weights(belief, fixations, model, cells)
    observations = _sample_observations(belief, cells, model, n_observations, rng, repeat)
    return _posteriors(belief, fixations, observations, model, cells, repeat)


def fixation_values(
    q: np.ndarray,
    outlook: ArmOutlook,
    belief: EntityBelief | None,
    fixations: np.ndarray,
    model: ObservationModel,
    n_observations: int,
    success: SuccessModel,
    rng: np.random.Generator,
    in_view: np.ndarray,
    current: float | None = None,
) -> np.ndarray:
    """V^p (C,) of eq. 8 for each candidate fixation (C, 3).

    ``in_view`` (C,) says which candidates see the gating entity; the others,
    and every candidate when the outlook has no gating entity, get V^o
    (``current``, computed when not given).
    """
    fixations = np.atleast_2d(np.asarray(fixations, dtype=float))
    if current is None:
        current = current_value(q, outlook, belief, success)
    values = np.full(fixations.shape[0], current)
    seeing = np.flatnonzero(in_view) if outlook.entity_id >= 0 else np.empty(0, dtype=int)
    if seeing.size:
        imagined = imagine_at(belief, fixations[seeing], model, n_observations, rng)
        p_omega = imagined_location_probability(imagined, success, belief.kind)
        values[seeing] = best_value(q, outlook.state, p_omega).mean(axis=-1)
    return values


def uncertainty_reduction(
    belief: EntityBelief,
    fixations: np.ndarray,
    model: ObservationModel,
    n_observations: int,
    rng: np.random.Generator,
    in_view: np.ndarray,
) -> np.ndarray:
    """trace(cov) - E_omega[trace(cov | omega)] per candidate fixation, (C,); 0 out of view."""
    fixations = np.atleast_2d(np.asarray(fixations, dtype=float))
    reduction = np.zeros(fixations.shape[0])
    prior = float(np.trace(belief.covariance))
    seeing = np.flatnonzero(in_view)
    if seeing.size and prior > 0.0:
        imagined = imagine_at(belief, fixations[seeing], model, n_observations, rng)
        reduction[seeing] = prior - imagined_trace(imagined).mean(axis=-1)
    return reduction


def new_entity_probability(staleness: np.ndarray, rate: float = NEW_OBJECT_RATE) -> np.ndarray:
    """p_new = 1 - exp(-staleness * rate) for a staleness in expected new
    objects (see the module docstring): 1 - 2^-staleness at the default."""
    staleness = np.asarray(staleness, dtype=float)
    if rate <= 0.0 or not (staleness >= 0.0).all():  # a NaN fails the comparison too
        raise ValueError("need rate > 0 and staleness >= 0 (inf: never seen)")
    return -np.expm1(-staleness * rate)


def known_value(q: np.ndarray, state: ArmState) -> float:
    """V_known: max_o Q of ``state`` with an object on the table."""
    known = dataclasses.replace(state, table_status=TableStatus.OBJECTS_ON_TABLE)
    return float(np.asarray(q)[known.index].max())


def unknown_value(q: np.ndarray, state: ArmState, gamma: float, cycle_time: float) -> float:
    """V_unknown = -1 + gamma**tau * V_known: the same start one search cycle later."""
    return SEARCH_STEP_REWARD + gamma**cycle_time * known_value(q, state)


def search_value(
    q: np.ndarray,
    outlook: ArmOutlook,
    staleness: np.ndarray,
    covers_side: np.ndarray,
    rate: float,
    cycle_time: float,
    gamma: float,
) -> np.ndarray:
    """p_new * (V_known - V_unknown) per search point (S,), 0 where the view
    misses the arm's side (``covers_side`` (S,) bool) or the arm needs no search."""
    p_new = new_entity_probability(staleness, rate)
    if not outlook.needs_search:
        return np.zeros(p_new.shape)
    worth = known_value(q, outlook.state) - unknown_value(q, outlook.state, gamma, cycle_time)
    return np.where(covers_side, p_new * worth, 0.0)
