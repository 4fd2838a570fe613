"""The arm's high-level SMDP and how its Q-values are learnt (paper §II-A, §II-C).

Each arm is a semi-MDP over the factorised discrete state of Table I
(armPosition x handStatus x tableStatus = 16 states) with the five options of
Table II. The arm first learns the task under complete observability with
SMDP Q-learning (eq. 1); later the Q-MDP rule in :mod:`gazedrake.arm_model.qmdp`
uses these Q-values over a belief.

How the model mirrors the paper
-------------------------------
* Rewards (§II-C, "minimal time to goal"): every option costs -1; completing
  the task gives 0; trying to grasp when the hand is not empty or not on an
  object, or releasing with an empty hand, costs -2.
* Eq. 1 is applied with ``k`` = the option's mean completion time in seconds
  from Table II, so ``gamma**k`` uses a non-integer exponent, as the paper does.
  The reward itself does not scale with duration; time enters only through
  the discount, which is what makes the learnt values prefer short options.
* alpha = 0.2 and gamma = 0.9 (§II-C).

Choices where the paper is silent
---------------------------------
* The abstract transition model is deterministic: the paper gives no
  transition probabilities. Under full observability every option succeeds
  when it is legal; failures caused by location uncertainty are introduced
  only at execution time through Q-MDP (eq. 3).
* One episode places one object. tableStatus says whether an object still has
  to be placed: grasping does not change it (the grasped object is not yet
  placed), releasing over the container completes the task and sets it to
  EMPTY. Releasing a grasped object anywhere else drops it back on the table.
* ``moveToObject`` with no object on the table moves the arm to the table.
* ``graspObject`` is also illegal (-2) when the table is EMPTY: there is
  nothing to grasp. This extends the paper's list of -2 cases.
* States with an empty hand and an empty table are terminal and absorbing
  (value 0, reward 0). States that are grasping with an empty table (the held
  object is the last one) are ordinary non-terminal states.
* Exploration: epsilon-greedy with exploring starts from a uniformly random
  non-terminal state, so every state-option pair keeps being updated and the
  learnt Q matches value iteration on every pair, not only along the optimal
  path.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from gazedrake.task_model import (
    ALL_STATES,
    N_OPTIONS,
    N_STATES,
    OPTION_MEAN_DURATIONS,
    TERMINAL_MASK,
    ArmPosition,
    ArmState,
    HandStatus,
    Option,
    TableStatus,
)


@dataclass(frozen=True)
class SmdpConfig:
    """Learning and model parameters; defaults follow §II-C and Table II."""

    alpha: float = 0.2
    gamma: float = 0.9
    episodes: int = 20_000
    epsilon: float = 0.3
    max_options_per_episode: int = 50
    durations: tuple[float, ...] = tuple(OPTION_MEAN_DURATIONS.tolist())
    step_reward: float = -1.0
    illegal_reward: float = -2.0
    completion_reward: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "durations", tuple(float(d) for d in self.durations))
        if len(self.durations) != N_OPTIONS or min(self.durations) <= 0:
            raise ValueError(f"need {N_OPTIONS} positive durations, got {self.durations}")
        if not (0 <= self.alpha <= 1 and 0 <= self.gamma < 1 and 0 <= self.epsilon <= 1):
            raise ValueError("need alpha, epsilon in [0, 1] and gamma in [0, 1)")
        if self.episodes < 0 or self.max_options_per_episode < 1:
            raise ValueError("need episodes >= 0 and max_options_per_episode >= 1")

    @property
    def discounts(self) -> np.ndarray:
        """``gamma**k`` per option, k = its duration in seconds (eq. 1)."""
        return self.gamma ** np.asarray(self.durations)


def transition(
    state: ArmState, option: Option, config: SmdpConfig = SmdpConfig()
) -> tuple[ArmState, float, bool]:
    """Apply ``option`` in ``state`` under full observability.

    Returns ``(next_state, reward, terminal)``; ``terminal`` says whether
    ``next_state`` ends the episode. Terminal states are absorbing with reward 0.
    """
    if state.is_terminal:
        return state, 0.0, True
    option = Option(option)
    if option in _MOVE_TARGETS:
        return _move(state, option, config)
    if option == Option.GRASP_OBJECT:
        return _grasp(state, config)
    return _release(state, config)


_MOVE_TARGETS = {
    Option.MOVE_TO_OBJECT: ArmPosition.ON_OBJECT,
    Option.MOVE_TO_TABLE: ArmPosition.ON_TABLE,
    Option.MOVE_TO_CONTAINER: ArmPosition.ON_CONTAINER,
}


def _move(state: ArmState, option: Option, config: SmdpConfig) -> tuple[ArmState, float, bool]:
    target = _MOVE_TARGETS[option]
    if target == ArmPosition.ON_OBJECT and state.table_status == TableStatus.EMPTY:
        target = ArmPosition.ON_TABLE  # no object to move to
    return dataclasses.replace(state, arm_position=target), config.step_reward, False


def _grasp(state: ArmState, config: SmdpConfig) -> tuple[ArmState, float, bool]:
    legal = (
        state.arm_position == ArmPosition.ON_OBJECT
        and state.hand_status == HandStatus.EMPTY
        and state.table_status == TableStatus.OBJECTS_ON_TABLE
    )
    if not legal:
        return state, config.illegal_reward, False
    return dataclasses.replace(state, hand_status=HandStatus.GRASPING), config.step_reward, False


def _release(state: ArmState, config: SmdpConfig) -> tuple[ArmState, float, bool]:
    if state.hand_status == HandStatus.EMPTY:
        return state, config.illegal_reward, False
    if state.arm_position == ArmPosition.ON_CONTAINER:
        done = ArmState(state.arm_position, HandStatus.EMPTY, TableStatus.EMPTY)
        return done, config.completion_reward, True
    dropped = ArmState(state.arm_position, HandStatus.EMPTY, TableStatus.OBJECTS_ON_TABLE)
    return dropped, config.step_reward, False


class TransitionTables(NamedTuple):
    """The model as arrays of shape (16, 5): successor index, reward, terminal."""

    next_index: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray


def transition_tables(config: SmdpConfig = SmdpConfig()) -> TransitionTables:
    """Tabulate :func:`transition` once so learning loops index arrays."""
    next_index = np.zeros((N_STATES, N_OPTIONS), dtype=np.int64)
    reward = np.zeros((N_STATES, N_OPTIONS))
    terminal = np.zeros((N_STATES, N_OPTIONS), dtype=bool)
    for state in ALL_STATES:
        for option in Option:
            nxt, r, done = transition(state, option, config)
            next_index[state.index, option] = nxt.index
            reward[state.index, option] = r
            terminal[state.index, option] = done
    return TransitionTables(next_index, reward, terminal)


def learn_q(config: SmdpConfig = SmdpConfig(), seed: int = 0) -> np.ndarray:
    """SMDP Q-learning (eq. 1) on the full-observability model.

    Each episode starts in a uniformly random non-terminal state (exploring
    starts) and follows epsilon-greedy options until a terminal state or
    ``config.max_options_per_episode`` options. All randomness comes from
    ``np.random.default_rng(seed)``, so a seed fixes Q bit for bit.
    Returns Q of shape (16, 5); terminal rows stay 0.
    """
    rng = np.random.default_rng(seed)
    model = transition_tables(config)
    discounts = config.discounts
    starts = np.flatnonzero(~TERMINAL_MASK)
    q = np.zeros((N_STATES, N_OPTIONS))
    for _ in range(config.episodes):
        s = int(starts[rng.integers(starts.size)])
        for _ in range(config.max_options_per_episode):
            o = _epsilon_greedy(q[s], config.epsilon, rng)
            s_next = int(model.next_index[s, o])
            done = bool(model.terminal[s, o])
            q_update(q, s, o, model.reward[s, o], s_next, done, config.alpha, discounts[o])
            if done:
                break
            s = s_next
    return q


def q_update(q: np.ndarray, s: int, o: int, reward: float, s_next: int, done: bool, alpha: float,
             discount: float) -> None:
    """One SMDP Q-learning step (eq. 1), in place: after option ``o`` in
    state ``s`` gave ``reward`` and led to ``s_next`` in k seconds,
    ``Q(s, o) += alpha (reward + gamma^k max_o' Q(s_next, o') - Q(s, o))``,
    ``discount`` being gamma^k and the future 0 when ``done``."""
    future = 0.0 if done else q[s_next].max()
    q[s, o] += alpha * (reward + discount * future - q[s, o])


def _epsilon_greedy(q_row: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """Random option with probability epsilon, else the greedy (lowest-index) one."""
    if rng.random() < epsilon:
        return int(rng.integers(N_OPTIONS))
    return int(np.argmax(q_row))


def value_iteration(
    config: SmdpConfig = SmdpConfig(), tol: float = 1e-10, max_iterations: int = 100_000
) -> np.ndarray:
    """Optimal Q of the same model by repeated Bellman backups.

    Stops when no entry changes by more than ``tol``; raises if that takes more
    than ``max_iterations`` sweeps.
    """
    model = transition_tables(config)
    discounts = config.discounts[None, :]
    q = np.zeros((N_STATES, N_OPTIONS))
    for _ in range(max_iterations):
        future = np.where(model.terminal, 0.0, q.max(axis=1)[model.next_index])
        q_new = model.reward + discounts * future
        q_new[TERMINAL_MASK] = 0.0
        if np.max(np.abs(q_new - q)) <= tol:
            return q_new
        q = q_new
    raise RuntimeError(f"value iteration did not converge in {max_iterations} sweeps")


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """Best option per state (ties -> lowest index), as an object array of Option."""
    return np.array([Option(int(o)) for o in np.argmax(q, axis=1)], dtype=object)


def max_relative_difference(q: np.ndarray, q_ref: np.ndarray) -> float:
    """Largest ``|q - q_ref| / |q_ref|`` over non-terminal state-option pairs.

    The denominator is floored at 1 reward unit: the only optimal value smaller
    than that in magnitude is the exact 0 of completing the task, which is then
    compared absolutely instead of dividing by zero.
    """
    live = ~TERMINAL_MASK
    diff = np.abs(q[live] - q_ref[live])
    return float(np.max(diff / np.maximum(np.abs(q_ref[live]), 1.0)))


FORMAT_VERSION = 1


class SavedPolicy(NamedTuple):
    """What :func:`load_q` returns."""

    q: np.ndarray
    config: SmdpConfig
    seed: int


def save_q(path: str | Path, q: np.ndarray, config: SmdpConfig, seed: int) -> Path:
    """Write Q, the config (as JSON), the seed and a format version to ``.npz``."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")  # np.savez would append it anyway
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        format_version=np.int64(FORMAT_VERSION),
        q=np.asarray(q, dtype=float),
        config_json=np.str_(json.dumps(dataclasses.asdict(config))),
        seed=np.int64(seed),
    )
    return path


def load_q(path: str | Path) -> SavedPolicy:
    """Read a file written by :func:`save_q`; rejects other format versions."""
    with np.load(Path(path), allow_pickle=False) as data:
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise ValueError(f"unsupported Q file format {version}, expected {FORMAT_VERSION}")
        q = data["q"].copy()
        config = SmdpConfig(**json.loads(str(data["config_json"])))
        seed = int(data["seed"])
    if q.shape != (N_STATES, N_OPTIONS):
        raise ValueError(f"Q has shape {q.shape}, expected {(N_STATES, N_OPTIONS)}")
    return SavedPolicy(q, config, seed)
