"""What one label-image render costs, by object-pool size.

Every pool slot is a body in the scene, parked far behind the robot when
unused: outside the camera's view, yet the renderer still updates and
culls it each render. Builds the paper's station with pools of 2, 12 and
80 objects (two on the table, the rest parked), moves the gaze to 200
table points in turn and reads the label image at each, as a fixation
does. Figures per pool size: mean CPU (ms, all threads) and wall time per
render.
"""

import time

import numpy as np
from pydrake.systems.analysis import Simulator

from gazedrake.control.gaze_controller import GazeState
from gazedrake.diagram import MakeGazeStation
from gazedrake.immutable import frozen_array
from gazedrake.robot import gaze_geometry
from gazedrake.scenario import Scenario

POOL_SIZES = (2, 12, 80)


def _fixation_points(count, seed) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.25, 0.55, count),
                            rng.uniform(-0.3, 0.3, count),
                            np.zeros(count)])


def render_ms(pool: int, points: np.ndarray) -> tuple[float, float]:
    """Mean CPU and wall milliseconds of one label render, with the gaze
    settled on each of ``points`` in turn."""
    scenario = Scenario()
    scenario.task.max_objects = pool
    station = MakeGazeStation(scenario)
    simulator = Simulator(station.diagram)
    simulator.Initialize()
    context = simulator.get_mutable_context()
    gaze = station.gaze
    gaze_context = gaze.GetMyMutableContextFromRoot(context)
    camera = station.station.diagram.GetSubsystemByName(
        f"rgbd_sensor_{scenario.camera.name}")
    camera_context = camera.GetMyContextFromRoot(context)
    label_image = camera.GetOutputPort("label_image")
    postures = [gaze_geometry.solve_head_angles(p) for p in points]
    label_image.Eval(camera_context)  # warm-up
    wall, cpu = time.perf_counter(), time.process_time()
    for k, (point, q) in enumerate(zip(points, postures)):
        gaze_context.get_mutable_abstract_state(0).set_value(GazeState(
            k + 1, frozen_array(point), -1.0, -1.0, frozen_array(q),
            frozen_array(q)))
        label_image.Eval(camera_context)
    n = len(points)
    return ((time.process_time() - cpu) * 1e3 / n,
            (time.perf_counter() - wall) * 1e3 / n)


def run(count=200, seed=0) -> dict:
    points = _fixation_points(count, seed)
    figures = {}
    for pool in POOL_SIZES:
        cpu, wall = render_ms(pool, points)
        figures[f"pool_{pool}_cpu_ms"] = cpu
        figures[f"pool_{pool}_wall_ms"] = wall
    return figures
