"""How many particles: accuracy against cost of the visual memory.

For each particle count, runs the same seeded sequences of observations of
one object (drawn from the learnt observation model at fixations scattered
over the table, foveal and peripheral) through a filter, and measures the
error of the belief mean, the error of the quantity the decisions use (the
belief mass within the grasp sensitivity of the mean, against a 5000-particle
reference on the same observations), and the time of one memory update with
10 entities.
"""

import time

import numpy as np

from gazedrake.arm_model.qmdp import particle_mass_within
from gazedrake.perception.memory.particle_filter import VisualMemory, birth, update
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.scenario import PerceptionConfig, RepositoryPath, Scenario

UNSEEN_DIFFUSION = {"diffusion_std": PerceptionConfig().diffusion_std,
                    "unseen_interval": PerceptionConfig().unseen_interval}
"""The Scenario's unseen-diffusion rule."""

COUNTS = (50, 100, 200, 500, 1000, 2000)
REFERENCE_COUNT = 5000
HEIGHT = 0.02


def _sequence(model, rng):
    """One to three observations of an object from fixations up to about
    15 cm away, so that beliefs range from vague to sharp."""
    n_observations = int(rng.integers(1, 4))
    truth = np.array([rng.uniform(0.2, 0.3), rng.uniform(-0.16, 0.16)])
    fixations = np.column_stack([truth + rng.normal(0, 0.1, (n_observations,
                                                              2)),
                                 np.full(n_observations, HEIGHT)])
    position = np.array([[*truth, HEIGHT]])
    observations = [model.sample(f, position, rng)[0] for f in fixations]
    return truth, fixations, observations


def _filter(model, fixations, observations, n, seed):
    rng = np.random.default_rng(seed)
    belief = birth(0, "object", observations[0], HEIGHT, fixations[0], model,
                   n, rng, 0.0)
    for fixation, observation in zip(fixations[1:], observations[1:]):
        belief = update(belief, observation, fixation, model, rng)
    return belief


def _mass(belief, sensitivity):
    return particle_mass_within(belief.particles, belief.weights,
                                belief.mean, sensitivity)


def _update_time(model, n, repeats=50):
    rng = np.random.default_rng(0)
    memory = VisualMemory(model, n, rng=rng, **UNSEEN_DIFFUSION)
    fixation = np.array([0.25, 0.0, HEIGHT])
    detections = [(i, "object", np.array([0.2 + 0.01 * i, 0.1 - 0.02 * i]),
                   HEIGHT) for i in range(10)]
    memory.observe(0.0, fixation, detections)
    times = []
    for k in range(repeats):
        start = time.perf_counter()
        memory.observe(0.01 * (k + 1), fixation, detections)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def run(sequences=200, seed=0) -> dict:
    model = ObservationModel.load(RepositoryPath(
        Scenario().perception.model_file))
    sensitivity = Scenario().task.grasp_sensitivity
    rng = np.random.default_rng(seed)
    runs = [_sequence(model, rng) for _ in range(sequences)]
    reference = [_mass(_filter(model, f, o, REFERENCE_COUNT, i), sensitivity)
                 for i, (_, f, o) in enumerate(runs)]
    figures = {"reference_mass_mean": float(np.mean(reference))}
    for n in COUNTS:
        beliefs = [_filter(model, f, o, n, i)
                   for i, (_, f, o) in enumerate(runs)]
        errors = [np.linalg.norm(b.mean - truth)
                  for b, (truth, _, _) in zip(beliefs, runs)]
        mass_errors = np.abs(np.array([_mass(b, sensitivity)
                                       for b in beliefs]) - reference)
        figures[f"P{n}_mean_error_mm"] = 1000 * float(np.mean(errors))
        figures[f"P{n}_mass_error"] = float(np.mean(mass_errors))
        figures[f"P{n}_update_10_entities_ms"] = 1000 * _update_time(model, n)
    return figures
