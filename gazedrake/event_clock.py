"""The event clock: time jumps from real event to real event.

Nothing in a trial moves continuously in a way that needs integrating: the
joints follow closed-form min-jerk paths, so a system's state changes only
at events. The systems that have events (world, arms, gaze controller,
detector, visual memory, arbiter) each declare one *forced* unrestricted
update and a ``next_update_time`` output port, and the ``EventClock`` here
drives them:

1. At the current instant it runs *rounds*. In a round every system that is
   run computes its update from the same pre-round Context (as Drake's own
   simultaneous unrestricted updates do), then the changed states are
   written back. The first round at an instant runs every event system; a
   later round runs the systems that changed in the round before and those
   whose inputs they feed (found once from the diagram's connections,
   through the stateless systems in between). Rounds repeat until one
   changes nothing: a handshake (an arm closes its magnet, the World grasps,
   the arm sees the World's answer) completes at one instant, in order, and
   no system acts on an input that is about to change.
2. It then advances the Simulator to the earliest ``next_update_time``
   later than now (an option's end, the gaze settling, a decision released,
   a spawn, a diffusion due) and repeats.

Why this and not Drake's periodic events: a 10 ms periodic update of seven
systems is 210,000 callbacks per 300 s trial that mostly change nothing, and
event times were rounded to the grid. pydrake cannot override
``DoCalcNextUpdateTime``, but ``CalcForcedUnrestrictedUpdate`` is bound.
Why rounds to a fixed point rather than each system declaring when an input
needs its attention: the update bodies already return without change when
nothing is due, so the rule of *when* to act stays in one place, the update
itself. What a system must publish is only what time alone makes due: a
condition ``time >= t`` in an update needs ``t`` on its
``next_update_time`` port (a value at or before now is ignored).

The Simulator still owns time, so periodic publishers (the Meshcat replay)
record as before. Updates must keep their abstract state in replaced,
never-changed values (``gazedrake.immutable``): a round detects "changed"
by identity.

The clock calls each update itself, on a ``_RecordedState`` that keeps
only what the update sets, rather than through Drake's
``CalcForcedUnrestrictedUpdate``, which first copies the whole state into
the output (a ``copy.deepcopy`` per abstract entry, each an identity for
immutable values) and leaves every entry to be compared afterwards: of the
~25 updates per instant of a trial most set nothing. The result is the same
(an entry an update does not set keeps the Context's value); the update is
still declared to Drake, so a Simulator without the clock runs it too.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram

NEXT_UPDATE_TIME = "next_update_time"
"""The name of the output port by which a system says when it next needs
an update."""

_EVENT_UPDATE = "_event_clock_update"
"""The attribute by which ``DeclareEventUpdate`` hands a system's update
callback to the clock."""

MAX_ROUNDS_PER_INSTANT = 1000
"""More rounds than this at one instant means two systems keep changing
each other: a defect, reported rather than looped on."""


def DeclareEventUpdate(system, *, update, next_update_time,
                       prerequisites):
    """Makes ``system`` one the ``EventClock`` drives: ``update`` becomes its
    forced unrestricted update, and ``next_update_time(context, output)``
    computes its ``NEXT_UPDATE_TIME`` port from ``prerequisites``."""
    system.DeclareVectorOutputPort(NEXT_UPDATE_TIME, 1, next_update_time,
                                   prerequisites_of_calc=prerequisites)
    system.DeclareForcedUnrestrictedUpdateEvent(update)
    setattr(system, _EVENT_UPDATE, update)


def NeverDue(context, output):
    """A ``next_update_time`` for a system that time alone never makes
    due (it acts only on changed inputs)."""
    output.SetAtIndex(0, np.inf)


class _AbstractEntry:
    """One abstract entry of a ``_RecordedState``, as Drake's
    ``AbstractValue``: ``set_value`` records, ``get_value`` reads what was
    set, else the Context's value."""

    __slots__ = ("_state", "_index")

    def __init__(self, state, index):
        self._state, self._index = state, index

    def set_value(self, value):
        self._state.abstract[self._index] = value

    def get_value(self):
        if self._index in self._state.abstract:
            return self._state.abstract[self._index]
        return self._state.context.get_abstract_state(self._index).get_value()


class _RecordedState:
    """What an update writes its new state into, in place of a Drake
    ``State`` initialised from the Context: the abstract entries it sets
    (index -> value) and the discrete groups it asks for (index -> a
    ``BasicVector`` copy of the Context's, to be changed in place)."""

    def __init__(self, context):
        self.context = context
        self.abstract = {}
        self.discrete = {}

    def get_abstract_state(self, index):
        return _AbstractEntry(self, index)

    get_mutable_abstract_state = get_abstract_state

    def get_mutable_discrete_state(self, index):
        if index not in self.discrete:
            self.discrete[index] = BasicVector(
                self.context.get_discrete_state(index).value())
        return self.discrete[index]


class _EventSystem:
    """One system with events: its context, its update callback, and its
    ``next_update_time`` port."""

    def __init__(self, system, root_context):
        self.system = system
        self.context = system.GetMyMutableContextFromRoot(root_context)
        self.update = getattr(system, _EVENT_UPDATE, None)
        if self.update is None:
            raise TypeError(f"event clock: {system.get_name()} publishes "
                            f"{NEXT_UPDATE_TIME!r} but its update was not "
                            "declared by DeclareEventUpdate")
        self.next_time_port = system.GetOutputPort(NEXT_UPDATE_TIME)

    def name(self) -> str:
        return self.system.get_name()

    def next_update_time(self) -> float:
        return float(self.next_time_port.Eval(self.context)[0])

    def compute(self) -> list:
        """Computes the update from the current Context; returns the
        changed state entries, ``[(kind, index, value)]``: the abstract
        values set that are not the Context's, the discrete groups whose
        values differ."""
        context = self.context
        state = _RecordedState(context)
        self.update(context, state)
        changes = []
        for i, new in sorted(state.abstract.items()):
            if new is not context.get_abstract_state(i).get_value():
                changes.append(("abstract", i, new))
        for i, vector in sorted(state.discrete.items()):
            new = vector.value()
            if not np.array_equal(new, context.get_discrete_state(i).value()):
                changes.append(("discrete", i, new.copy()))
        return changes

    def apply(self, changes):
        for kind, index, value in changes:
            if kind == "abstract":
                self.context.SetAbstractState(index, value)
            else:
                self.context.SetDiscreteState(index, value)


def _leaf_systems(root) -> list:
    """The leaf systems of ``root`` (a Diagram, however deeply nested, or
    one LeafSystem), depth first in each diagram's order: the order in
    which the systems were added when the diagrams nest as they were
    built (the station's, then the agent's, then the top level's)."""
    if not isinstance(root, Diagram):
        return [root]
    return [leaf for system in root.GetSystems()
            for leaf in _leaf_systems(system)]


def _event_systems(root) -> list:
    """The leaf systems of ``root`` that publish a ``next_update_time``, in
    the diagrams' order (``_leaf_systems``)."""
    return [s for s in _leaf_systems(root) if s.HasOutputPort(NEXT_UPDATE_TIME)]


def _writing_leaf(system, output_index):
    """The leaf system whose output port is ``system``'s output
    ``output_index``: itself, or the one a Diagram exported."""
    while isinstance(system, Diagram):
        system, output_index = system.get_output_port_locator(output_index)
    return system


def _reading_leaves(system, input_index) -> list:
    """The leaf systems that read ``system``'s input ``input_index``:
    itself, or those a Diagram exported it to."""
    if not isinstance(system, Diagram):
        return [system]
    return [leaf for inner, index in system.GetInputPortLocators(input_index)
            for leaf in _reading_leaves(inner, index)]


def _leaf_feeds(root) -> dict:
    """Leaf system -> the leaf systems whose inputs its outputs are
    connected to, through every level of nested diagrams."""
    feeds = {}
    diagrams = [root]
    while diagrams:
        diagram = diagrams.pop()
        for (reader, i), (writer, j) in diagram.connection_map().items():
            feeds.setdefault(_writing_leaf(writer, j), set()).update(
                _reading_leaves(reader, i))
        diagrams.extend(s for s in diagram.GetSystems()
                        if isinstance(s, Diagram))
    return feeds


def _readers(root, event_systems) -> dict:
    """Event system -> the event systems whose inputs its outputs reach,
    directly or through stateless systems (conservatively: a stateless
    system's every output depends on its every input)."""
    if not isinstance(root, Diagram):
        return {s: [] for s in event_systems}
    feeds = _leaf_feeds(root)
    is_event = set(event_systems)
    readers = {}
    for source in event_systems:
        found, frontier, seen = [], list(feeds.get(source, ())), set()
        while frontier:
            system = frontier.pop()
            if system in seen:
                continue
            seen.add(system)
            if system in is_event:
                found.append(system)
            else:
                frontier.extend(feeds.get(system, ()))
        readers[source] = [s for s in event_systems if s in found]
    return readers


class EventClock:
    """Advances a Simulator from event to event, running the forced updates
    of the systems that publish ``next_update_time``."""

    def __init__(self, simulator):
        self._simulator = simulator
        root = simulator.get_system()
        context = simulator.get_mutable_context()
        systems = _event_systems(root)
        self._systems = [_EventSystem(s, context) for s in systems]
        by_system = dict(zip(systems, self._systems))
        self._readers = {
            by_system[s]: [by_system[r] for r in readers]
            for s, readers in _readers(root, systems).items()}
        self.rounds = 0
        """Rounds run so far (a measure of the work done)."""

    def AdvanceTo(self, time: float):
        """Brings every system up to date at the current time (an input
        may have been fixed from outside), then steps from event to event
        up to and including ``time``."""
        context = self._simulator.get_context()
        while True:
            self._settle_instant()
            now = context.get_time()
            upcoming = [t for t in (s.next_update_time()
                                    for s in self._systems) if t > now]
            next_time = min(upcoming, default=np.inf)
            if next_time > time:
                self._simulator.AdvanceTo(time)
                return
            self._simulator.AdvanceTo(next_time)

    def _settle_instant(self):
        """Rounds at the current instant until one changes nothing."""
        to_run = list(self._systems)
        for _ in range(MAX_ROUNDS_PER_INSTANT):
            changed = self._round(to_run)
            if not changed:
                return
            wanted = set(changed)
            for system in changed:
                wanted.update(self._readers[system])
            to_run = [s for s in self._systems if s in wanted]
        names = sorted(s.name() for s in to_run)
        raise RuntimeError(
            f"event clock: {names} still change after "
            f"{MAX_ROUNDS_PER_INSTANT} rounds at t = "
            f"{self._simulator.get_context().get_time()}")

    def _round(self, systems) -> list:
        """One simultaneous update of ``systems``; returns those that
        changed."""
        self.rounds += 1
        updates = [(s, s.compute()) for s in systems]
        changed = []
        for system, changes in updates:
            if changes:
                system.apply(changes)
                changed.append(system)
        return changed
