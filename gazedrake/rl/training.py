"""Trains a gaze policy with MaskablePPO (sb3-contrib) in the Gymnasium
environment and saves it for numpy inference (``decision.learnt_policy``).

What one run is (``TrainingRun``): MaskablePPO with its MLP policy (two
hidden layers of 64, tanh: the library's default) on the environment with
the projection detector and zero decision time, episodes of the studies'
300 s, the observation flattened in ``learnt_policy.FLAT_KEYS`` order
(``FlatObservation``) and normalised by ``VecNormalize``'s running mean
and variance (saved with the weights: the features range from metres to
the 300 s clock). ``envs`` environments step in parallel, one process
each (``SubprocVecEnv``; 2 fit the project's 2 cores), their grasp
sensitivities taken in turn from ``sensitivities``: one value trains for
that sensitivity, two (0.01 0.02) mix them across the environments at no
extra cost (the observation does not show the sensitivity, so the policy
learns one answer for both).

Seeds: ``seed`` seeds the learner (torch, the rollouts' action samples)
and each environment's generator of trial seeds (``TrialSeeds``), which
draws every episode's trial seed in [``TRAINING_SEED_START``, 2**63):
never one of the studies' evaluation seeds (0, 1, ...; 15 trials per
condition), so the learnt policy is compared on trials it never saw. The
learning curve lists each episode's trial seed.

The training episodes sample their actions; the saved policy plays the
argmax. So every ``validate_every`` steps, and once at the end, the argmax
plays ``VALIDATION_SEEDS`` (``_greedy_checks``), beside the curve.

torch and the RL library are imported inside the functions that use them
(the ``rl`` extra), so that the package imports without them.
"""

import csv
import dataclasses as dc
import json
import os
import resource
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np

from gazedrake.decision import decision_time
from gazedrake.decision.gaze_observation import SpaceLayout
from gazedrake.decision.learnt_policy import FLAT_KEYS, flatten_observation, save_policy
from gazedrake.output_files import save_whole, whole_file, write_whole
from gazedrake.rl.environment import ENV_ID, SEED_LIMIT

TRAINING_SEED_START = 10_000
"""Training episodes' trial seeds are at least this: the studies evaluate
on seeds 0, 1, ... (15 trials a condition), far below it."""

EPISODE_SECONDS = 300.0
"""Simulated seconds of a training episode: the studies' trial length."""

PPO_SETTINGS = {"n_steps": 1024, "batch_size": 256, "n_epochs": 10, "gamma": 0.99, "gae_lambda": 0.95,
                "ent_coef": 0.01, "learning_rate": 3e-4}
"""MaskablePPO's settings: the library's defaults but ``n_steps`` (per
environment: 2 environments gather 2,048 steps, about five 300 s episodes,
per update; the budget is rounded up to whole rollouts), ``batch_size``
256 (8 minibatches of an update) and a small entropy bonus (0.01) that
keeps the gaze exploring while rewards are sparse (one per object placed,
about 40 in a 300 s trial of random valid actions). gamma 0.99 per
decision (about 0.7 s each) looks about a minute ahead: the time an arm
takes to place an object."""

VALIDATION_SEEDS = (5_000, 5_001)
"""Trial seeds of the greedy checks during training (``_greedy_checks``):
neither the studies' evaluation seeds nor a training seed."""

CURVE_COLUMNS = ("env_steps", "episode", "env", "trial_seed", "objects_placed", "decisions", "wall_s")
VALIDATION_COLUMNS = ("env_steps", "policy", "trial_seed", "sensitivity", "objects_placed")


@dc.dataclass(frozen=True)
class TrainingRun:
    """One training run's settings."""

    steps: int
    """The budget: environment steps (gaze decisions) over all environments."""

    seed: int = 0
    sensitivities: tuple = (0.01,)
    """Grasp sensitivities (m), one per environment in turn."""

    envs: int = 2
    duration: float = EPISODE_SECONDS
    label: str = ""
    """Written into the policy's metadata and file name ("smoke" for a
    pipeline check)."""

    validate_every: int = 20_000
    """Environment steps between greedy checks (0: only the final one)."""

    def sensitivity_of(self, env_index: int) -> float:
        return float(self.sensitivities[env_index % len(self.sensitivities)])

    def file_stem(self) -> str:
        """gaze_policy_[label_]<sensitivities>_<steps>_seed<seed>, e.g.
        gaze_policy_1cm_300k_seed0."""
        centimetres = "+".join(f"{s * 100:g}cm" for s in self.sensitivities)
        budget = f"{self.steps // 1000}k" if self.steps % 1000 == 0 else str(self.steps)
        parts = ["gaze_policy", self.label, centimetres, budget, f"seed{self.seed}"]
        return "_".join(part for part in parts if part)


class TrialSeeds(gymnasium.Wrapper):
    """Starts each episode with the next trial seed of its own generator
    (seeded by the run's seed and the environment's index), whatever seed
    the learner passes, so that every training trial's seed is at least
    ``TRAINING_SEED_START``; ``info["trial_seed"]`` names it at every step."""

    def __init__(self, env, *, run_seed: int, env_index: int):
        super().__init__(env)
        self._seeds = np.random.default_rng([run_seed, env_index])
        self.trial_seed = -1

    def reset(self, *, seed=None, options=None):
        self.trial_seed = int(self._seeds.integers(TRAINING_SEED_START, SEED_LIMIT))
        observation, info = self.env.reset(seed=self.trial_seed, options=options)
        return observation, {**info, "trial_seed": self.trial_seed}

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, reward, terminated, truncated, {**info, "trial_seed": self.trial_seed}


class FlatObservation(gymnasium.ObservationWrapper):
    """The environment's Dict observation as one float32 vector, in the
    order numpy inference rebuilds (``learnt_policy.flatten_observation``)."""

    def __init__(self, env):
        super().__init__(env)
        spaces = env.observation_space.spaces
        low = flatten_observation({key: spaces[key].low for key in FLAT_KEYS})
        high = flatten_observation({key: spaces[key].high for key in FLAT_KEYS})
        self.observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)

    def observation(self, observation):
        return flatten_observation(observation)


def make_training_env(run: TrainingRun, env_index: int):
    """Environment ``env_index`` of the run, wrapped for the learner (the
    Monitor records each episode's return and length)."""
    from stable_baselines3.common.monitor import Monitor

    env = gymnasium.make(ENV_ID, duration=run.duration, decision_time=decision_time.ZERO, detector="projection",
                         grasp_sensitivity=run.sensitivity_of(env_index))
    return Monitor(FlatObservation(TrialSeeds(env, run_seed=run.seed, env_index=env_index)))


class _EnvFactory:
    """A picklable maker of one environment of a run (``SubprocVecEnv``
    builds each in its own process)."""

    def __init__(self, run: TrainingRun, env_index: int):
        self.run, self.env_index = run, env_index

    def __call__(self):
        return make_training_env(self.run, self.env_index)


def _vectorised(run: TrainingRun):
    """The run's environments, in parallel processes (one in this process
    when ``envs`` is 1), their observations normalised."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    factories = [_EnvFactory(run, index) for index in range(run.envs)]
    venv = SubprocVecEnv(factories, start_method="spawn") if run.envs > 1 else DummyVecEnv(factories)
    return VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=PPO_SETTINGS["gamma"])


def _curve_callback(run: TrainingRun, started: float, curve: list, validation: list, progress):
    """A callback that appends each finished episode to ``curve`` (rows of
    ``CURVE_COLUMNS``), runs the greedy checks every ``validate_every``
    steps into ``validation``, and reports progress to stderr."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeCurve(BaseCallback):
        next_check = run.validate_every

        def _on_step(self) -> bool:
            for env_index, info in enumerate(self.locals["infos"]):
                if "episode" in info:
                    curve.append({"env_steps": self.num_timesteps, "episode": len(curve) + 1, "env": env_index,
                                  "trial_seed": info["trial_seed"], "objects_placed": info["episode"]["r"],
                                  "decisions": info["episode"]["l"], "wall_s": time.perf_counter() - started})
                    progress(curve[-1], self.num_timesteps, curve)
            return True

        def _on_rollout_end(self) -> None:
            if run.validate_every and self.num_timesteps >= self.next_check:
                validation.extend(_greedy_checks(self.model, self.training_env, run, "before the update"))
                self.next_check += run.validate_every

    return EpisodeCurve()


def _greedy_checks(model, venv, run: TrainingRun, policy: str) -> list:
    """The policy's deterministic play (the masked argmax, as numpy
    inference plays it) on ``VALIDATION_SEEDS`` at each of the run's
    sensitivities, in this process: rows of ``VALIDATION_COLUMNS``, the
    policy "before the update" of a rollout's end, or the "saved" one. The
    training episodes sample their actions, so their returns alone do not
    tell how the saved policy plays."""
    rows = []
    for sensitivity in dict.fromkeys(run.sensitivities):
        env = FlatObservation(gymnasium.make(ENV_ID, duration=run.duration, decision_time=decision_time.ZERO,
                                             detector="projection", grasp_sensitivity=sensitivity))
        for seed in VALIDATION_SEEDS:
            rows.append({"env_steps": model.num_timesteps, "policy": policy, "trial_seed": seed,
                         "sensitivity": sensitivity, "objects_placed": _greedy_return(model, venv, env, seed)})
            print(f"train: greedy check of the policy {policy} at {model.num_timesteps:,} steps, seed {seed}, "
                  f"{sensitivity * 100:g} cm: {rows[-1]['objects_placed']:g} placed", file=sys.stderr, flush=True)
        env.close()
    return rows


def _greedy_return(model, venv, env, seed: int) -> float:
    """Objects placed in the episode of ``seed`` played by the argmax."""
    observation, _ = env.reset(seed=seed)
    placed, done = 0.0, False
    while not done:
        action, _ = model.predict(venv.normalize_obs(observation), action_masks=env.unwrapped.action_masks(),
                                  deterministic=True)
        observation, reward, done, _, _ = env.step(int(action))
        placed += reward
    return placed


def _report_progress(row: dict, steps: int, curve: list) -> None:
    recent = [r["objects_placed"] for r in curve[-10:]]
    print(f"train: {steps:,} steps, episode {row['episode']} (seed {row['trial_seed']}): "
          f"{row['objects_placed']:g} placed; last {len(recent)} mean {np.mean(recent):.2f}; "
          f"{steps / row['wall_s']:.1f} steps/s", file=sys.stderr, flush=True)


def _cpu_seconds() -> dict:
    """CPU time (user and system) of this process (the learner: the policy,
    the updates, the greedy checks) and of its finished children (the
    environments' processes)."""
    return {name: usage.ru_utime + usage.ru_stime for name, usage in
            (("learner", resource.getrusage(resource.RUSAGE_SELF)),
             ("environments", resource.getrusage(resource.RUSAGE_CHILDREN)))}


def train(run: TrainingRun, output: Path, progress=_report_progress) -> dict:
    """Trains the run's policy, saves it to ``output`` (an .npz) and its
    learning curve (CSV, PNG) and times (JSON) beside it; returns the
    metadata the policy and the JSON hold."""
    curve, validation = [], []
    model, venv, figures = _learn(run, curve, validation, progress)
    final = _greedy_checks(model, venv, run, "saved")
    figures["greedy_objects_placed"] = {f"{row['trial_seed']}@{row['sensitivity']:g}": row["objects_placed"]
                                        for row in final}
    metadata = _metadata(run, figures)
    layout = gymnasium.make(ENV_ID, duration=run.duration).unwrapped.layout   # made, never reset: no trial runs
    save_whole(output, lambda path: export_policy(model, venv, layout, path, metadata))
    _write_curve(output, curve, validation + final, metadata)
    write_whole(output.with_name(f"{output.stem}_training.json"), json.dumps(metadata, indent=2, sort_keys=True))
    return metadata


def _learn(run: TrainingRun, curve: list, validation: list, progress):
    """MaskablePPO trained for the run's budget: (model, its closed
    normalising VecEnv, the training's counts and times)."""
    import torch
    from sb3_contrib import MaskablePPO

    torch.set_num_threads(1)   # the environments' processes have the cores
    started, cpu_started = time.perf_counter(), _cpu_seconds()
    venv = _vectorised(run)
    try:
        model = MaskablePPO("MlpPolicy", venv, seed=run.seed, device="cpu", verbose=0, **PPO_SETTINGS)
        model.learn(total_timesteps=run.steps, callback=_curve_callback(run, started, curve, validation, progress))
    finally:
        venv.close()
    wall = time.perf_counter() - started
    cpu = {name: seconds - cpu_started[name] for name, seconds in _cpu_seconds().items()}
    steps, total_cpu = int(model.num_timesteps), sum(cpu.values())
    return model, venv, {"env_steps": steps, "episodes": len(curve), "wall_s": wall, "cpu_s": total_cpu,
                         "cpu_s_learner": cpu["learner"], "cpu_s_environments": cpu["environments"],
                         "steps_per_s": steps / wall, "cpu_s_per_1000_steps": 1000 * total_cpu / steps}


def _metadata(run: TrainingRun, figures: dict) -> dict:
    import sb3_contrib
    import stable_baselines3
    import torch

    return {**figures, "label": run.label, "seed": run.seed, "budget_steps": run.steps, "envs": run.envs,
            "sensitivities": list(run.sensitivities), "duration": run.duration, "detector": "projection",
            "decision_time": decision_time.ZERO, "trial_seeds_from": TRAINING_SEED_START,
            "validation_seeds": list(VALIDATION_SEEDS), "validate_every": run.validate_every,
            "algorithm": "MaskablePPO", "ppo": PPO_SETTINGS, "cores": os.cpu_count(),
            "versions": {"torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__,
                         "sb3_contrib": sb3_contrib.__version__}}


def export_policy(model, venv, layout: SpaceLayout, path, metadata: dict) -> None:
    """Saves ``model``'s policy network and ``venv``'s observation
    normalisation as a ``learnt_policy`` file at ``path`` for the
    environment's ``layout``."""
    import torch

    policy = model.policy
    layers = [module for module in policy.mlp_extractor.policy_net if isinstance(module, torch.nn.Linear)]
    activation = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}[policy.activation_fn]

    def weights(linear):
        return linear.weight.detach().cpu().numpy(), linear.bias.detach().cpu().numpy()

    rms = venv.obs_rms
    normalisation = {"mean": rms.mean, "var": rms.var, "epsilon": venv.epsilon, "clip": venv.clip_obs}
    save_policy(path, layout=layout, hidden_layers=[weights(x) for x in layers],
                activation=activation, action_layer=weights(policy.action_net), normalisation=normalisation,
                metadata=metadata)


def _write_curve(output: Path, curve: list, validation: list, metadata: dict) -> None:
    """The learning curve: each training episode's objects placed against
    the environment steps when it ended (_curve.csv), the greedy checks
    (_validation.csv), and both in one plot (_curve.png)."""
    for suffix, rows, columns in (("curve", curve, CURVE_COLUMNS), ("validation", validation, VALIDATION_COLUMNS)):
        with whole_file(output.with_name(f"{output.stem}_{suffix}.csv"), newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
    save_whole(output.with_name(f"{output.stem}_curve.png"),
               lambda path: _plot_curve(path, curve, validation, metadata))


def _plot_curve(path, curve: list, validation: list, metadata: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    steps = np.array([row["env_steps"] for row in curve])
    placed = np.array([row["objects_placed"] for row in curve])
    ax.plot(steps, placed, ".", alpha=0.4, label="training episode (actions sampled)")
    if len(placed) >= 10:
        window = np.ones(10) / 10
        ax.plot(steps[9:], np.convolve(placed, window, mode="valid"), label="mean of 10 episodes")
    ax.plot([row["env_steps"] for row in validation], [row["objects_placed"] for row in validation], "x",
            color="black", label="greedy (argmax), validation seeds")
    centimetres = ", ".join(f"{s * 100:g} cm" for s in metadata["sensitivities"])
    title = f"MaskablePPO, {metadata['env_steps']:,} steps, seed {metadata['seed']}, {centimetres}"
    if metadata["label"]:
        title += f" ({metadata['label']})"
    ax.set(xlabel="environment steps (gaze decisions)",
           ylabel=f"objects placed per {metadata['duration']:g} s episode", title=title)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, format="png", dpi=100)
    plt.close(fig)
