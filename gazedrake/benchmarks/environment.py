"""Steps per second of the Gymnasium environment (``rl.environment``).

The figure a learner's budget is counted in: whole episodes of the
default length with the projection detector, each action drawn uniformly
among the valid ones (the cost of the policy itself left out), resets
counted in. One short episode first compiles, or loads from numba's
cache, the kernels the trial calls, so that no compilation lands on the
clock (as ``trial.WarmKernels`` does for a trial). CPU time is the
process's, which moves less than wall time when other jobs load the
machine.
"""

import time

import gymnasium
import numpy as np

from gazedrake.rl.environment import ENV_ID

WARM_UP_SECONDS = 20.0
"""Simulated seconds of the untimed episode that compiles the kernels."""


def _episode(env, seed: int, rng) -> int:
    """Runs one episode of ``seed`` with random valid actions; its steps."""
    _, info = env.reset(seed=seed)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
        steps, done = steps + 1, terminated or truncated
    return steps


def run(episodes=2, seconds=300.0) -> dict:
    """Figures for ``episodes`` episodes of ``seconds`` (seeds 0, 1, ...)."""
    rng = np.random.default_rng(0)
    warm_up = gymnasium.make(ENV_ID, duration=WARM_UP_SECONDS, detector="projection")
    _episode(warm_up, 0, rng)
    warm_up.close()
    env = gymnasium.make(ENV_ID, duration=seconds, detector="projection")
    start, cpu_start = time.perf_counter(), time.process_time()
    steps = sum(_episode(env, seed, rng) for seed in range(episodes))
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    env.close()
    return {"episodes": episodes, "episode_s": seconds, "steps": steps, "wall_s": wall, "cpu_s": cpu,
            "steps_per_s": steps / wall, "cpu_steps_per_s": steps / cpu,
            "steps_per_episode": steps / episodes}
