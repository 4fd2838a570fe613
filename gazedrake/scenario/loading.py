"""``LoadScenario``: a scenario from a YAML file and/or text, on top of the
defaults, through Drake's ``yaml_load_typed``, the one YAML path. Before
it, the text is read as a stream of YAML events (which builds nothing) and
refused in one line naming the field and line when it holds what the
loader would turn into a foreign or unbounded value (``_YamlShape``); when
``yaml_load_typed`` refuses the data, the schema walker ``_check_fields``
names the field its message leaves out. ``ScenarioToYaml`` writes a
scenario back out.
"""

import dataclasses as dc
import re
import types
import typing
from pathlib import Path

import yaml
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump_typed, yaml_load_data, yaml_load_typed

from gazedrake.scenario.schema import Scenario, ScenarioError
from gazedrake.scenario.validation import CheckGivenDecisionTime, ValidateScenario, cut_text, one_line, short_repr


def LoadScenario(*, filename=None, data=None, check_files=True) -> Scenario:
    """Loads a scenario from a YAML file and/or strings (``data``: one text
    or a list of them, each applied on top of the file and of the texts
    before it, so a later text wins per field), validates it, and raises
    ``ScenarioError`` with a one-line message that names the field on any
    problem."""
    sources = [(str(filename), _read_scenario_file(filename))] \
        if filename else []
    sources += _override_sources(data)
    scenario = Scenario()
    for label, text in sources:
        scenario = _load_text(text, label, scenario)
    ValidateScenario(scenario, check_files=check_files)
    CheckGivenDecisionTime(scenario)
    return scenario


def _override_sources(data) -> list[tuple[str, str]]:
    """(label, text) of each override text in order: "override" for a single
    one, "override N" (from 1) for one of several. Every text is checked,
    an empty one too (``_check_shape`` refuses it)."""
    texts = [] if data is None else [data] if isinstance(data, str) else list(data)
    for text in texts:
        if len(text) > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"override is larger than "
                                f"{MAX_SCENARIO_BYTES >> 20} MB")
    if len(texts) == 1:
        return [("override", texts[0])]
    return [(f"override {number}", text) for number, text in enumerate(texts, 1)]


def _load_text(text: str, label: str, defaults: Scenario) -> Scenario:
    """``text`` loaded on top of ``defaults`` by ``yaml_load_typed`` once
    ``_check_shape`` has passed it; what Drake refuses is explained in one
    line naming the field (``_explain``)."""
    _check_shape(text, label)
    try:
        return yaml_load_typed(schema=Scenario, defaults=defaults, data=text)
    except Exception as error:   # Drake's refusals have assorted types
        raise ScenarioError(f"{label}: {_explain(text, error)}") from error


def _explain(text: str, error: Exception) -> str:
    """Why Drake refused the data of ``text``, naming the field: the schema
    walker's finding (``_check_fields``), else Drake's message."""
    try:
        _check_fields(yaml_load_data(text), Scenario, "")
    except ScenarioError as finding:
        return str(finding)
    return one_line(error)


MAX_SCENARIO_BYTES = 1 << 20
"""A scenario file or ``--set`` text of at most 1 MB: the full scenario
written out is about 3 kB."""


def _read_scenario_file(filename) -> str:
    """The text of a scenario file; one-line errors for a folder, a FIFO or
    device (which would block or never end), a file too large, unreadable
    or not UTF-8 text."""
    path = Path(filename)
    if path.is_dir():
        raise ScenarioError(f"scenario {path} is a directory, not a file")
    if path.exists() and not path.is_file():
        raise ScenarioError(f"scenario {path} is not a regular file (a FIFO "
                            "or a device)")
    try:
        if path.stat().st_size > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"scenario {path} is larger than "
                                f"{MAX_SCENARIO_BYTES >> 20} MB")
        raw = path.read_bytes()
    except FileNotFoundError as error:
        raise ScenarioError(f"no scenario file {path}") from error
    except OSError as error:
        raise ScenarioError(f"cannot read scenario {path}: "
                            f"{error.strerror}") from error
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"scenario {path} is not a UTF-8 text (YAML) "
                            "file") from error
    if "\x00" in text:
        raise ScenarioError(f"scenario {path} is not a text (YAML) file")
    return text


MAX_YAML_DEPTH = 16
"""Deepest nesting of a scenario text: the deepest field of the schema
(``camera.X_PB.rotation.deg``) is five levels down. Deeper texts are
refused before they are built (PyYAML builds them by recursion)."""

MAX_YAML_VALUES = 10_000
"""Most values a scenario text may stand for, an alias counted at each of
its uses: every field written out is about 100 values. Aliases that expand
to more (an alias bomb) are refused before anything is built."""

YAML_TAG_PREFIX = "tag:yaml.org,2002:"
"""How PyYAML spells YAML's own tags (``!!str`` is ``tag:yaml.org,2002:str``)."""

_PLAIN_TAG = re.compile(r"^!\w+$|^tag:yaml\.org,2002:(str|int|float|bool|"
                        r"null|map|seq)$")
"""The tags a scenario may carry: Drake's variant tags (``!FovDegrees``)
and YAML's plain types (``!!str``); not ``!!python/...`` or ``!!merge``."""


_FIELD_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
"""How every field of the schema (and of Drake's structs in it) is
spelled."""


@dc.dataclass
class _OpenNode:
    """A collection being read by ``_YamlShape``."""

    anchor: str | None
    is_mapping: bool
    values: int = 1
    """Values it stands for so far (itself, its items, aliases expanded)."""
    key: str | None = None
    """A mapping's key whose value is being read (None between values)."""
    keys: set = dc.field(default_factory=set)
    """A mapping's keys so far (a key given twice is refused)."""


class _YamlShape:
    """Reads a scenario text's YAML events, which builds nothing, and
    refuses in one line naming the field and line what the YAML loader
    would turn into a foreign, ambiguous or unbounded value: a tag other
    than ``_PLAIN_TAG``, a merge key, a key given twice (Drake's loader
    would keep the last), more than one document, nesting deeper than
    ``MAX_YAML_DEPTH``, a recursive alias, and more than
    ``MAX_YAML_VALUES`` values once aliases are expanded."""

    def __init__(self):
        self.anchor_values, self.open_nodes = {}, []
        self.root, self.documents = None, 0

    def check(self, text: str):
        """Reads ``text``; returns the event class of its root node
        (``yaml.MappingStartEvent`` for a mapping), None for no document."""
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            line = event.start_mark.line + 1
            if isinstance(event, yaml.DocumentStartEvent):
                self.documents += 1
                if self.documents > 1:
                    self._fail(line, "a second YAML document: a scenario "
                               "is one")
            elif self.root is None and isinstance(event, yaml.NodeEvent):
                self.root = type(event)
            self._read(event, line)
        return self.root

    def _where(self, line) -> str:
        keys = [node.key for node in self.open_nodes if node.key is not None]
        return f"{'.'.join(keys) or 'scenario'} (line {line})"

    def _fail(self, line, problem):
        raise ScenarioError(f"{self._where(line)}: {problem}")

    def _read(self, event, line):
        tag = getattr(event, "tag", None)
        if tag is not None and not _PLAIN_TAG.match(tag):
            self._fail(line, f"tag {cut_text(tag.replace(YAML_TAG_PREFIX, '!!'))}"
                       " is not allowed: a scenario holds plain values and "
                       "Drake's tags such as !FovDegrees")
        parent = self.open_nodes[-1] if self.open_nodes else None
        if (parent is not None and parent.is_mapping and parent.key is None
                and not isinstance(event, yaml.CollectionEndEvent)):
            self._read_key(event, parent, line)
            return
        if isinstance(event, yaml.CollectionStartEvent):
            self.open_nodes.append(_OpenNode(
                event.anchor, isinstance(event, yaml.MappingStartEvent)))
            if len(self.open_nodes) > MAX_YAML_DEPTH:
                self._fail(line, f"nested deeper than {MAX_YAML_DEPTH} "
                           "levels")
        elif isinstance(event, yaml.CollectionEndEvent):
            node = self.open_nodes.pop()
            self._add_value(node.anchor, node.values, line)
        elif isinstance(event, yaml.AliasEvent):
            values = self.anchor_values.get(event.anchor)
            if values is None:
                self._fail(line, f"alias *{cut_text(event.anchor)} refers to no "
                           "anchor before it (or to its own value)")
            self._add_value(None, values, line)
        elif isinstance(event, yaml.ScalarEvent):
            self._add_value(event.anchor, 1, line)

    def _read_key(self, event, mapping, line):
        if not isinstance(event, yaml.ScalarEvent):
            self._fail(line, "a key must be a plain name")
        if event.value == "<<" and event.implicit[0]:
            self._fail(line, "merge key << is not supported: write the "
                       "fields out")
        if not _FIELD_NAME.match(event.value):
            self._fail(line, f"key {short_repr(event.value)} is not a field "
                       "name (a letter, then letters, digits or "
                       "underscores); Drake's loader would ignore one "
                       "that starts with _")
        if event.value in mapping.keys:
            self._fail(line, f"duplicate key {short_repr(event.value)}")
        mapping.keys.add(event.value)
        mapping.key = cut_text(event.value, 40)

    def _add_value(self, anchor, values, line):
        """A finished value: remembered under its anchor, counted in its
        parent, whose key it closes."""
        if anchor is not None:
            self.anchor_values[anchor] = values
        if self.open_nodes:
            parent = self.open_nodes[-1]
            parent.values += values
            if parent.values > MAX_YAML_VALUES:
                self._fail(line, f"expands to more than {MAX_YAML_VALUES:,} "
                           "values (aliases counted at each use)")
            parent.key = None


def _check_shape(text: str, label: str):
    """Refuses in one line, before anything is built, a text that is not
    YAML, is empty or no mapping, or holds what ``_YamlShape`` refuses."""
    try:
        root = _YamlShape().check(text)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f" (line {mark.line + 1})" if mark else ""
        raise ScenarioError(f"{label}: not valid YAML{where}: "
                            f"{cut_text(str(error.problem), 200)}") from error
    except yaml.YAMLError as error:
        raise ScenarioError(f"{label}: not valid YAML: "
                            f"{one_line(error)}") from error
    except ScenarioError as error:
        raise ScenarioError(f"{label}: {error}") from error
    if root is None:
        raise ScenarioError(f"{label} is empty: a scenario names at least "
                            "one field (an empty mapping {} takes every "
                            "default)")
    if root is not yaml.MappingStartEvent:
        kind = "list" if root is yaml.SequenceStartEvent else "single value"
        raise ScenarioError(f"{label} must be a mapping of fields, got a "
                            f"{kind}")


def _fits(value, kind) -> bool:
    """Whether Drake's loader takes the raw ``value`` as a ``kind`` (bool,
    int, float or str): ints as floats, whole floats as ints, numbers
    written as text (YAML 1.2's ``1e-3``) parsed, "true" and "false" as
    bools; nothing else converted."""
    if isinstance(value, bool) or kind is bool:
        return type(value) is kind or (kind is bool
                                       and value in ("true", "false"))
    if isinstance(value, str) and kind in (int, float):
        try:
            kind(value)
            return True
        except ValueError:
            return False
    if kind is float:
        return isinstance(value, (int, float))
    if kind is int:
        return isinstance(value, int) or (isinstance(value, float)
                                          and value.is_integer())
    return isinstance(value, kind)


def _schema_fields(schema) -> dict | None:
    """Field name -> type of a dataclass or a pybind11 serializable class
    (``CameraConfig``), None for anything else."""
    if dc.is_dataclass(schema):
        return {f.name: f.type for f in dc.fields(schema)}
    if hasattr(schema, "__fields__"):
        return {f.name: f.type for f in schema.__fields__}
    return None


def _unwrap(kind, value):
    """The type a raw value must match: an Optional's inner type, or the
    member of a variant named by the value's tag."""
    members = typing.get_args(kind) if typing.get_origin(kind) in (
        typing.Union, types.UnionType) else ()
    if not members:
        return kind
    if isinstance(value, dict) and "_tag" in value:
        for member in members:
            if value["_tag"].lstrip("!") == getattr(member, "__name__", ""):
                return member
    options = [m for m in members if m is not type(None)]
    return options[0] if len(options) == 1 else None


def _check_kind(name, field_type, value):
    """Names a value of the wrong kind for a section or a variant field:
    null for a section, a tag on a field of one kind, an untagged or
    unknown tag for a variant (``camera.focal``)."""
    members = typing.get_args(field_type) if typing.get_origin(field_type) in (
        typing.Union, types.UnionType) else ()
    tag = value.get("_tag") if isinstance(value, dict) else None
    if value is None and _schema_fields(field_type) is not None:
        raise ScenarioError(f"{name} must be a mapping of its fields, got None")
    if not members:
        if tag is not None:
            raise ScenarioError(f"{name}: tag {cut_text(tag)} names a kind of "
                                f"value, and {name} has only one kind (tags "
                                "are for fields such as camera.focal)")
        return
    names = [m.__name__ for m in members if m is not type(None)]
    if len(names) < 2 or (value is None and type(None) in members):
        return
    if tag is None:
        raise ScenarioError(f"{name} must be a mapping with its tag, one of "
                            f"!{', !'.join(names)}, got {short_repr(value)}")
    if _unwrap(field_type, value) is None:
        raise ScenarioError(f"{name}: tag {cut_text(tag)} is none of "
                            f"!{', !'.join(names)}")


def _check_fields(raw, schema, path):
    """Names the first unknown key or wrongly typed value of ``raw`` (as
    Drake's ``yaml_load_data`` reads it) against the ``schema`` class,
    nested ones included: Drake's own message omits the path."""
    fields = _schema_fields(schema)
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path.rstrip('.') or 'scenario'} must be a "
                            f"mapping, got {short_repr(raw)}")
    for key, value in raw.items():
        name = f"{path}{key}"
        if key == "_tag":
            continue
        if key not in fields:
            raise ScenarioError(f"unknown field {cut_text(str(name), 80)}")
        _check_kind(name, fields[key], value)
        kind = _unwrap(fields[key], value)
        if value is None or kind is None:
            continue
        if _schema_fields(kind) is not None and kind is not Transform:
            _check_fields(value, kind, name + ".")
        elif kind in (bool, int, float, str) and not _fits(value, kind):
            raise ScenarioError(f"{name} must be {kind.__name__}, got "
                                f"{short_repr(value)}")
        elif kind == list[float] and not (
                isinstance(value, list)
                and all(_fits(v, float) for v in value)):
            raise ScenarioError(f"{name} must be a list of numbers, got "
                                f"{short_repr(value)}")


def ScenarioToYaml(scenario: Scenario) -> str:
    """The scenario as YAML, every field written out (for logs and data
    files that must record what made them)."""
    return yaml_dump_typed(scenario)
