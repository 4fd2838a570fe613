"""What the training of a gaze policy (``rl.training``) sets up without
the RL library: the training trials' seeds, never the studies' evaluation
seeds, and the flat observation numpy inference rebuilds. The training
itself needs the rl extra and hours of CPU, so no test runs it; a smoke
run is ``scripts/train_gaze_policy.py --steps 4096 --label smoke``."""

import gymnasium
import numpy as np

from gazedrake.decision.learnt_policy import flatten_observation
from gazedrake.rl.environment import ENV_ID
from gazedrake.rl.training import TRAINING_SEED_START, VALIDATION_SEEDS, FlatObservation, TrainingRun, TrialSeeds

EVALUATION_SEEDS = range(15)
"""The studies' trial seeds (15 trials a condition, seeds 0-14)."""


def _seeds(run_seed, env_index, episodes=3):
    env = TrialSeeds(gymnasium.make(ENV_ID, duration=2.0), run_seed=run_seed, env_index=env_index)
    seeds = [env.reset(seed=0)[1]["trial_seed"] for _ in range(episodes)]
    env.close()
    return seeds


def test_training_trials_never_take_an_evaluation_or_validation_seed_and_repeat_with_the_run_seed():
    seeds = _seeds(run_seed=0, env_index=0)
    assert all(seed >= TRAINING_SEED_START for seed in seeds)
    assert not set(seeds) & (set(EVALUATION_SEEDS) | set(VALIDATION_SEEDS))
    assert len(set(seeds)) == len(seeds)
    assert _seeds(run_seed=0, env_index=0) == seeds
    assert not set(_seeds(run_seed=0, env_index=1)) & set(seeds)
    assert not set(_seeds(run_seed=1, env_index=0)) & set(seeds)
    assert max(VALIDATION_SEEDS) < TRAINING_SEED_START and min(VALIDATION_SEEDS) > max(EVALUATION_SEEDS)


def test_the_flat_observation_is_the_one_numpy_inference_rebuilds():
    env = gymnasium.make(ENV_ID, duration=2.0)
    flat = FlatObservation(env)
    observation, _ = env.reset(seed=3)
    flat_observation, _ = flat.reset(seed=3)
    np.testing.assert_array_equal(flat_observation, flatten_observation(observation))
    assert flat.observation_space.contains(flat_observation)
    assert flat.get_wrapper_attr("action_masks")().dtype == bool
    flat.close()


def test_a_runs_file_name_says_its_label_sensitivities_budget_and_seed():
    assert TrainingRun(steps=300_000).file_stem() == "gaze_policy_1cm_300k_seed0"
    assert (TrainingRun(steps=4096, seed=2, sensitivities=(0.01, 0.02), label="smoke").file_stem()
            == "gaze_policy_smoke_1cm+2cm_4096_seed2")
    assert [TrainingRun(steps=1, sensitivities=(0.01, 0.02)).sensitivity_of(i) for i in range(3)] == [
        0.01, 0.02, 0.01]
