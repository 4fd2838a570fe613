"""The package's floors: who may import whom, and typed ports everywhere.

``FLOORS`` is the table of floors, bottom first: every unit (a folder of
gazedrake/, a top-level module of it, or a script) is on exactly one
floor and refers only to its own unit and to units on lower floors.
Units on one floor stand side by side: neither refers to the other. A
reference is read with ``ast`` from the source, wherever it is (also
inside a function): an ``import``, a ``from ... import`` (relative ones
resolved), an ``importlib.import_module`` of a literal or an f-string's
literal start, and a call given the path or file name of a script (how
code runs a script by path).
"""

import ast
from pathlib import Path

import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import PortDataType

from gazedrake.diagram import MakeGazeStation
from gazedrake.scenario import Scenario

REPOSITORY = Path(__file__).resolve().parents[1]
PACKAGE = REPOSITORY / "gazedrake"
SCRIPTS = REPOSITORY / "scripts"

COMMAND_LINES = ("scripts/diagnose_map.py", "scripts/learn_observation_model.py", "scripts/learn_policy.py",
                 "scripts/make_models.py", "scripts/render_diagram.py", "scripts/run_experiment.py",
                 "scripts/simulate.py")

FLOORS = (
    ("gazedrake",),
    ("immutable", "task_model", "random_streams", "event_clock"),
    ("messages", "log_records"),
    ("robot", "world"),
    ("perception",),
    ("decision",),
    ("control",),
    ("scenario", "replay", "trial_log"),
    ("diagram",),
    ("trial",),
    ("experiment",),
    COMMAND_LINES,
    ("benchmarks",),
    ("scripts/benchmark.py",),
)
"""Bottom first. "gazedrake" is the package's own ``__init__`` (which
holds nothing but its docstring, so every module may import it); a folder
stands for every module in it; a script is named by its path. The
README's "Floors" draws this table."""

FLOOR_OF = {unit: level for level, units in enumerate(FLOORS) for unit in units}


def _script_units() -> set[str]:
    return {f"scripts/{path.name}" for path in SCRIPTS.glob("*.py")}


def _package_unit(module: str) -> str:
    """The unit of a dotted gazedrake name (gazedrake.decision.qmdp.X ->
    decision, gazedrake.trial -> trial, gazedrake -> gazedrake)."""
    parts = module.split(".")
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


def _literal_start(node) -> str | None:
    """A string literal, or the literal start of an f-string."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr) and node.values and isinstance(node.values[0], ast.Constant):
        return node.values[0].value.rstrip(".")
    return None


def _dynamic_import(node: ast.Call) -> str | None:
    """The module an ``importlib.import_module(...)`` or ``__import__(...)``
    call names, as far as its text is literal."""
    name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
    if name in ("import_module", "__import__") and node.args:
        return _literal_start(node.args[0])
    return None


def _scripts_run(node: ast.Call, scripts: set[str]) -> set[str]:
    """The scripts a call is given by path or file name, directly or in a
    list or tuple of its arguments."""
    found = set()
    arguments = [*node.args, *(k.value for k in node.keywords)]
    for argument in arguments:
        items = argument.elts if isinstance(argument, (ast.List, ast.Tuple)) else [argument]
        for item in items:
            text = _literal_start(item)
            if text is None:
                continue
            path = Path(text)
            if path.parent.as_posix() in (".", "scripts") and f"scripts/{path.name}" in scripts:
                found.add(f"scripts/{path.name}")
    return found


def references(relative: str, source: str, scripts: set[str] | None = None) -> set[str]:
    """The units that the file at ``relative`` (its path in the repository)
    with text ``source`` refers to: gazedrake units it imports and scripts
    it runs by path (see the module docstring)."""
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
        elif isinstance(node, ast.Call):
            if (module := _dynamic_import(node)) is not None:
                modules.add(module)
            units |= _scripts_run(node, scripts)
    return units | {_package_unit(m) for m in modules if m.split(".")[0] == "gazedrake"}


def upward_references(relative: str, source: str, scripts: set[str] | None = None) -> list[str]:
    """Every reference of the file that points up a floor, sideways on its
    floor, or to a unit on no floor, as "unit (floor n)" texts."""
    here = unit_of_file(relative)
    floor = FLOOR_OF.get(here)
    if floor is None:
        return [f"{here} is on no floor"]
    bad = []
    for unit in sorted(references(relative, source, scripts) - {here}):
        level = FLOOR_OF.get(unit)
        if level is None or level >= floor:
            bad.append(f"{unit} (floor {level}, {here} is on floor {floor})")
    return bad


def test_every_module_and_script_is_on_exactly_one_floor():
    units = [unit for floor in FLOORS for unit in floor]
    assert len(units) == len(set(units)), "a unit is on two floors"
    present = {unit_of_file(relative) for relative in _source_files()}
    assert present == set(units), (f"on no floor: {sorted(present - set(units))}; "
                                   f"no such unit: {sorted(set(units) - present)}")


@pytest.mark.parametrize("relative", sorted(_source_files()))
def test_no_import_points_up_a_floor(relative):
    source = (REPOSITORY / relative).read_text()
    assert upward_references(relative, source) == []


SCRIPTS_FOR_THE_CHECK = {"scripts/simulate.py", "scripts/benchmark.py"}


@pytest.mark.parametrize("relative, source", [
    ("gazedrake/perception/memory.py", "from gazedrake.trial_log import TrialLog\n"),
    ("gazedrake/robot/arm.py", "def later():\n    import gazedrake.trial_log as log\n"),
    ("gazedrake/robot/arm.py", "from ..decision import qmdp\n"),
    ("gazedrake/decision/qmdp.py", "from . import arbiter\nfrom .. import scenario\n"),
    ("gazedrake/decision/qmdp.py", "import importlib\nimportlib.import_module(f'gazedrake.experiment.{name}')\n"),
    ("gazedrake/world/task.py", "from gazedrake.robot import gaze_geometry\n"),
    ("gazedrake/trial.py", "import subprocess\nsubprocess.run([sys.executable, 'scripts/simulate.py'])\n"),
    ("gazedrake/benchmarks/study.py", "timed('benchmark.py', '--only', 'trial')\n"),
    ("gazedrake/new_module.py", "import numpy\n"),
])
def test_the_floor_check_catches_an_upward_sideways_or_unplaced_reference(relative, source):
    """Injected into a copy of a module's text, each of these fails the
    floor test: upward (also lazy, relative, dynamic, or a script run by
    path), sideways on one floor, or from a module on no floor."""
    assert upward_references(relative, source, SCRIPTS_FOR_THE_CHECK) != []


@pytest.mark.parametrize("relative, source", [
    ("gazedrake/perception/memory.py", "from gazedrake.task_model import SIDES\nfrom . import beliefs\n"),
    ("gazedrake/benchmarks/study.py", "timed('simulate.py', '--duration', '1')\n"),
    ("scripts/benchmark.py", "importlib.import_module(f'gazedrake.benchmarks.{area}')\n"),
    ("gazedrake/experiment/specs.py", "from gazedrake import scenario\n"),
])
def test_the_floor_check_lets_a_downward_reference_pass(relative, source):
    assert upward_references(relative, source, SCRIPTS_FOR_THE_CHECK) == []


def _unit_graph() -> dict[str, set[str]]:
    """Unit -> the units it refers to, for every checked file."""
    graph: dict[str, set[str]] = {}
    for relative, path in _source_files().items():
        here = unit_of_file(relative)
        graph.setdefault(here, set()).update(references(relative, path.read_text()) - {here})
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
    diagram = MakeGazeStation(scenario).diagram
    untyped = []
    for system in diagram.GetSystems():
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


def test_a_diagram_loads_each_learnt_file_once(monkeypatch):
    from gazedrake import diagram

    loads = {"model": 0, "q": 0}
    load_model, load_q = diagram.ObservationModel.load, diagram.load_q

    def counted_model(path):
        loads["model"] += 1
        return load_model(path)

    def counted_q(path):
        loads["q"] += 1
        return load_q(path)

    monkeypatch.setattr(diagram.ObservationModel, "load", counted_model)
    monkeypatch.setattr(diagram, "load_q", counted_q)
    MakeGazeStation(Scenario())
    assert loads == {"model": 1, "q": 1}


def test_one_strategy_registry_names_builds_and_flags_every_strategy():
    """The Scenario, the scripts and the studies read the names from one
    place; every name has a class that says whether it deliberates."""
    from gazedrake.decision.gaze_strategies import STRATEGIES
    from gazedrake.decision.strategies import SCRIPTED_STRATEGIES, STRATEGY_NAMES
    from gazedrake.scenario import ScenarioError, ValidateScenario

    classes = {**STRATEGIES, **SCRIPTED_STRATEGIES}
    assert tuple(classes) == STRATEGY_NAMES
    assert {n for n, c in classes.items() if c.deliberates} == {
        "reward", "reward_horizon", "reward_uncertainty", "full_information", "uncertainty"}
    for name in STRATEGY_NAMES:
        scenario = Scenario()
        scenario.arbiter.strategy = name
        ValidateScenario(scenario)
    scenario.arbiter.strategy = "no_such_strategy"
    with pytest.raises(ScenarioError):
        ValidateScenario(scenario)
