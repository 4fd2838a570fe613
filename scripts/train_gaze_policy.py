"""Train a gaze policy with MaskablePPO and save it for numpy inference.

The run (gazedrake/rl/training.py says what it is): MaskablePPO's MLP on
the Gymnasium environment (projection detector, zero decision time, 300 s
episodes, trial seeds from 10,000 up, never the studies' 0-14), one
process per environment. It writes the policy (.npz, run by the "learnt"
gaze strategy without torch) and beside it its learning curve (_curve.csv,
_curve.png: objects placed per episode against environment steps; the
greedy checks on validation seeds, _validation.csv) and the run's
settings, wall and CPU time (_training.json). Needs the rl extra:
pip install -e '.[rl]'. Progress goes to stderr.
"""

import argparse
import sys
from pathlib import Path

from gazedrake.command_line import EXIT_CODES_TEXT, EXIT_USAGE, OneLineParser, bounded, output_path, run_main

STEPS_RANGE = (256, 100_000_000)
SENSITIVITY_RANGE = (0.001, 0.1)


def parse_args(argv=None) -> argparse.Namespace:
    parser = OneLineParser(prog="train_gaze_policy.py", description=__doc__.splitlines()[0],
                           epilog=EXIT_CODES_TEXT)
    parser.add_argument("--steps", type=bounded(int, *STEPS_RANGE), default=300_000,
                        help="the budget in environment steps (gaze decisions), all environments together, "
                             "rounded up to whole rollouts of 1,024 per environment (default 300,000)")
    parser.add_argument("--seed", type=bounded(int, 0, 2**32 - 1), default=0,
                        help="seeds the learner and the environments' trial seeds (default 0)")
    parser.add_argument("--sensitivity", type=bounded(float, *SENSITIVITY_RANGE), nargs="+", default=[0.01],
                        metavar="METRES", help="grasp sensitivity (m; default 0.01); two values, e.g. 0.01 0.02, "
                        "are given to the environments in turn")
    parser.add_argument("--envs", type=bounded(int, 1, 64), default=2,
                        help="environments stepping in parallel, one process each (default 2, for 2 cores)")
    parser.add_argument("--validate-every", type=bounded(int, 0, STEPS_RANGE[1]), default=20_000, metavar="STEPS",
                        help="steps between greedy checks, the argmax policy played on validation seeds 5000 and "
                             "5001 (default 20,000; 0: only after training)")
    parser.add_argument("--label", default="", help="a word in the file name and metadata, e.g. smoke")
    parser.add_argument("--output", type=output_path,
                        help="the policy .npz to write (default models/gaze_policy_[LABEL_]<cm>_<steps>_seed<SEED>"
                             ".npz); the curve and times are written beside it")
    args = parser.parse_args(argv)
    if args.label and not args.label.isidentifier():
        parser.error(f"--label {args.label!r}: must be one word of letters, digits and _")
    if args.output is not None and (args.output.suffix != ".npz" or args.output.is_dir()):
        parser.error(f"--output {args.output}: must be a file name ending in .npz")
    return args


def _main(argv) -> int:
    args = parse_args(argv)
    try:
        import sb3_contrib  # noqa: F401

        from gazedrake.rl.training import TrainingRun, train
    except ImportError as error:
        print(f"train_gaze_policy.py: error: {error.name} is missing: install the rl extra, "
              "pip install -e '.[rl]'", file=sys.stderr)
        return EXIT_USAGE
    run = TrainingRun(steps=args.steps, seed=args.seed, sensitivities=tuple(args.sensitivity), envs=args.envs,
                      label=args.label, validate_every=args.validate_every)
    output = args.output or Path("models") / f"{run.file_stem()}.npz"
    output.parent.mkdir(parents=True, exist_ok=True)
    result = train(run, output)
    print(f"saved {output}: {result['env_steps']:,} steps, {result['episodes']} episodes in {result['wall_s']:.0f} s "
          f"wall, {result['cpu_s']:.0f} s CPU ({result['steps_per_s']:.1f} steps/s, "
          f"{result['cpu_s_per_1000_steps']:.1f} CPU s per 1,000 steps)")
    return 0


def main(argv=None) -> int:
    """The command line; every way it ends has its exit code."""
    return run_main(_main, argv, "train_gaze_policy.py")


if __name__ == "__main__":
    sys.exit(main())
