"""Q-MDP option choice over a particle belief (paper §II-D-1, eqs. 2-3).

The learnt Q-values assume the arm knows where things are. At execution time
the location of the target entity is only known through a particle filter, so
an option whose success depends on that location is scored per particle
(eq. 3): ``cost(g, o) = Q(s, o)`` if particle ``g`` lies within the grasp
sensitivity of where the hand will be, else ``min_o' Q(s, o')`` (the option
failed). Summing the weights turns this into

    value(o) = p * Q(s, o) + (1 - p) * min_o' Q(s, o'),

where ``p`` is the belief mass within the threshold. Options whose outcome
does not depend on the target's true location keep ``Q(s, o)``.

Location-dependent options: ``graspObject`` (the object must be under the
palm) and ``releaseObject`` while grasping (the container must be under the
palm). Releasing with an empty hand is illegal whatever the belief, so it
keeps its Q-value. The paper notes that moves can fail too; we keep
``Q(s, o)`` for them, because ``p_location`` describes the target under the
hand's current position, which only a grasp or release there depends on.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from scipy.special import chndtr, ndtr

from gazedrake.arm_model.outcomes import FOOTPRINT_HALF_SIZE
from gazedrake.task_model import N_OPTIONS, ArmState, HandStatus, Option, side_xy


def location_dependent_options(state: ArmState) -> np.ndarray:
    """Boolean mask (5,) of options whose success needs the target under the palm."""
    mask = np.zeros(N_OPTIONS, dtype=bool)
    mask[Option.GRASP_OBJECT] = True
    mask[Option.RELEASE_OBJECT] = state.hand_status == HandStatus.GRASPING
    return mask


def option_values(q: np.ndarray, state: ArmState, p_location: float | np.ndarray) -> np.ndarray:
    """Eq. 3 values of every option in ``state`` for belief mass(es) ``p_location``.

    ``p_location`` may be a float or an array of any shape with values in
    [0, 1]; the result has shape ``np.shape(p_location) + (5,)``.
    """
    p = np.asarray(p_location, dtype=float)
    if np.any((p < 0) | (p > 1)) or np.any(np.isnan(p)):
        raise ValueError("p_location must lie in [0, 1]")
    q_row = np.asarray(q, dtype=float)[state.index]
    p_col = p[..., None]
    failed = q_row.min()
    mixed = p_col * q_row + (1.0 - p_col) * failed
    return np.where(location_dependent_options(state), mixed, q_row)


def choose_option(q: np.ndarray, state: ArmState, p_location: float) -> tuple[Option, float]:
    """Q-MDP option (eq. 3) for a single belief mass, with its expected value.

    Ties go to the lowest option index.
    """
    if np.ndim(p_location) != 0:
        raise ValueError("choose_option takes a scalar p_location; use option_values for arrays")
    values = option_values(q, state, p_location)
    best = int(np.argmax(values))
    return Option(best), float(values[best])


def particle_mass_within_batch(
    particles: np.ndarray, weights: np.ndarray, centres: np.ndarray, radius: float
) -> np.ndarray:
    """Normalised weight of particles within ``radius`` (inclusive) of each centre.

    ``particles`` (M, P, 2), ``weights`` (M, P), ``centres`` (M, 2) or (2,).
    Weights are divided by their sum per belief, so unnormalised weights are
    fine; each belief must have positive total weight. Returns (M,).
    """
    particles = np.asarray(particles, dtype=float)
    weights = np.asarray(weights, dtype=float)
    if particles.ndim != 3 or particles.shape[-1] != 2 or weights.shape != particles.shape[:2]:
        raise ValueError(f"need particles (M, P, 2) and weights (M, P), got "
                         f"{particles.shape} and {weights.shape}")
    offsets = particles - np.asarray(centres, dtype=float).reshape(-1, 1, 2)
    inside = np.einsum("mpi,mpi->mp", offsets, offsets) <= radius**2
    total = weights.sum(axis=1)
    if np.any(total <= 0):
        raise ValueError("every belief needs a positive total weight")
    return (weights * inside).sum(axis=1) / total


def particle_mass_within(
    particles: np.ndarray, weights: np.ndarray, centre: np.ndarray, radius: float
) -> float:
    """Single-belief form of :func:`particle_mass_within_batch`: (P, 2), (P,), (2,)."""
    particles = np.asarray(particles, dtype=float)
    weights = np.asarray(weights, dtype=float)
    return float(particle_mass_within_batch(particles[None], weights[None], centre, radius)[0])


def interp_on_even_grid(x: np.ndarray, grid: np.ndarray, values: np.ndarray, slopes: np.ndarray,
                        right: float) -> np.ndarray:
    """``np.interp(x, grid, values, right=right)``, for an evenly
    spaced ``grid`` (``np.linspace``) with ``slopes = np.diff(values) /
    np.diff(grid)``: the interval of each x comes from one division, corrected
    by a step where the grid's rounding puts x across a node, instead of
    a binary search per value (a third of the time on 10^5 values). Then, as
    ``np.interp`` does, ``slope * (x - node) + value`` inside, the node's value
    on a node, ``values[0]`` left of the grid, ``values[-1]`` at its end and
    ``right`` beyond. Finite x only."""
    x = np.asarray(x, dtype=float)
    last = grid.size - 1
    interval = np.clip((x * (last / grid[-1])).astype(np.intp), 0, last - 1)
    interval -= grid[interval] > x
    interval += grid[interval + 1] <= x
    np.clip(interval, 0, last - 1, out=interval)
    node = grid[interval]
    inside = slopes[interval] * (x - node) + values[interval]
    result = np.where(x == node, values[interval], inside)
    result = np.where(x < grid[0], values[0], result)
    result = np.where(x == grid[-1], values[-1], result)
    return np.where(x > grid[-1], right, result)


@dataclasses.dataclass(frozen=True)
class SuccessModel:
    """How likely an option aimed at a belief's mean is to succeed, given
    where the entity really is relative to that aim.

    The palm ends at the aim plus the controller's reach error, N(0,
    ``reach_error_std``^2) per table axis, and the outcome follows the
    task's rules (``outcomes``, as the world judges it): a grasp holds
    when the palm is within ``sensitivity`` of the object's centre (the
    magnet); a release places the object when the palm is over the
    container's footprint (within ``container_half_size`` of its centre on
    both axes). A grasp aims at the belief's mean; a release at the mean
    plus ``release_offset``. With a zero reach error both are those rules'
    indicator functions (on squared distances, for speed).
    """

    sensitivity: float
    reach_error_std: float = 0.0
    container_half_size: float = FOOTPRINT_HALF_SIZE
    release_offset: tuple = (0.0, 0.0)
    """Where a release aims in the table plane, from the container's
    estimated centre (m; ``arms.release_offset``). The diagram's model
    holds the right arm's; ``for_side`` gives each arm its own."""

    def for_side(self, side: str) -> SuccessModel:
        """The model of the arm on ``side``, this one being the right
        arm's: the release offset mirrored in y, as the arm controller
        mirrors its palm goal (``task_model.side_xy``)."""
        if side == "right" or not any(self.release_offset):
            return self
        return _mirrored(self)

    @functools.cached_property
    def _radial_table(self) -> tuple[np.ndarray, np.ndarray]:
        """P(|d + e| <= sensitivity) against |d|^2 on a grid: the noncentral
        chi-square cdf with 2 degrees of freedom, tabulated once so that a
        query is one interpolation."""
        sigma, s = self.reach_error_std, self.sensitivity
        squared = np.linspace(0.0, (s + 8.0 * sigma) ** 2, 2049)
        return squared, chndtr(s * s / sigma**2, 2, squared / sigma**2)

    @functools.cached_property
    def _radial_slopes(self) -> np.ndarray:
        """Slope of every interval of ``_radial_table``, as ``np.interp`` computes it."""
        grid, probability = self._radial_table
        return np.diff(probability) / np.diff(grid)

    def grasp_probability(self, squared_offsets: np.ndarray) -> np.ndarray:
        """P(success) of a grasp for objects at squared distances (m^2)
        from the aim, any shape."""
        squared_offsets = np.asarray(squared_offsets)
        if self.reach_error_std <= 0.0:
            return (squared_offsets <= self.sensitivity**2).astype(float)
        grid, probability = self._radial_table
        return interp_on_even_grid(squared_offsets, grid, probability, self._radial_slopes, right=0.0)

    def release_probability(self, offsets: np.ndarray) -> np.ndarray:
        """P(success) of a release for containers at ``offsets`` (..., 2)
        from the belief's mean (the release aims ``release_offset`` from
        there)."""
        offsets = np.asarray(offsets, dtype=float)
        return self.release_probability_xy(offsets[..., 0], offsets[..., 1])

    def release_probability_xy(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """``release_probability`` with the offsets given per axis (same
        values, bit for bit): two contiguous arrays of any one shape are
        much cheaper than a reduction over a last axis of length 2."""
        h, sigma = self.container_half_size, self.reach_error_std
        if any(self.release_offset):
            dx, dy = dx - self.release_offset[0], dy - self.release_offset[1]
        if sigma <= 0.0:
            return ((np.abs(dx) <= h) & (np.abs(dy) <= h)).astype(float)
        return self._axis_probability(dx) * self._axis_probability(dy)

    def _axis_probability(self, offset: np.ndarray) -> np.ndarray:
        """P(|offset + e| <= container_half_size) for the reach error e on one axis."""
        h, sigma = self.container_half_size, self.reach_error_std
        return ndtr((h - offset) / sigma) - ndtr((-h - offset) / sigma)

    def probability(self, offsets: np.ndarray, kind: str) -> np.ndarray:
        """P(success) for entities of ``kind`` at ``offsets`` (..., 2)."""
        offsets = np.asarray(offsets, dtype=float)
        if kind == "container":
            return self.release_probability(offsets)
        return self.grasp_probability(np.einsum("...i,...i->...", offsets, offsets))

    def mass(self, particles, weights, centre, kind: str) -> float:
        """p_location of a belief: its weighted P(success) of an option
        aimed at ``centre``."""
        weights = np.asarray(weights, dtype=float)
        offsets = np.asarray(particles, dtype=float) - np.asarray(centre, dtype=float)
        return float(np.clip(weights @ self.probability(offsets, kind) / weights.sum(), 0.0, 1.0))


@functools.cache
def _mirrored(success: SuccessModel) -> SuccessModel:
    """``success`` with its release offset mirrored to the left arm (one
    copy per model, so its tables are built once)."""
    return dataclasses.replace(success, release_offset=tuple(float(v) for v in side_xy(success.release_offset, "left")))


def location_probability(belief, success: SuccessModel) -> float:
    """p_location of a belief (``particle_filter.EntityBelief``): its
    success probability of an option aimed at its own mean, the number
    eq. 3 mixes the Q-values with. The one definition the Q-MDP policy and
    the gaze values share."""
    return success.mass(belief.particles, belief.weights, belief.mean, belief.kind)


@dataclasses.dataclass(frozen=True, eq=False)
class ArmModel:
    """The arm's task model, built once per trial and handed alike to the
    arm's policy (which chooses options by it) and to the gaze strategies
    (which predict the arm's choices by it): the SMDP's learnt Q-values
    (states x options, Tables I/II), the discount they were learnt with,
    and when the arm's grasps and releases succeed."""

    q: np.ndarray
    discount: float
    success: SuccessModel
