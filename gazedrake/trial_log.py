"""The trial log: every event of a trial, in order, as plain JSON records.

Systems record spawns, fixations, decisions, option starts and ends and
placements as they happen, into their own state (``gazedrake.log_records``);
the ``EventLogSink`` here appends each new batch to the ``TrialLog`` of its
Context. Events go straight to a temporary file, one JSON object a line, so
that memory stays flat however long the trial (in memory the log grew by
about 59 MB per simulated hour); ``write`` copies them into the output
folder between a header line (the scenario and the id legend) and a summary
line. Two runs of the same scenario and seed (with a non-measured decision
time) give the same log, which is how determinism is tested.

Ids: every event names perceivable things by their *entity* id (0 the
right container, 1 the left container, 2 + k the k-th slot of the object
pool), the id the detector, the memory, the decisions and the options use.
"""

import collections
import json
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from gazedrake.event_clock import DeclareEventUpdate, NeverDue
from gazedrake.immutable import Immutable
from gazedrake.log_records import LogRecord, LogRecords, plain
from gazedrake.output_files import whole_file

ID_LEGEND = ("entity ids: 0 right container, 1 left container, 2 + k the "
             "object in pool slot k (fields entity, target, seen, "
             "estimates)")


class TrialLog:
    """An append-only sequence of events ``{"time", "event", ...}``, kept
    on disk; counts per kind are kept in memory. One per Context, held in
    the ``EventLogSink``'s state."""

    def __init__(self):
        self._file = tempfile.TemporaryFile("w+", encoding="utf-8")
        self.counts: collections.Counter = collections.Counter()
        """Events recorded so far, per kind."""

    def append(self, records: Iterable[LogRecord]):
        for record in records:
            self._file.write(record.line + "\n")
            self.counts[record.event] += 1

    def __iter__(self) -> Iterator[dict]:
        """The events so far, read back from disk one at a time."""
        self._file.flush()
        self._file.seek(0)
        for line in self._file:
            yield json.loads(line)
        self._file.seek(0, 2)

    @property
    def events(self) -> list[dict]:
        """Every event as a list (loads the whole log: for tests and short
        trials)."""
        return list(self)

    def of_kind(self, event: str) -> list[dict]:
        return [e for e in self if e["event"] == event]

    def count(self, event: str, **match) -> int:
        if not match:
            return self.counts[event]
        return sum(all(e.get(k) == v for k, v in match.items())
                   for e in self if e["event"] == event)

    def values(self, event: str, field: str) -> list:
        """``field`` of every event of kind ``event``, streamed."""
        return [e[field] for e in self if e["event"] == event]

    def write(self, path: Path, *, summary: dict, scenario: str = ""):
        """Writes the log as JSON lines: a header (the scenario and the id
        legend), the events, and the summary; whole or not at all
        (``output_files.whole_file``: a full disk leaves no partial log)."""
        self._file.flush()
        self._file.seek(0)
        try:
            with whole_file(path, "w", encoding="utf-8") as out:
                out.write(json.dumps({"event": "header", "ids": ID_LEGEND,
                                      "scenario": scenario}) + "\n")
                shutil.copyfileobj(self._file, out)
                out.write(json.dumps({"event": "summary", **plain(summary)})
                          + "\n")
        finally:
            self._file.seek(0, 2)

    def close(self):
        """Deletes the log's file now rather than when it is collected (a
        process that runs trial after trial, the Gymnasium environment,
        closes each one it drops)."""
        self._file.close()



class _LogWriter(Immutable):
    """A Context's log and, per input of the sink, the serial of the last
    batch written. An open file, so a copy of the state (Drake copies it
    before every update) shares it rather than cloning it (``Immutable``);
    a cloned Context shares it too until ``Simulator.Initialize`` opens its
    own. Written in place by the sink's update (appending is the sink's
    effect, like a publish), so the sink's state never changes identity and
    the event clock runs no extra round for it."""

    def __init__(self, serials: Sequence[int]):
        self.log = TrialLog()
        self.written = list(serials)


class EventLogSink(LeafSystem):
    """The trial log of each Context, fed by the producers' ``log_records``
    ports (cf. Drake's ``VectorLogSink`` and its ``GetLog(context)``).

    .. pydrake_system::

        name: EventLogSink
        input_ports:
        - <producer 0>
        - ...
        output_ports:
        - next_update_time

    One input per producer, named after it, each a ``LogRecords``.
    ``Simulator.Initialize`` opens a new ``TrialLog`` for the Context (an
    initialization event). The sink is an event system of
    ``gazedrake.event_clock`` that reads every producer, so the clock updates
    it in the round after any producer changed; the update appends every
    batch it has not yet written. Order: by round; within a round by input
    (the producers in the diagram's order, which is the order in which the
    clock runs them); within a batch in the order the update made it. That
    is the order in which the updates made the records. ``next_update_time``
    is always infinity: the sink acts only on new records.
    """

    def __init__(self, *, producers: Sequence[str]):
        super().__init__()
        self._inputs = [self.DeclareAbstractInputPort(name, Value(LogRecords()))
                        for name in producers]
        self._writer_index = self.DeclareAbstractState(Value[object](None))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Open)
        DeclareEventUpdate(self, update=self._Update,
                           next_update_time=NeverDue,
                           prerequisites={self.nothing_ticket()})

    def GetLog(self, context) -> TrialLog:
        """The log of ``context`` (this system's own Context), opened by
        ``Simulator.Initialize``."""
        writer = context.get_abstract_state(self._writer_index).get_value()
        if writer is None:
            raise RuntimeError(f"{self.get_name()}: the Context has no log "
                               "yet (Simulator.Initialize opens it)")
        return writer.log

    def _Open(self, context, state):
        serials = [port.Eval(context).serial for port in self._inputs]
        state.get_mutable_abstract_state(self._writer_index).set_value(
            _LogWriter(serials))

    def _Update(self, context, state):
        writer = context.get_abstract_state(self._writer_index).get_value()
        for i, port in enumerate(self._inputs):
            batch = port.Eval(context)
            if batch.serial == writer.written[i]:
                continue
            if batch.serial != writer.written[i] + 1:
                raise RuntimeError(
                    f"{self.get_name()}: {port.get_name()} made "
                    f"{batch.serial - writer.written[i] - 1} batches of "
                    "records that were never written (the sink must be "
                    "updated after every update of its producers)")
            writer.log.append(batch.records)
            writer.written[i] = batch.serial
