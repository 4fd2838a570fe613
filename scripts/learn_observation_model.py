"""Learns the observation model of monocular triangulation (paper Sec. II-D-3).

The sweep over fixations and object positions in spherical coordinates, the
fit of one bivariate Gaussian per cell and the figure like Fig. 4 C-E are
``gazedrake.perception.model.learning``; this is its command line.

    python scripts/learn_observation_model.py [--points N] [--seed S]
        [--detector rendered|projection] [--field-of-view DEG]
        [--image-size W H] [--observation-noise F] [--output FILE]
        [--workers W]

writes the model, which records the detector, field of view, resolution
and noise it was learnt for (a scenario refuses a model of another), and,
beside it, the figure. The default output is where a scenario of that
setting looks for it (``scenario.observation_model_path``). The images are
rendered in W processes (default 2); the result does not depend on W.
"""

import os
import sys
import time

from pydrake.systems.sensors import CameraConfig

from gazedrake.command_line import EXIT_CODES_TEXT, EXIT_USAGE, OneLineParser, bounded, output_path, run_main
from gazedrake.output_files import save_whole
from gazedrake.perception.detection.registry import detector_names
from gazedrake.perception.estimation.triangulation import NoiseModel
from gazedrake.perception.model.learning import draw_figure, fit, metadata_text, summary, sweep
from gazedrake.scenario import (
    CAMERA_FOV_Y_DEG,
    MAX_OBSERVATION_NOISE,
    PerceptionConfig,
    RepositoryPath,
    Scenario,
    ScenarioError,
    ValidateScenario,
    learnt_setting,
    observation_model_path,
)
from gazedrake.scenario.validation import MAX_CAMERA_SIDE, MIN_CAMERA_SIDE

POINTS_RANGE = (1, 10_000_000)
"""Data points to record (the sweep renders images until it has at least
this many): a positive count; how many of the 405 cells get data of their
own is printed (6 from a single image and 240 from 10,000 points with the
projection detector, seed 0; the committed rendered model, from 260,008
points, has 262). 10 million
take about 2.5 hours on one worker (150,000 took 134 s)."""


def _scenario(args) -> Scenario:
    """The default Scenario with the sensor of the arguments; exits with
    code 2 and one line on a bad value."""
    scenario = Scenario()
    scenario.perception.detector = args.detector
    scenario.perception.observation_noise = args.observation_noise
    if args.field_of_view is not None:
        scenario.camera.focal = CameraConfig.FovDegrees(y=args.field_of_view)
    if args.image_size is not None:
        scenario.camera.width, scenario.camera.height = args.image_size
    try:
        return ValidateScenario(scenario, check_files=False)
    except ScenarioError as error:
        print(f"learn_observation_model.py: error: {error}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE) from error


def _parser() -> OneLineParser:
    parser = OneLineParser(prog="learn_observation_model.py",
                           description=__doc__.split("\n")[0],
                           epilog=EXIT_CODES_TEXT)
    parser.add_argument("--points", type=bounded(int, *POINTS_RANGE),
                        default=150_000,
                        help="fewest data points to record (default 150000; "
                        f"{POINTS_RANGE[0]:,} to {POINTS_RANGE[1]:,})")
    parser.add_argument("--seed", type=bounded(int, 0, 2**63 - 1), default=0)
    parser.add_argument("--detector", choices=detector_names(),
                        default=PerceptionConfig().detector,
                        help="how images are read (as perception.detector; "
                        "default the Scenario's, %(default)s)")
    parser.add_argument("--field-of-view", type=bounded(float, 1.0, 179.0),
                        metavar="DEG",
                        help="the camera's vertical field of view in "
                             "degrees (default: the Scenario's, "
                             f"{CAMERA_FOV_Y_DEG:g})")
    parser.add_argument("--image-size", type=bounded(int, MIN_CAMERA_SIDE, MAX_CAMERA_SIDE), nargs=2,
                        metavar=("W", "H"),
                        help="the camera's image in pixels (default: the "
                             "Scenario's, 320 240)")
    parser.add_argument("--output", type=output_path,
                        help="the .npz to write (default: where a scenario "
                             "of this setting looks for it); the figure "
                             "goes beside it as .png")
    parser.add_argument("--observation-noise",
                        type=bounded(float, 0.0, MAX_OBSERVATION_NOISE),
                        default=1.0,
                        help="scale of the noise model (0 = noiseless; at "
                        f"most {MAX_OBSERVATION_NOISE:g})")
    parser.add_argument("--workers", type=bounded(int, 1, os.cpu_count() or 1),
                        default=min(2, os.cpu_count() or 1),
                        help="rendering processes (default 2, the cores of "
                             "the reference machine; at most this machine's "
                             "cores)")
    return parser


def _output(parser, args, setting):
    """The model file to write: --output or the setting's default; one
    line and exit code 2 when it is no .npz name or its folder cannot be
    made."""
    output = args.output or RepositoryPath(observation_model_path(setting))
    if output.suffix != ".npz" or output.is_dir():
        parser.error(f"--output {output}: must be a file name ending in .npz")
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"--output {output}: its folder cannot be created: "
                     f"{error.strerror}")
    return output


def _main(argv) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    scenario = _scenario(args)
    setting = learnt_setting(scenario)
    noise = NoiseModel(observation_noise=args.observation_noise)
    output = _output(parser, args, setting)
    data = sweep(scenario, args.points, args.seed, noise,
                 workers=args.workers)
    settings = {"points": len(data.truths), "images": data.images,
                "seed": args.seed, "detector": args.detector}
    model = fit(data, metadata_text(scenario, settings, noise), setting)
    save_whole(output, model.save)
    draw_figure(model, data, scenario, output.with_suffix(".png"),
                f"Triangulation error looking straight ahead "
                f"({len(data.truths)} points, {setting.describe()})")
    print(summary(model, data))
    print(f"wrote {output} and {output.with_suffix('.png')} in "
          f"{time.perf_counter() - start:.0f} s wall time")
    return 0


def main(argv=None) -> int:
    """The command line; every way it ends has its exit code (see the module
    docstring)."""
    return run_main(_main, argv, "learn_observation_model.py")


if __name__ == "__main__":
    sys.exit(main())
