"""Learn the arm's high-level policy with SMDP Q-learning and save it.

Prints the greedy option per state, checks the learnt Q against value
iteration on the same model, and writes the Q-table (with its config and
seed) to an ``.npz`` file that the execution phase loads.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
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
from gazedrake.command_line import EXIT_CODES_TEXT, OneLineParser, bounded, output_path, run_main
from gazedrake.output_files import save_whole
from gazedrake.task_model import ALL_STATES

EPISODES_RANGE = (1_000, 10_000_000)
"""Q-learning episodes: below 1,000 the learnt Q is still far from value
iteration's (max relative difference 0.26 at 1,000, 0.64 at 300, 1.0 at
100; 2e-10 at the default 20,000, seed 0); 10 million take about ten
minutes (60 us an episode)."""


def parse_args(argv=None) -> argparse.Namespace:
    parser = OneLineParser(prog="learn_policy.py", description=__doc__.splitlines()[0],
                           epilog=EXIT_CODES_TEXT)
    parser.add_argument("--seed", type=bounded(int, 0, 2**63 - 1), default=0, help="RNG seed for Q-learning")
    parser.add_argument("--output", type=output_path, default=Path("models/arm_policy.npz"),
                        help="the .npz to write (default models/arm_policy.npz)")
    parser.add_argument("--episodes", type=bounded(int, *EPISODES_RANGE), default=SmdpConfig().episodes,
                        help=f"Q-learning episodes (default {SmdpConfig().episodes:,}; "
                        f"{EPISODES_RANGE[0]:,} to {EPISODES_RANGE[1]:,})")
    args = parser.parse_args(argv)
    if args.output.suffix != ".npz" or args.output.is_dir():
        parser.error(f"--output {args.output}: must be a file name ending in .npz")
    try:
        args.output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"--output {args.output}: its folder cannot be created: {error.strerror}")
    return args


def print_policy(q) -> None:
    """One line per state: its factors, greedy option and that option's Q."""
    policy = greedy_policy(q)
    print(f"{'idx':>3}  {'armPosition':<14}{'handStatus':<11}{'tableStatus':<18}option")
    for state in ALL_STATES:
        option = "(terminal)" if state.is_terminal else policy[state.index].name
        print(f"{state.index:>3}  {state.arm_position.name:<14}{state.hand_status.name:<11}"
              f"{state.table_status.name:<18}{option:<18} Q={q[state.index].max():+.4f}")


def _main(argv) -> int:
    args = parse_args(argv)
    config = dataclasses.replace(SmdpConfig(), episodes=args.episodes)
    start = time.perf_counter()
    q = learn_q(config, args.seed)
    elapsed = time.perf_counter() - start
    print(f"learn_q: {config.episodes} episodes, seed {args.seed}, {elapsed:.3f} s")
    print_policy(q)
    diff = max_relative_difference(q, value_iteration(config))
    print(f"max relative |Q - Q_VI| over non-terminal pairs: {diff:.3e}")
    save_whole(args.output, lambda path: save_q(path, q, config, args.seed))
    print(f"saved {args.output}")
    return 0


def main(argv=None) -> int:
    """The command line; every way it ends has its exit code (see the module
    docstring)."""
    return run_main(_main, argv, "learn_policy.py")


if __name__ == "__main__":
    sys.exit(main())
