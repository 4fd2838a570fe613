"""The learnt gaze policy run with numpy (``decision.learnt_policy``): its
forward pass against a readable one, its mask, its refusal of a wrong
file, the smoke-trained policy of tests/data as a strategy in a trial, and the
registered "learnt" strategy's policy of models/ in a trial. One test compares
the numpy forward with Stable-Baselines3's own; it needs the rl extra and
is skipped without it."""

import math
import re

import numpy as np
import pytest
from conftest import deterministic_scenario

from gazedrake.decision.gaze_observation import OBSERVATION_FEATURES, SpaceLayout
from gazedrake.decision.learnt_policy import (
    FLAT_KEYS,
    LearntPolicy,
    LearntStrategy,
    PolicyFileError,
    flatten_observation,
    save_policy,
)
from gazedrake.decision.strategies import LEARNT_POLICY_FILE, StrategyEntry, registered_strategy, strategy_entry
from gazedrake.repository import RepositoryPath
from gazedrake.trial import RunTrial

SMOKE_POLICY_FILE = "tests/data/gaze_policy_smoke.npz"
"""A policy trained for a few thousand steps (scripts/train_gaze_policy.py
--steps 4096 --seed 0): the pipeline's output end to end, not a result;
its argmax places nothing."""

LAYOUT = SpaceLayout(object_slots=10, search_points=5, duration=300.0)
"""The environment's layout on the paper's scenario."""

WIDTH = sum(int(np.prod(shape)) for shape in LAYOUT.shapes().values())


def _random_policy(path, rng, hidden=(16, 8), activation="tanh", metadata=None):
    """A policy file of random weights and normalisation at ``path``."""
    sizes = [WIDTH, *hidden]
    layers = [(rng.normal(size=(n_out, n_in)) / math.sqrt(n_in), rng.normal(size=n_out))
              for n_in, n_out in zip(sizes, sizes[1:])]
    action = (rng.normal(size=(LAYOUT.actions, sizes[-1])), rng.normal(size=LAYOUT.actions))
    normalisation = {"mean": rng.normal(size=WIDTH), "var": rng.uniform(0.1, 4.0, WIDTH), "epsilon": 1e-8,
                     "clip": 3.0}
    save_policy(path, layout=LAYOUT, hidden_layers=layers, activation=activation, action_layer=action,
                normalisation=normalisation, metadata=metadata or {"label": "test"})
    return path


def _random_observation(rng) -> dict:
    return {key: rng.uniform(-2.0, 2.0, shape).astype(np.float32) for key, shape in LAYOUT.shapes().items()}


def _random_mask(rng) -> np.ndarray:
    """The search points valid, the entity slots at random."""
    mask = LAYOUT.search_actions().astype(np.int8)
    mask[:LAYOUT.entity_slots] = rng.random(LAYOUT.entity_slots) < 0.4
    return mask


def _reference_logits(arrays: dict, observation: dict) -> list:
    """The forward pass written out feature by feature from the file's
    arrays: flatten key by key in the file's order, row by row; normalise;
    each layer's weighted sums, then tanh; the action layer's sums."""
    features = []
    for key in arrays["keys"]:
        features += [float(value) for value in np.asarray(observation[str(key)]).reshape(-1)]
    mean, var = arrays["observation_mean"], arrays["observation_var"]
    epsilon, clip = float(arrays["observation_epsilon"]), float(arrays["observation_clip"])
    x = [min(max((value - mean[i]) / math.sqrt(var[i] + epsilon), -clip), clip) for i, value in enumerate(features)]
    for index in range(int(arrays["hidden_layers"])):
        weight, bias = arrays[f"hidden_weight_{index}"], arrays[f"hidden_bias_{index}"]
        x = [math.tanh(sum(weight[row, k] * x[k] for k in range(len(x))) + bias[row]) for row in range(len(bias))]
    weight, bias = arrays["action_weight"], arrays["action_bias"]
    return [sum(weight[row, k] * x[k] for k in range(len(x))) + bias[row] for row in range(len(bias))]


def test_the_numpy_forward_pass_is_the_readable_one(tmp_path):
    rng = np.random.default_rng(0)
    path = _random_policy(tmp_path / "policy.npz", rng)
    policy = LearntPolicy.load(path)
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    for _ in range(5):
        observation = _random_observation(rng)
        np.testing.assert_allclose(policy.logits(observation), _reference_logits(arrays, observation),
                                   rtol=1e-9, atol=1e-12)


def test_the_observation_is_flattened_key_by_key_in_the_recorded_order():
    observation = _random_observation(np.random.default_rng(1))
    flat = flatten_observation(observation)
    assert FLAT_KEYS == ("entities", "arms", "search_points", "clock")
    assert flat.shape == (WIDTH,) and flat.dtype == np.float32
    np.testing.assert_array_equal(flat[:12 * 14], observation["entities"].reshape(-1))
    np.testing.assert_array_equal(flat[-2:], observation["clock"])


def test_the_action_is_the_valid_one_of_largest_logit_and_never_a_masked_one(tmp_path):
    rng = np.random.default_rng(2)
    policy = LearntPolicy.load(_random_policy(tmp_path / "policy.npz", rng))
    for _ in range(200):
        observation, mask = _random_observation(rng), _random_mask(rng)
        action = policy(observation, mask)
        logits = policy.logits(observation)
        assert mask[action]
        assert logits[action] == logits[mask.astype(bool)].max()
    best = int(np.argmax(policy.logits(observation)))
    mask = np.ones(LAYOUT.actions, np.int8)
    assert policy(observation, mask) == best
    mask[best] = 0
    assert policy(observation, mask) != best


def test_a_policy_is_deterministic_and_an_all_zero_mask_is_refused(tmp_path):
    rng = np.random.default_rng(3)
    policy = LearntPolicy.load(_random_policy(tmp_path / "policy.npz", rng))
    observation, mask = _random_observation(rng), _random_mask(rng)
    assert len({policy(observation, mask) for _ in range(5)}) == 1
    with pytest.raises(ValueError, match="no valid action"):
        policy(observation, np.zeros(LAYOUT.actions, np.int8))


def _softmax(logits):
    weights = [math.exp(value - max(logits)) for value in logits]
    return [w / sum(weights) for w in weights]


def test_a_sampled_action_follows_the_masked_softmax_of_the_logits_and_repeats_with_its_generator(tmp_path):
    rng = np.random.default_rng(4)
    policy = LearntPolicy.load(_random_policy(tmp_path / "policy.npz", rng))
    observation, mask = _random_observation(rng), _random_mask(rng)
    valid = np.flatnonzero(mask)
    expected = _softmax([float(policy.logits(observation)[a]) for a in valid])
    np.testing.assert_allclose(policy.probabilities(observation, mask)[valid], expected, rtol=1e-12)
    draws = [policy.sample(observation, mask, np.random.default_rng(seed)) for seed in range(4000)]
    assert set(draws) <= set(valid.tolist())                     # never a masked action
    counts = np.array([draws.count(a) for a in valid])
    bound = 5 * np.sqrt(4000 * np.array(expected) * (1 - np.array(expected))) + 1
    assert np.all(np.abs(counts - 4000 * np.array(expected)) <= bound)
    assert draws[:50] == [policy.sample(observation, mask, np.random.default_rng(seed)) for seed in range(50)]
    with pytest.raises(ValueError, match="no valid action"):
        policy.sample(observation, np.zeros(LAYOUT.actions, np.int8), rng)


def _rewritten(source, path, **changes):
    """A copy of the policy file ``source`` at ``path`` with arrays changed
    (a value of None removes the array)."""
    with np.load(source) as data:
        arrays = {key: data[key] for key in data.files}
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    np.savez(path, **arrays)
    return path


def _damaged_files(good, folder):
    """Each kind of wrong file, at its own path, and what its refusal says."""
    truncated = folder / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:2000])
    text = folder / "text.npz"
    text.write_text("not a policy")
    other = folder / "other.npz"
    np.savez(other, weights=np.zeros(3))
    features = np.array(OBSERVATION_FEATURES["arms"][::-1])
    return [
        (folder / "missing.npz", "no such file"),
        (truncated, "not a readable .npz"),
        (text, "not a readable .npz"),
        (other, "not a gaze policy"),
        (_rewritten(good, folder / "version.npz", format_version=np.array(99)), "format version 99"),
        (_rewritten(good, folder / "lacking.npz", action_bias=None), "lacks 'action_bias'"),
        (_rewritten(good, folder / "features.npz", features_arms=features), "arms features are not"),
        (_rewritten(good, folder / "layer.npz", hidden_bias_1=np.zeros(3)), "does not take"),
        (_rewritten(good, folder / "actions.npz", search_points=np.array(4)), "observation shapes"),
        (_rewritten(good, folder / "activation.npz", activation=np.array("gelu")), "unknown activation"),
        (_rewritten(good, folder / "metadata.npz", metadata=np.array("{not json")), "not what it should be"),
    ]


def test_a_missing_damaged_or_foreign_file_is_refused_naming_it(tmp_path):
    good = _random_policy(tmp_path / "good.npz", np.random.default_rng(4))
    for path, why in _damaged_files(good, tmp_path):
        with pytest.raises(PolicyFileError, match=re.escape(str(path)) + ".*" + re.escape(why)):
            LearntPolicy.load(path)


def test_a_policy_refuses_an_observation_of_another_layout(tmp_path):
    policy = LearntPolicy.load(_random_policy(tmp_path / "policy.npz", np.random.default_rng(5)))
    observation = {key: np.zeros(shape, np.float32)
                   for key, shape in SpaceLayout(10, 3, 300.0).shapes().items()}
    with pytest.raises(ValueError, match=r"search_points of shape \(5, 4\), this trial's is \(3, 4\)"):
        policy(observation, np.ones(15, np.int8))


def test_the_smoke_policy_says_what_it_is_and_was_trained_off_the_studies_seeds():
    policy = LearntPolicy.load(RepositoryPath(SMOKE_POLICY_FILE))
    assert policy.label == "smoke"
    assert policy.layout == LAYOUT
    assert policy.metadata["trial_seeds_from"] >= 15   # never the studies' evaluation seeds


def _30_s_projection_trial(strategy: str):
    scenario = deterministic_scenario(seconds_per_trial=30.0)
    scenario.arbiter.strategy = strategy
    scenario.perception.detector = "projection"
    result = RunTrial(scenario)
    decisions = result.log.of_kind("decision")
    assert len(decisions) >= 20
    assert result.summary["duration"] == 30.0
    return result, decisions


def test_a_learnt_policy_registered_as_a_strategy_runs_a_30_s_trial():
    entry = StrategyEntry("smoke_policy", LearntStrategy, "the smoke-trained policy", in_fig5=False,
                          parameters={"model_file": SMOKE_POLICY_FILE})
    with registered_strategy(entry):
        _, decisions = _30_s_projection_trial("smoke_policy")
    assert all(decision["values"]["strategy"] == "learnt" for decision in decisions)


def test_the_registered_learnt_strategies_play_the_trained_policy_of_models_off_the_studies_seeds():
    sampled, greedy = strategy_entry("learnt"), strategy_entry("learnt_greedy")
    assert not sampled.in_fig5 and not sampled.deliberates and not greedy.in_fig5
    assert sampled.parameters == {"model_file": LEARNT_POLICY_FILE, "sampled": True}
    assert greedy.parameters == {"model_file": LEARNT_POLICY_FILE}
    policy = LearntPolicy.load(RepositoryPath(LEARNT_POLICY_FILE))
    assert policy.label == "" and policy.layout == LAYOUT
    assert policy.metadata["env_steps"] >= 300_000
    assert policy.metadata["trial_seeds_from"] >= 15   # never the studies' evaluation seeds (0-14)
    for name in ("learnt", "learnt_greedy"):
        result, decisions = _30_s_projection_trial(name)
        assert all(decision["values"]["strategy"] == "learnt" for decision in decisions)
        assert result.summary["objects_placed"] >= 1


def test_a_sampled_policy_plays_the_same_trial_from_the_same_seed_and_another_than_its_argmax():
    entries = [StrategyEntry(f"smoke_{play}", LearntStrategy, "the smoke-trained policy", in_fig5=False,
                             parameters={"model_file": SMOKE_POLICY_FILE, "sampled": play == "sampled"})
               for play in ("sampled", "greedy")]
    with registered_strategy(entries[0]), registered_strategy(entries[1]):
        first, again, greedy = (_30_s_projection_trial(name)[1]
                                for name in ("smoke_sampled", "smoke_sampled", "smoke_greedy"))
    actions = [[decision["values"]["action"] for decision in run] for run in (first, again, greedy)]
    assert actions[0] == actions[1]
    assert actions[0] != actions[2]


def test_the_numpy_forward_is_stable_baselines3s_forward(tmp_path):
    """The exported policy gives the logits and the deterministic masked
    action of the MaskablePPO policy it was exported from, on the training
    environment's flattened, normalised observations."""
    pytest.importorskip("sb3_contrib", reason="needs the rl extra: pip install -e '.[rl]'")
    torch = pytest.importorskip("torch", reason="needs the rl extra: pip install -e '.[rl]'")
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from gazedrake.rl.training import TrainingRun, export_policy, make_training_env

    run = TrainingRun(steps=256, envs=1, duration=LAYOUT.duration)
    venv = VecNormalize(DummyVecEnv([lambda: make_training_env(run, 0)]))
    model = MaskablePPO("MlpPolicy", venv, seed=0, device="cpu")
    rng = np.random.default_rng(7)
    venv.obs_rms.mean, venv.obs_rms.var = rng.normal(size=WIDTH), rng.uniform(0.1, 4.0, WIDTH)
    export_policy(model, venv, LAYOUT, tmp_path / "policy.npz", {"label": "test"})
    policy = LearntPolicy.load(tmp_path / "policy.npz")
    for _ in range(20):
        observation, mask = _random_observation(rng), _random_mask(rng)
        normalised = torch.as_tensor(venv.normalize_obs(flatten_observation(observation)[None]))
        with torch.no_grad():
            latent = model.policy.mlp_extractor.forward_actor(model.policy.extract_features(normalised))
            logits = model.policy.action_net(latent)[0].numpy()
        np.testing.assert_allclose(policy.logits(observation), logits, rtol=1e-5, atol=1e-5)
        action, _ = model.predict(normalised.numpy(), action_masks=mask.astype(bool)[None], deterministic=True)
        assert int(action[0]) == policy(observation, mask)
    venv.close()
