"""Timing of the particle-filter visual memory and the observation model.

Figures, all medians over repeats on a synthetic model with the default
405-cell grid:

- one ``VisualMemory.observe`` of 10 entities x 500 particles (target < 1 ms),
  also per entity and per particle;
- ``ObservationModel.sample`` and ``log_likelihood`` for 10 x 20 x 500 queries,
  the size of one gaze decision (10 entities, 20 imaginary observations each,
  500 particles weighed per observation), also per query.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from gazedrake.perception.memory.particle_filter import VisualMemory
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.scenario import PerceptionConfig

UNSEEN_DIFFUSION = {"diffusion_std": PerceptionConfig().diffusion_std,
                    "unseen_interval": PerceptionConfig().unseen_interval}
"""The Scenario's unseen-diffusion rule."""

EYE = np.array([0.06, -0.034, 0.34])
TABLE_Z = -0.063
N_ENTITIES, N_OBSERVATIONS, N_PARTICLES = 10, 20, 500


def _median_seconds(call: Callable[[int], object], repeats: int) -> float:
    """Median wall time of ``call(k)`` for k in range(repeats)."""
    times = []
    for k in range(repeats):
        start = time.perf_counter()
        call(k)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Entity centres (E, 3) spread over the table and a fixation (3,) among them."""
    xy = np.column_stack([rng.uniform(0.33, 0.6, N_ENTITIES), rng.uniform(-0.2, 0.2, N_ENTITIES)])
    return np.column_stack([xy, np.full(N_ENTITIES, TABLE_Z)]), np.array([0.45, 0.0, TABLE_Z])


def _observe_seconds(model: ObservationModel, rng: np.random.Generator, repeats: int) -> float:
    truths, fixation = _scene(rng)
    memory = VisualMemory(model, N_PARTICLES, rng=rng, **UNSEEN_DIFFUSION)

    def detections():
        estimates = model.sample(fixation, truths, rng)
        return [(i, "object", estimates[i], TABLE_Z) for i in range(N_ENTITIES)]

    memory.observe(0.0, fixation, detections())
    batches = [detections() for _ in range(repeats)]
    return _median_seconds(lambda k: memory.observe(0.01 * (k + 1), fixation, batches[k]), repeats)


def _query_seconds(model: ObservationModel, rng: np.random.Generator, repeats: int) -> tuple[float, float]:
    truths, _ = _scene(rng)
    n = N_ENTITIES * N_OBSERVATIONS * N_PARTICLES
    per_entity = np.repeat(np.arange(N_ENTITIES), N_OBSERVATIONS * N_PARTICLES)
    fixations = truths[per_entity]
    particles = fixations + np.column_stack([rng.normal(0.0, 0.01, (n, 2)), np.zeros(n)])
    observations = model.sample(fixations, particles, rng)
    sample = _median_seconds(lambda _: model.sample(fixations, particles, rng), repeats)
    log_likelihood = _median_seconds(lambda _: model.log_likelihood(observations, fixations, particles), repeats)
    return sample, log_likelihood


def run(repeats: int = 200, seed: int = 0) -> dict[str, float]:
    """Measure and return the figures (ms for batches, us per item)."""
    rng = np.random.default_rng(seed)
    model = ObservationModel.synthetic(EYE)
    observe = _observe_seconds(model, rng, repeats)
    sample, log_likelihood = _query_seconds(model, rng, max(repeats // 10, 5))
    n_queries = N_ENTITIES * N_OBSERVATIONS * N_PARTICLES
    return {
        "observe_10x500_ms": observe * 1e3,
        "observe_per_entity_us": observe * 1e6 / N_ENTITIES,
        "observe_per_particle_us": observe * 1e6 / (N_ENTITIES * N_PARTICLES),
        "sample_10x20x500_ms": sample * 1e3,
        "sample_per_query_us": sample * 1e6 / n_queries,
        "log_likelihood_10x20x500_ms": log_likelihood * 1e3,
        "log_likelihood_per_query_us": log_likelihood * 1e6 / n_queries,
    }
