"""Learn the arm's high-level policy with SMDP Q-learning and save it.

Prints the greedy option per state, checks the learnt Q against value
iteration on the same model, and writes the Q-table (with its config and
seed) to an ``.npz`` file that the execution phase loads.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from gazedrake.arm_model.smdp import (
    SmdpConfig,
    greedy_policy,
    learn_q,
    max_relative_difference,
    save_q,
    value_iteration,
)
from gazedrake.task_model import ALL_STATES


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="RNG seed for Q-learning")
    parser.add_argument("--output", type=Path, default=Path("models/arm_policy.npz"))
    parser.add_argument("--episodes", type=int, default=SmdpConfig().episodes)
    return parser.parse_args()


def print_policy(q) -> None:
    """One line per state: its factors, greedy option and that option's Q."""
    policy = greedy_policy(q)
    print(f"{'idx':>3}  {'armPosition':<14}{'handStatus':<11}{'tableStatus':<18}option")
    for state in ALL_STATES:
        option = "(terminal)" if state.is_terminal else policy[state.index].name
        print(f"{state.index:>3}  {state.arm_position.name:<14}{state.hand_status.name:<11}"
              f"{state.table_status.name:<18}{option:<18} Q={q[state.index].max():+.4f}")


def main() -> None:
    args = parse_args()
    config = dataclasses.replace(SmdpConfig(), episodes=args.episodes)
    start = time.perf_counter()
    q = learn_q(config, args.seed)
    elapsed = time.perf_counter() - start
    print(f"learn_q: {config.episodes} episodes, seed {args.seed}, {elapsed:.3f} s")
    print_policy(q)
    diff = max_relative_difference(q, value_iteration(config))
    print(f"max relative |Q - Q_VI| over non-terminal pairs: {diff:.3e}")
    print(f"saved {save_q(args.output, q, config, args.seed)}")


if __name__ == "__main__":
    main()
