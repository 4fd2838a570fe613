"""Timing of the reward-based gaze decision (``RewardStrategy.decide``).

Figures: median and 95th percentile (ms) over repeated decisions with 5 and
10 entities in memory (two containers, the rest objects), 500 particles per
belief, 20 imaginary observations, five search points and a synthetic
405-cell observation model. The right arm is about to grasp an uncertain
object, the left about to release over its container, so both arms' V^p are
computed at every candidate. Target: median <= 1 ms at 10 entities.
``reward_horizon`` decides on the same scene with each arm's decision
after the next (the right arm's release over its container, the left
arm's grasp of another object; target: median <= 2 ms at 10 entities).
The ``reach_error`` figure takes the trials' success model (the default 3 mm
reach error smooths the grasp and release tests) instead of the bare 1 cm
sensitivity.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from gazedrake.arm_model.qmdp import SuccessModel
from gazedrake.arm_model.smdp import load_q
from gazedrake.decision.gaze_strategies import GazeProblem, HorizonRewardStrategy, RewardStrategy
from gazedrake.messages import ArmOutlook
from gazedrake.perception.memory.particle_filter import EntityBelief
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.repository import RepositoryPath
from gazedrake.task_model import ArmPosition, ArmState, HandStatus, TableStatus

EYE = np.array([0.063, -0.034, 0.341])
OBJECT_Z, CONTAINER_Z = 0.02, 0.015
N_PARTICLES, N_OBSERVATIONS = 500, 20
PROBLEM_SETTING = dict(fov_y_deg=50.0, aspect=320 / 240, fixation_cycle_time=0.75, diffusion_std=0.01,
                       unseen_interval=3.0)
"""The camera, gaze and memory of the problem the recorded figures were measured on (its view is
wider than the default camera's 38.6 degrees), kept so that they stay comparable."""
POLICY = RepositoryPath("models/arm_policy.npz")
TRIAL_SUCCESS = SuccessModel(0.01, 0.003)
SEARCH_POINTS = np.array([[0.45, 0.0, 0.0], [0.35, -0.2, 0.0], [0.35, 0.2, 0.0],
                          [0.55, -0.2, 0.0], [0.55, 0.2, 0.0]])


def _belief(entity_id: int, kind: str, centre, spread: float, rng: np.random.Generator) -> EntityBelief:
    particles = np.asarray(centre) + spread * rng.standard_normal((N_PARTICLES, 2))
    height = CONTAINER_Z if kind == "container" else OBJECT_Z
    return EntityBelief(entity_id, kind, height, particles, np.full(N_PARTICLES, 1 / N_PARTICLES), 0.0, 0.0)


def scene(n_entities: int, rng: np.random.Generator, q: np.ndarray, model: ObservationModel) -> GazeProblem:
    """A decision with ``n_entities`` beliefs (ids 0, 1 the containers) and both arms gated."""
    containers = [_belief(0, "container", (0.35, -0.3), 0.01, rng), _belief(1, "container", (0.35, 0.3), 0.01, rng)]
    objects = [_belief(k, "object", (rng.uniform(0.3, 0.6), rng.uniform(-0.3, 0.3)), 0.015, rng)
               for k in range(2, n_entities)]
    to_grasp = ArmState(ArmPosition.ON_OBJECT, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
    to_release = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
    then_release = ArmState(ArmPosition.ON_CONTAINER, HandStatus.GRASPING, TableStatus.OBJECTS_ON_TABLE)
    arms = (ArmOutlook("right", to_grasp, 2, decision_at=10.0, then_state=then_release, then_entity_id=0,
                       then_at=14.0),
            ArmOutlook("left", to_release, 1, decision_at=10.0, then_state=to_grasp,
                       then_entity_id=min(3, n_entities - 1), then_at=16.0))
    regions = {"right": np.array([[0.45, -0.2, 0.0]]), "left": np.array([[0.45, 0.2, 0.0]])}
    return GazeProblem(
        time=10.0, arms=arms, beliefs=tuple(containers + objects), search_points=SEARCH_POINTS,
        spawn_staleness={side: np.full(len(cells), 5.0) for side, cells in regions.items()}, spawn_regions=regions,
        container_views={side: np.zeros(len(SEARCH_POINTS), bool) for side in regions},
        eye_position=EYE,
        q=q, model=model, rng=rng, n_observations=N_OBSERVATIONS, **PROBLEM_SETTING,
    )


def _decision_ms(problem: GazeProblem, repeats: int, strategy=None) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU time (ms) of each decision; every call gets a fresh copy of the
    problem, so nothing the problem caches (views, candidates) carries over between
    calls. CPU time counts this process only, so it moves less than wall time when
    other jobs load the machine. ``strategy`` defaults to reward's."""
    strategy = strategy or RewardStrategy()
    strategy.decide(dataclasses.replace(problem))  # warm-up
    wall, cpu = np.empty(repeats), np.empty(repeats)
    for k in range(repeats):
        fresh = dataclasses.replace(problem)
        start, cpu_start = time.perf_counter(), time.process_time()
        strategy.decide(fresh)
        wall[k], cpu[k] = time.perf_counter() - start, time.process_time() - cpu_start
    return wall * 1e3, cpu * 1e3


def run(repeats: int = 100, seed: int = 0) -> dict[str, float]:
    """Measure and return the figures (ms)."""
    rng = np.random.default_rng(seed)
    q = load_q(POLICY).q
    model = ObservationModel.synthetic(EYE)
    figures = {}
    for n_entities in (5, 10):
        times, cpu = _decision_ms(scene(n_entities, rng, q, model), repeats)
        figures[f"reward_decide_{n_entities}_entities_median_ms"] = float(np.median(times))
        figures[f"reward_decide_{n_entities}_entities_p95_ms"] = float(np.percentile(times, 95))
        figures[f"reward_decide_{n_entities}_entities_cpu_median_ms"] = float(np.median(cpu))
    with_reach_error = dataclasses.replace(scene(10, rng, q, model), success=TRIAL_SUCCESS)
    times, cpu = _decision_ms(with_reach_error, repeats)
    figures["reward_decide_10_entities_reach_error_median_ms"] = float(np.median(times))
    figures["reward_decide_10_entities_reach_error_cpu_median_ms"] = float(np.median(cpu))
    times, cpu = _decision_ms(scene(10, rng, q, model), repeats, HorizonRewardStrategy())
    figures["reward_horizon_decide_10_entities_median_ms"] = float(np.median(times))
    figures["reward_horizon_decide_10_entities_cpu_median_ms"] = float(np.median(cpu))
    return figures


if __name__ == "__main__":
    for name, value in run().items():
        print(f"{name}: {value:.3f}")
