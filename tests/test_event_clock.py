"""The event clock: exact event times, handshakes completed at one instant,
simultaneous rounds, and a loud failure for systems that never settle."""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.common.value import Value
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from gazedrake.event_clock import NEXT_UPDATE_TIME, DeclareEventUpdate, EventClock, NeverDue
from gazedrake.immutable import Immutable


@dc.dataclass(frozen=True)
class Count(Immutable):
    value: int = 0
    times: tuple = ()
    """The times of the updates that changed the count."""


class Pulser(LeafSystem):
    """Counts up at each of ``times``; its count is its output."""

    def __init__(self, times):
        super().__init__()
        self._times = tuple(times)
        self._index = self.DeclareAbstractState(Value(Count()))
        self.DeclareStateOutputPort("count", self._index)
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=self._CalcNextUpdateTime,
            prerequisites={self.abstract_state_ticket(self._index)})

    def count(self, context) -> Count:
        return context.get_abstract_state(self._index).get_value()

    def _CalcNextUpdateTime(self, context, output):
        done = self.count(context).value
        output.SetAtIndex(0, self._times[done] if done < len(self._times)
                          else np.inf)

    def _Update(self, context, state):
        count = self.count(context)
        if count.value < len(self._times) and \
                context.get_time() >= self._times[count.value]:
            state.get_mutable_abstract_state(self._index).set_value(Count(
                count.value + 1, count.times + (context.get_time(),)))


class Follower(LeafSystem):
    """Copies its input count (one step behind, as a handshake's reader);
    with ``offset`` it stays that far ahead, so that two followers fed by
    each other never settle."""

    def __init__(self, offset=0):
        super().__init__()
        self._offset = offset
        self._input = self.DeclareAbstractInputPort("count", Value(Count()))
        self._index = self.DeclareAbstractState(Value(Count()))
        self.DeclareStateOutputPort("count", self._index)
        DeclareEventUpdate(self, update=self._Update,
                           next_update_time=NeverDue,
                           prerequisites={self.nothing_ticket()})

    def count(self, context) -> Count:
        return context.get_abstract_state(self._index).get_value()

    def _Update(self, context, state):
        seen = self._input.Eval(context).value + self._offset
        mine = self.count(context)
        if seen != mine.value:
            state.get_mutable_abstract_state(self._index).set_value(Count(
                seen, mine.times + (context.get_time(),)))


def _chain(times, length):
    """A Pulser and ``length`` Followers, each reading the one before."""
    builder = DiagramBuilder()
    pulser = builder.AddNamedSystem("pulser", Pulser(times))
    systems, previous = [pulser], pulser
    for i in range(length):
        follower = builder.AddNamedSystem(f"follower{i}", Follower())
        builder.Connect(previous.GetOutputPort("count"),
                        follower.GetInputPort("count"))
        systems.append(follower)
        previous = follower
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    return systems, simulator


def _state(system, simulator):
    return system.count(system.GetMyContextFromRoot(simulator.get_context()))


def test_updates_happen_at_the_exact_event_times():
    times = [0.1234567, 1.0 / 3.0, 2.5]
    (pulser,), simulator = _chain(times, 0)
    clock = EventClock(simulator)
    clock.AdvanceTo(10.0)
    assert _state(pulser, simulator).times == tuple(times)
    assert simulator.get_context().get_time() == 10.0


def test_a_chain_of_readers_completes_at_the_same_instant():
    systems, simulator = _chain([0.5, 1.5], 3)
    clock = EventClock(simulator)
    clock.AdvanceTo(1.0)
    for system in systems:
        assert _state(system, simulator).value == 1
        assert _state(system, simulator).times == (0.5,)
    clock.AdvanceTo(2.0)
    assert _state(systems[-1], simulator).times == (0.5, 1.5)


def test_readers_see_the_state_before_the_round():
    """A reader runs in the same round as its writer but acts only in the
    next one: all updates of a round see the pre-round Context."""
    systems, simulator = _chain([0.5], 2)
    clock = EventClock(simulator)
    clock.AdvanceTo(1.0)
    # One quiet round at t = 0; at t = 0.5 pulser, follower0 and follower1
    # change in three successive rounds, then one round changes nothing.
    assert clock.rounds == 1 + 3 + 1


def _nested_chain(times):
    """The pulser in one Diagram exporting its count, two followers in
    another with the count as an exported input (the station and the agent
    as ``diagram.MakeGazeStation`` nests them), connected at the top."""
    inner = DiagramBuilder()
    pulser = inner.AddNamedSystem("pulser", Pulser(times))
    inner.ExportOutput(pulser.GetOutputPort("count"), "count")
    source = inner.Build()
    inner = DiagramBuilder()
    followers = [inner.AddNamedSystem(f"follower{i}", Follower()) for i in range(2)]
    inner.ExportInput(followers[0].GetInputPort("count"), "count")
    inner.Connect(followers[0].GetOutputPort("count"), followers[1].GetInputPort("count"))
    readers = inner.Build()
    builder = DiagramBuilder()
    builder.AddSystem(source)
    builder.AddSystem(readers)
    builder.Connect(source.GetOutputPort("count"), readers.GetInputPort("count"))
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    return [pulser, *followers], simulator


def test_nested_diagrams_are_driven_as_one():
    """The clock finds the event systems inside nested diagrams, in the
    order they were added, and follows connections through exported ports:
    the handshake across the two diagrams completes at the instant."""
    systems, simulator = _nested_chain([0.5])
    clock = EventClock(simulator)
    assert [s.system.get_name() for s in clock._systems] == ["pulser", "follower0", "follower1"]
    clock.AdvanceTo(1.0)
    assert [_state(s, simulator).times for s in systems] == [(0.5,)] * 3
    assert clock.rounds == 1 + 3 + 1  # as the flat chain of test_readers_see_the_state_before_the_round


def test_an_input_fixed_from_outside_is_seen_at_the_next_advance():
    follower = Follower()
    context = follower.CreateDefaultContext()
    follower.GetInputPort("count").FixValue(context, Count(3))
    clock = EventClock(Simulator(follower, context))
    clock.AdvanceTo(0.2)
    assert follower.count(context).value == 3
    assert follower.count(context).times == (0.0,)


def test_systems_that_never_settle_are_reported():
    builder = DiagramBuilder()
    a = builder.AddNamedSystem("a", Follower(offset=1))
    b = builder.AddNamedSystem("b", Follower(offset=1))
    builder.Connect(a.GetOutputPort("count"), b.GetInputPort("count"))
    builder.Connect(b.GetOutputPort("count"), a.GetInputPort("count"))
    simulator = Simulator(builder.Build())
    with pytest.raises(RuntimeError, match=r"\['a', 'b'\] still change"):
        EventClock(simulator).AdvanceTo(1.0)


class Toggler(LeafSystem):
    """Flips a discrete flag once at ``time``, reads back through the state
    it writes (as a wrapper of an update may) and keeps a second abstract
    entry it never sets."""

    def __init__(self, time):
        super().__init__()
        self._time = time
        self._flag = self.DeclareDiscreteState(2)
        self._index = self.DeclareAbstractState(Value(Count()))
        self._untouched = self.DeclareAbstractState(Value(Count(7)))
        self.seen = []
        DeclareEventUpdate(
            self, update=self._Update,
            next_update_time=lambda context, output: output.SetAtIndex(
                0, self._time),
            prerequisites={self.nothing_ticket()})

    def _Update(self, context, state):
        self.seen.append(
            state.get_abstract_state(self._untouched).get_value().value)
        if context.get_time() >= self._time:
            state.get_mutable_discrete_state(self._flag).SetAtIndex(1, 1.0)
            count = context.get_abstract_state(self._index).get_value()
            if count.value == 0:
                state.get_mutable_abstract_state(self._index).set_value(
                    Count(1, (context.get_time(),)))


def test_an_update_changes_only_what_it_sets():
    toggler = Toggler(0.25)
    context = toggler.CreateDefaultContext()
    clock = EventClock(Simulator(toggler, context))
    clock.AdvanceTo(1.0)
    assert list(context.get_discrete_state(0).value()) == [0.0, 1.0]
    assert context.get_abstract_state(0).get_value().times == (0.25,)
    assert context.get_abstract_state(1).get_value().value == 7
    assert set(toggler.seen) == {7}
    # t = 0: one quiet round; t = 0.25: the flag and count change, then the
    # flag is set again to what it is and the count left alone: no change.
    assert clock.rounds == 1 + 2


class Undeclared(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort(NEXT_UPDATE_TIME, 1, NeverDue)
        self.DeclareForcedUnrestrictedUpdateEvent(lambda context, state: None)


def test_a_system_not_declared_by_declare_event_update_is_refused():
    with pytest.raises(TypeError, match="DeclareEventUpdate"):
        EventClock(Simulator(Undeclared()))
