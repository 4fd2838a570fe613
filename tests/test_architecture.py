"""The package's floors: who may import whom, and typed ports everywhere.

Imports are read with ``ast`` (every ``import`` and ``from ... import``,
also those inside functions), so the checks hold for lazy imports too.
"""

import ast
from pathlib import Path

import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import PortDataType

from gazedrake.diagram import MakeGazeStation
from gazedrake.scenario import Scenario

PACKAGE = Path(__file__).resolve().parents[1] / "gazedrake"

FLOOR = {"task_model", "messages", "log_records", "immutable",
         "random_streams"}
"""The bottom floor: every layer imports it, it imports nothing else of
ours."""


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _imports(path: Path) -> set[str]:
    """The gazedrake modules (or packages) that ``path`` imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            # "from gazedrake.world import task" imports gazedrake.world.task
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {name for name in found if name.split(".")[0] == "gazedrake"}


def _unit(module: str) -> str:
    """The folder of gazedrake/ a module belongs to, or the top-level
    module itself (gazedrake.decision.qmdp -> decision, gazedrake.diagram ->
    diagram)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _unit_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        here = _unit(module)
        targets = {_unit(m) for m in _imports(path) if m in modules}
        graph.setdefault(here, set()).update(targets - {here, ""})
    graph.pop("", None)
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


@pytest.mark.parametrize("floor", sorted(FLOOR))
def test_the_floor_imports_only_the_floor(floor):
    imported = {m.split(".")[1] for m in
                _imports(PACKAGE / f"{floor}.py")}
    assert imported <= FLOOR, f"{floor} imports {imported - FLOOR}"


def test_the_lower_layers_do_not_import_the_upper_ones():
    """world and robot sit right above the floor; perception above them;
    control and decision above perception."""
    graph = _unit_graph()
    below = {"world": {"robot"}, "robot": set(),
             "perception": {"world", "robot"},
             "control": {"world", "robot", "perception", "decision"},
             "decision": {"world", "robot", "perception"}}
    for layer, allowed in below.items():
        ours = {u for u in graph[layer] if u in below}
        assert ours <= allowed, f"{layer} imports {ours - allowed}"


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
