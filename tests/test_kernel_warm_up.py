"""No compilation on a trial's clock: after ``WarmKernels`` a trial calls
no compiled kernel with argument types it has not yet been compiled (or
loaded from the cache) for. Each case runs in a fresh process, so that
what earlier tests compiled cannot hide a kernel the warm-up misses."""

import json
import subprocess
import sys

import pytest
from conftest import REPOSITORY

_SCRIPT = """
import json, sys
from numba.core.registry import CPUDispatcher
from gazedrake import trial
from gazedrake.scenario import LoadScenario

def signatures():
    found = set()
    for name, module in list(sys.modules.items()):
        if name.startswith("gazedrake"):
            for attribute, value in vars(module).items():
                if isinstance(value, CPUDispatcher):
                    found |= {f"{name}.{attribute}{signature}" for signature in value.signatures}
    return found

scenario = LoadScenario(data=sys.argv[1])
trial.WarmKernels(scenario)
warmed = signatures()
trial.RunTrial(scenario)
print(json.dumps(sorted(signatures() - warmed)))
"""


@pytest.mark.parametrize("condition", [
    "perception: {detector: projection}\n"
    "arbiter: {strategy: reward_horizon}",
    "arbiter: {strategy: reward}",
])
def test_a_warmed_trial_compiles_nothing(condition):
    override = condition + "\ntask: {seconds_per_trial: 40.0}\nrandom_seed: 3"
    done = subprocess.run([sys.executable, "-c", _SCRIPT, override], cwd=REPOSITORY, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.splitlines()[-1]) == []


def test_the_warm_up_runs_once_per_condition(monkeypatch):
    from gazedrake import trial
    from gazedrake.scenario import Scenario

    started = []
    monkeypatch.setattr(trial, "_warm_conditions", set())
    monkeypatch.setattr(trial, "StartTrial", lambda scenario: started.append(scenario) or (None, None))
    class Clock:
        def __init__(self, simulator):
            pass

        def AdvanceTo(self, time):
            pass

    monkeypatch.setattr(trial, "EventClock", Clock)
    scenario = Scenario()
    trial.WarmKernels(scenario)
    trial.WarmKernels(scenario)
    assert len(started) == 1
    assert started[0].task.seconds_per_trial == trial.WARM_UP_SECONDS
    assert started[0].arbiter.decision_time == "zero"
    scenario.arbiter.strategy = "random"
    trial.WarmKernels(scenario)
    assert len(started) == 2
