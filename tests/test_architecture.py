"""The package's floors: who may import whom, and typed ports everywhere.

``FLOORS`` is the table of floors, bottom first: every unit (a folder of
gazedrake/, a top-level module of it, or a script) is on exactly one
floor and refers only to its own unit and to units on lower floors.
Units on one floor stand side by side: neither refers to the other. A
reference is read with ``ast`` from the source, wherever it is (also
inside a function): an ``import``, a ``from ... import`` (relative ones
resolved), an ``importlib.import_module`` of a literal or an f-string's
literal start (one it cannot resolve fails), and any string that is the
path or file name of a script (how code runs a script by path, also when
it builds the command in one place and runs it in another). The test
fails on any reference up a floor or sideways, loop or not, but the one
in ``COMMANDS_NAMED_BELOW``; the tests after it inject such references
into real modules and check that they fail.
"""

import ast
from pathlib import Path

import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, PortDataType

from gazedrake.diagram import MakeGazeStation
from gazedrake.scenario import Scenario

REPOSITORY = Path(__file__).resolve().parents[1]
PACKAGE = REPOSITORY / "gazedrake"
SCRIPTS = REPOSITORY / "scripts"

COMMAND_LINES = ("scripts/diagnose_map.py", "scripts/learn_observation_model.py", "scripts/learn_policy.py",
                 "scripts/make_models.py", "scripts/render_diagram.py", "scripts/run_experiment.py",
                 "scripts/simulate.py", "scripts/train_gaze_policy.py")

FLOORS = (
    ("gazedrake",),
    ("immutable", "task_model", "random_streams", "event_clock", "output_files", "repository", "process_pool"),
    ("messages", "log_records", "command_line", "scenario.schema"),
    ("arm_model",),
    ("robot", "world"),
    ("perception",),
    ("decision", "control"),
    ("scenario", "replay", "trial_log"),
    ("station", "agent"),
    ("diagram", "workspace_reach"),
    ("trial",),
    ("experiment", "rl"),
    ("commands",),
    ("cli",) + COMMAND_LINES,
    ("benchmarks",),
    ("scripts/benchmark.py",),
)
"""Bottom first. "gazedrake" is the package's own ``__init__`` (which
holds nothing but its docstring, so every module may import it); a folder
stands for every module in it but those named on their own ("folder.module",
as the Scenario's schema, plain data on a low floor of its own); a script
is named by its path. The manual's architecture page (docs/architecture.md)
draws this table."""

FLOOR_OF = {unit: level for level, units in enumerate(FLOORS) for unit in units}

COMMANDS_NAMED_BELOW = {("scenario", "scripts/learn_observation_model.py")}
"""The one reference up the floors the table allows, and only because it
is the text of a command, not an import: the scenario's error for an
observation model learnt for another sensor names the command that learns
the right one (``scenario.learn_model_command``, which
``run_experiment.py --learn-models`` also runs). tests/test_model_setting.py
and tests/test_experiment_studies.py keep that command true."""

UNREADABLE = "a dynamic import whose module the test cannot read"


def _script_units() -> set[str]:
    return {f"scripts/{path.name}" for path in SCRIPTS.glob("*.py")}


def _package_unit(module: str) -> str:
    """The unit of a dotted gazedrake name (gazedrake.arm_model.qmdp.X ->
    decision, gazedrake.trial -> trial, gazedrake -> gazedrake)."""
    parts = module.split(".")
    if ".".join(parts[1:3]) in FLOOR_OF:
        return ".".join(parts[1:3])
    return parts[1] if len(parts) > 1 else "gazedrake"


def _source_files() -> dict[str, Path]:
    """Every checked file, by its path in the repository."""
    files = sorted(PACKAGE.rglob("*.py")) + sorted(SCRIPTS.glob("*.py"))
    return {path.relative_to(REPOSITORY).as_posix(): path for path in files}


def unit_of_file(relative: str) -> str:
    """The unit a file (a path in the repository) belongs to."""
    if relative.startswith("scripts/"):
        return relative
    return _package_unit(_module_of_file(relative))


def _module_of_file(relative: str) -> str:
    parts = list(Path(relative).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolved(node: ast.ImportFrom, relative: str) -> str:
    """The absolute module of a ``from ... import``."""
    if not node.level:
        return node.module or ""
    package = _module_of_file(relative).split(".")
    if not relative.endswith("__init__.py"):
        package = package[:-1]
    base = package[:len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _dynamic_import(node: ast.Call) -> str | None:
    """The module an ``importlib.import_module(...)`` or ``__import__(...)``
    call names: a literal, the complete dotted part of an f-string's
    literal start (f"gazedrake.benchmarks.{area}" -> gazedrake.benchmarks),
    or UNREADABLE when that could be any unit of ours; None for any other
    call."""
    name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
    if name not in ("import_module", "__import__"):
        return None
    argument = node.args[0] if node.args else None
    if isinstance(argument, ast.Constant) and isinstance(argument.value, str):
        return argument.value
    start = ""
    if isinstance(argument, ast.JoinedStr) and argument.values and isinstance(argument.values[0], ast.Constant):
        start = argument.values[0].value
    complete = start.rpartition(".")[0]
    if complete.split(".")[0] != "gazedrake" and not "gazedrake.".startswith(start):
        return complete   # not ours, whatever follows
    return complete if "." in complete else UNREADABLE


def _script_named(text: str, scripts: set[str]) -> str | None:
    """The script a string is the path or file name of ("simulate.py",
    "scripts/simulate.py"), or None."""
    path = Path(text)
    if path.parent.as_posix() in (".", "scripts") and f"scripts/{path.name}" in scripts:
        return f"scripts/{path.name}"
    return None


def references(relative: str, source: str, scripts: set[str] | None = None) -> set[str]:
    """The units that the file at ``relative`` (its path in the repository)
    with text ``source`` refers to: the gazedrake units it imports, the
    scripts whose path or file name it holds as a string (wherever: a
    command is often built in one place and run in another), and
    UNREADABLE for a dynamic import it cannot resolve."""
    scripts = _script_units() if scripts is None else scripts
    modules, units = set(), set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            modules |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            module = _resolved(node, relative)
            modules.add(module)
            # "from gazedrake import trial" imports gazedrake.trial
            modules |= {f"{module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Call) and (module := _dynamic_import(node)) is not None:
            if module == UNREADABLE:
                units.add(UNREADABLE)
            modules.add(module)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if (script := _script_named(node.value, scripts)) is not None:
                units.add(script)
    return units | {_package_unit(m) for m in modules if m.split(".")[0] == "gazedrake"}


def upward_references(relative: str, source: str, scripts: set[str] | None = None) -> list[str]:
    """Every reference of the file that points up a floor, sideways on its
    floor, to a unit on no floor, or that cannot be read, as texts (the
    COMMANDS_NAMED_BELOW pass)."""
    here = unit_of_file(relative)
    floor = FLOOR_OF.get(here)
    if floor is None:
        return [f"{here} is on no floor"]
    bad = []
    for unit in sorted(references(relative, source, scripts) - {here}):
        level = FLOOR_OF.get(unit)
        if (here, unit) in COMMANDS_NAMED_BELOW:
            continue
        if level is None:
            bad.append(f"{unit} (on no floor)")
        elif level >= floor:
            bad.append(f"{unit} (floor {level}, {here} is on floor {floor})")
    return bad


def test_every_module_and_script_is_on_exactly_one_floor():
    units = [unit for floor in FLOORS for unit in floor]
    assert len(units) == len(set(units)), "a unit is on two floors"
    present = {unit_of_file(relative) for relative in _source_files()}
    assert present == set(units), (f"on no floor: {sorted(present - set(units))}; "
                                   f"no such unit: {sorted(set(units) - present)}")


@pytest.mark.parametrize("relative", sorted(_source_files()))
def test_no_reference_points_up_a_floor(relative):
    source = (REPOSITORY / relative).read_text()
    assert upward_references(relative, source) == []


def test_each_command_named_below_its_script_is_still_named():
    """COMMANDS_NAMED_BELOW lists only references that exist, so it grows
    no stale hole in the check."""
    for unit, script in COMMANDS_NAMED_BELOW:
        files = [relative for relative in _source_files() if unit_of_file(relative) == unit]
        assert any(script in references(relative, (REPOSITORY / relative).read_text())
                   for relative in files), (unit, script)


INJECTED = [
    ("gazedrake/perception/memory/beliefs.py", "from gazedrake.trial_log import TrialLog"),
    ("gazedrake/robot/arm_ik.py", "def later():\n    import gazedrake.trial_log as log"),
    ("gazedrake/robot/arm_ik.py", "from ..decision import qmdp"),
    ("gazedrake/decision/gaze_values.py", "from . import arbiter\nfrom .. import scenario"),
    ("gazedrake/decision/gaze_values.py", "import importlib\nimportlib.import_module(f'gazedrake.experiment.{name}')"),
    ("gazedrake/decision/gaze_values.py", "import importlib\nimportlib.import_module(f'gazedrake.{name}')"),
    ("gazedrake/decision/gaze_values.py", "import importlib\nimportlib.import_module(name)"),
    ("gazedrake/world/task.py", "from gazedrake.robot import gaze_geometry"),
    ("gazedrake/control/policies.py", "from gazedrake.decision import gaze_values"),
    ("gazedrake/decision/arbiter.py", "from gazedrake.control.policies import arm_outlook"),
    ("gazedrake/arm_model/outcomes.py", "from gazedrake.world.scene_models import CONTAINER_SIZE"),
    ("gazedrake/task_model.py", "from gazedrake.event_clock import EventClock"),
    ("gazedrake/messages.py", "from gazedrake import log_records"),
    ("gazedrake/scenario/schema.py", "from gazedrake.perception.detection.registry import detector_kind"),
    ("gazedrake/scenario/schema.py", "from gazedrake.scenario import validation"),
    ("gazedrake/scenario/schema.py", "from . import learnt_files"),
    ("gazedrake/scenario/schema.py", "from gazedrake import messages"),
    ("gazedrake/station.py", "from gazedrake.agent import MakeAgent"),
    ("gazedrake/agent.py", "from gazedrake.diagram import ConnectByName"),
    ("gazedrake/trial.py", "import subprocess\nsubprocess.run([sys.executable, 'scripts/simulate.py'])"),
    ("gazedrake/experiment/runner.py", "COMMAND = ['simulate.py', '--seed']"),
    ("gazedrake/experiment/runner.py", "SCRIPT = REPOSITORY / 'scripts' / 'make_models.py'"),
    ("gazedrake/benchmarks/study.py", "timed_script('benchmark.py', '--only', 'trial')"),
    ("scripts/simulate.py", "from gazedrake.benchmarks import trial"),
    ("scripts/simulate.py", "subprocess.run(['scripts/render_diagram.py', '--write'])"),
    ("scripts/learn_policy.py", "runpy.run_path('scripts/learn_observation_model.py')"),
]


def test_the_injected_references_are_there_to_catch():
    """Each injection below is into a real file, clean as it stands, so the
    failure the next test sees is the injected line's."""
    for relative, _ in INJECTED:
        assert upward_references(relative, (REPOSITORY / relative).read_text()) == []


@pytest.mark.parametrize("relative, injected", INJECTED)
def test_the_floor_check_catches_an_injected_upward_sideways_or_unreadable_reference(relative, injected):
    """Appended to a real module's text, each of these fails the floor
    test: an import upward (also lazy, relative, or dynamic), sideways on
    one floor, a dynamic import it cannot resolve, or a script's path
    (run, or built into a command run elsewhere)."""
    source = (REPOSITORY / relative).read_text() + "\n" + injected + "\n"
    assert upward_references(relative, source) != []


def test_the_floor_check_places_every_new_module():
    assert upward_references("gazedrake/new_module.py", "import numpy\n") == ["new_module is on no floor"]
    assert upward_references("scripts/new_script.py", "import numpy\n") == ["scripts/new_script.py is on no floor"]


@pytest.mark.parametrize("relative, injected", [
    ("gazedrake/perception/memory/beliefs.py", "from gazedrake.task_model import SIDES\nfrom . import triangulation"),
    ("gazedrake/scenario/validation.py", "from gazedrake.scenario.schema import Scenario\nfrom . import schema"),
    ("gazedrake/scenario/schema.py", "from gazedrake.repository import REPOSITORY_ROOT"),
    ("gazedrake/benchmarks/study.py", "timed_script('simulate.py', '--duration', '1')"),
    ("scripts/benchmark.py", "importlib.import_module(f'gazedrake.benchmarks.{area}')"),
    ("gazedrake/experiment/specs.py", "from gazedrake import scenario\nimportlib.import_module(f'yaml.{x}')"),
    ("gazedrake/trial.py", "HELP = 'see scripts/simulate.py --help'"),
    ("scripts/benchmark.py", "runpy.run_path('scripts/benchmark.py')\nrunpy.run_path('benchmark.py')"),
])
def test_the_floor_check_lets_a_downward_reference_pass(relative, injected):
    """Downward and within a unit, imports and scripts' names pass (a
    script's name inside a longer text is no path)."""
    source = (REPOSITORY / relative).read_text() + "\n" + injected + "\n"
    assert upward_references(relative, source) == []


def _unit_graph() -> dict[str, set[str]]:
    """Unit -> the units it refers to, for every checked file (but the
    COMMANDS_NAMED_BELOW)."""
    graph: dict[str, set[str]] = {}
    for relative, path in _source_files().items():
        here = unit_of_file(relative)
        targets = {unit for unit in references(relative, path.read_text())
                   if (here, unit) not in COMMANDS_NAMED_BELOW}
        graph.setdefault(here, set()).update(targets - {here})
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` as a path, or [] when it has none."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        stack.pop()
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c",
                                                          "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_no_import_cycle_between_the_folders_of_the_package():
    graph = _unit_graph()
    assert {"control", "decision", "perception", "world"} <= set(graph)
    assert _cycle(graph) == []


def test_no_untyped_abstract_port_in_the_source():
    offenders = [str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                 if "Value(object())" in p.read_text()]
    assert offenders == []


@pytest.mark.parametrize("overrides", [
    {},
    {"perception": {"detector": "projection"}},
    {"perception": {"mode": "oracle"}, "policy": {"name": "scripted"},
     "arbiter": {"strategy": "arm_targets"}},
])
def test_every_abstract_port_of_the_diagram_has_a_typed_model(overrides):
    """Drake checks a connection of abstract ports by the model value's
    type; a bare ``object`` model would accept anything."""
    scenario = Scenario()
    for group, fields in overrides.items():
        for key, value in fields.items():
            setattr(getattr(scenario, group), key, value)
    untyped = []
    for system in _leaf_systems(MakeGazeStation(scenario).diagram):
        ports = [system.get_input_port(i)
                 for i in range(system.num_input_ports())]
        ports += [system.get_output_port(i)
                  for i in range(system.num_output_ports())]
        for port in ports:
            if port.get_data_type() != PortDataType.kAbstractValued:
                continue
            value = port.Allocate()
            assert isinstance(value, AbstractValue)
            if type(value.get_value()) is object:
                untyped.append(f"{system.get_name()}.{port.get_name()}")
    assert untyped == []


def _leaf_systems(system) -> list:
    """The leaf systems of ``system``, through every nested Diagram."""
    if not isinstance(system, Diagram):
        return [system]
    return [leaf for child in system.GetSystems() for leaf in _leaf_systems(child)]


def test_a_diagram_loads_each_learnt_file_once(monkeypatch):
    from gazedrake import agent

    loads = {"model": 0, "q": 0}
    load_model, load_q = agent.ObservationModel.load, agent.load_q

    def counted_model(path):
        loads["model"] += 1
        return load_model(path)

    def counted_q(path):
        loads["q"] += 1
        return load_q(path)

    monkeypatch.setattr(agent.ObservationModel, "load", counted_model)
    monkeypatch.setattr(agent, "load_q", counted_q)
    MakeGazeStation(Scenario())
    assert loads == {"model": 1, "q": 1}


def test_one_strategy_registry_names_builds_and_flags_every_strategy():
    """The Scenario, the scripts and the studies read the names from one
    place; every name has a class that says whether it deliberates (the
    paper's rule does, its baselines do not)."""
    from gazedrake.decision.strategies import strategy_entry, strategy_names
    from gazedrake.scenario import ScenarioError, ValidateScenario

    assert all(isinstance(strategy_entry(n).strategy_class.deliberates, bool) for n in strategy_names())
    assert strategy_entry("reward").deliberates
    assert not strategy_entry("random").deliberates and not strategy_entry("round_robin").deliberates
    for name in strategy_names():
        scenario = Scenario()
        scenario.arbiter.strategy = name
        ValidateScenario(scenario)
    scenario.arbiter.strategy = "no_such_strategy"
    with pytest.raises(ScenarioError):
        ValidateScenario(scenario)
