"""Learns the observation model of monocular triangulation (paper Sec. II-D-3).

The sweep over fixations and object positions in spherical coordinates, the
fit of one bivariate Gaussian per cell and the figure like Fig. 4 C-E are
``gazedrake.perception.observation_learning``; this is its command line.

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

import argparse
import time
from pathlib import Path

from pydrake.systems.sensors import CameraConfig

from gazedrake.perception.observation_learning import draw_figure, fit, metadata_text, summary, sweep
from gazedrake.perception.triangulation import NoiseModel
from gazedrake.scenario import (
    CAMERA_FOV_Y_DEG,
    RepositoryPath,
    Scenario,
    ScenarioError,
    ValidateScenario,
    learnt_setting,
    observation_model_path,
)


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
        raise SystemExit(f"learn_observation_model.py: error: {error}") from error


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=150_000,
                        help="fewest data points to record (default 150000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--detector", choices=("rendered", "projection"),
                        default="rendered",
                        help="how images are read (as perception.detector)")
    parser.add_argument("--field-of-view", type=float, metavar="DEG",
                        help="the camera's vertical field of view in "
                             "degrees (default: the Scenario's, "
                             f"{CAMERA_FOV_Y_DEG:g})")
    parser.add_argument("--image-size", type=int, nargs=2,
                        metavar=("W", "H"),
                        help="the camera's image in pixels (default: the "
                             "Scenario's, 320 240)")
    parser.add_argument("--output", type=Path,
                        help="the .npz to write (default: where a scenario "
                             "of this setting looks for it); the figure "
                             "goes beside it as .png")
    parser.add_argument("--observation-noise", type=float, default=1.0,
                        help="scale of the noise model (0 = noiseless)")
    parser.add_argument("--workers", type=int, default=2,
                        help="rendering processes (default 2, the cores of "
                             "the reference machine)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    scenario = _scenario(args)
    setting = learnt_setting(scenario)
    noise = NoiseModel(observation_noise=args.observation_noise)
    output = args.output or RepositoryPath(observation_model_path(setting))
    data = sweep(scenario, args.points, args.seed, noise,
                 workers=args.workers, detector=args.detector)
    settings = {"points": len(data.truths), "images": data.images,
                "seed": args.seed, "detector": args.detector}
    model = fit(data, metadata_text(scenario, settings, noise), setting)
    output.parent.mkdir(parents=True, exist_ok=True)
    model.save(output)
    draw_figure(model, data, scenario, output.with_suffix(".png"),
                f"Triangulation error looking straight ahead "
                f"({len(data.truths)} points, {setting.describe()})")
    print(summary(model, data))
    print(f"wrote {output} and {output.with_suffix('.png')} in "
          f"{time.perf_counter() - start:.0f} s wall time")


if __name__ == "__main__":
    main()
