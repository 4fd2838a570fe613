"""Shared fixtures: the humanoid plant and short deterministic trials."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from gazedrake.arm_model.smdp import load_q
from gazedrake.event_clock import EventClock
from gazedrake.log_records import LOG_RECORDS
from gazedrake.perception.model.observation_model import ObservationModel
from gazedrake.scenario import Scenario
from gazedrake.trial_log import EventLogSink
from gazedrake.world.scene import MakeHumanoidPlant

REPOSITORY = Path(__file__).resolve().parent.parent


def load_script(name: str):
    """``scripts/<name>.py`` imported as a module, so a test can call its
    ``main()``."""
    spec = importlib.util.spec_from_file_location(
        name, REPOSITORY / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


UNSEEN_DIFFUSION = {"diffusion_std": Scenario().perception.diffusion_std,
                    "unseen_interval": Scenario().perception.unseen_interval}
"""The Scenario's unseen-diffusion rule, as a ``VisualMemory`` takes it."""

EYE = np.array([0.063, -0.034, 0.341])
"""The right eye at the head's rest posture (world frame)."""


@pytest.fixture(scope="session")
def q():
    """The committed learnt Q-values of the arm SMDP."""
    return load_q(Path(__file__).resolve().parents[1] / "models"
                  / "arm_policy.npz").q


@pytest.fixture(scope="session")
def model():
    """A synthetic observation model: 3 mm foveal, 2 cm peripheral."""
    return ObservationModel.synthetic(EYE, foveal_std=0.003,
                                      peripheral_std=0.02)


@pytest.fixture(scope="session")
def humanoid_plant():
    """The humanoid alone, root welded as in the scene."""
    return MakeHumanoidPlant()


def deterministic_scenario(**task) -> Scenario:
    """The default scenario with zero decision time (bit-for-bit
    repeatable) and the given task fields."""
    scenario = Scenario()
    scenario.arbiter.decision_time = "zero"
    for key, value in task.items():
        setattr(scenario.task, key, value)
    return scenario


class LoggedSystem:
    """One logging system on its own with the trial log attached: a
    Diagram of ``system`` and an ``EventLogSink`` reading its
    ``log_records``. Fix the system's inputs on ``context`` (its own
    Context in the Diagram's), then ``start`` opens the log and makes the
    event clock."""

    def __init__(self, system, *, partners=(), connections=()):
        """``partners`` are further systems of the Diagram, ``connections``
        (output port, input port) pairs among them and ``system``."""
        builder = DiagramBuilder()
        builder.AddSystem(system)
        for partner in partners:
            builder.AddSystem(partner)
        for output, input_ in connections:
            builder.Connect(output, input_)
        self.sink = builder.AddNamedSystem("trial_log", EventLogSink(
            producers=[system.get_name()]))
        builder.Connect(system.GetOutputPort(LOG_RECORDS),
                        self.sink.GetInputPort(system.get_name()))
        diagram = builder.Build()
        self.root_context = diagram.CreateDefaultContext()
        self.context = system.GetMyMutableContextFromRoot(self.root_context)
        self.simulator = Simulator(diagram, self.root_context)

    def start(self) -> EventClock:
        self.simulator.Initialize()
        return EventClock(self.simulator)

    @property
    def log(self):
        return self.sink.GetLog(
            self.sink.GetMyContextFromRoot(self.root_context))


def camera_aimed_at(point):
    """The pose of a camera at the origin looking at ``point``, its image
    x horizontal (no roll)."""
    z = np.asarray(point, float) / np.linalg.norm(point)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return pose


class InstantPool:
    """A study runner's ``LocalPool`` stand-in that answers every spec at
    once with ``outcome(key, spec)`` (a ``TrialOutcome``), so that the
    runner's own behaviour is tested in milliseconds."""

    def __init__(self, workers, tasks_per_worker=20):
        self._outcomes = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def submit(self, todo, base_yaml, keep_log):
        self._outcomes += [(key, self.outcome(key, spec)) for key, spec in todo.items()]

    def pending(self):
        return bool(self._outcomes)

    def poll(self, timeout):
        out, self._outcomes = self._outcomes, []
        return out
