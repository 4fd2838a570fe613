"""Log records as state: what a system logs, kept in its own Context.

Every system that logs events (the World, the arms, the GazeController, the
detector, the visual memory, the arbiter) keeps the records its latest
update made in one abstract state entry, a ``LogRecords``, and exposes it on
a state output port named ``LOG_RECORDS``. The ``EventLogSink``
(``gazedrake.trial_log``) reads those ports and appends each new batch to
the log of its own Context, so nothing outside the Context is written by an
update and two contexts of one diagram log apart.

A record is formatted into its JSON line when it is made, so that the batch
holds only immutable text and the log's bytes do not depend on when the
sink writes it.
"""

from __future__ import annotations

import dataclasses as dc
import json
from typing import NamedTuple

import numpy as np
from pydrake.common.value import Value

from gazedrake.immutable import Immutable

LOG_RECORDS = "log_records"
"""The name of the state output port that carries a system's
``LogRecords``."""


def plain(value):
    """JSON-ready copy of numpy scalars and arrays, rounded to 1e-9 so
    that the text is stable."""
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (np.floating, float)):
        return round(float(value), 9)
    if isinstance(value, np.integer):
        return int(value)
    return value


class LogRecord(NamedTuple):
    """One event: its kind and its JSON line ``{"time", "event", ...}``."""

    event: str
    line: str


def make_record(time: float, event: str, **fields) -> LogRecord:
    line = json.dumps({"time": round(float(time), 9), "event": event,
                       **plain(fields)}, separators=(",", ":"))
    return LogRecord(event, line)


@dc.dataclass(frozen=True)
class LogRecords(Immutable):
    """The records of a system's latest update that made any, in the order
    it made them. ``serial`` counts such updates, so a reader tells a new
    batch from one it has already seen (the default, serial 0, is empty)."""

    serial: int = 0
    records: tuple[LogRecord, ...] = ()


class UpdateRecords:
    """Collects the records of one update; ``publish`` puts them, if any,
    into the system's ``LogRecords`` state as the next batch."""

    def __init__(self):
        self._records: list[LogRecord] = []

    def record(self, time: float, event: str, **fields):
        self._records.append(make_record(time, event, **fields))

    def publish(self, context, state, index: int):
        """Replaces abstract state ``index`` (a ``LogRecords``) of
        ``state`` with this update's records; leaves it untouched (the same
        object, so the event clock sees no change) when there are none."""
        if not self._records:
            return
        last = context.get_abstract_state(index).get_value()
        state.get_mutable_abstract_state(index).set_value(
            LogRecords(last.serial + 1, tuple(self._records)))


def DeclareLogRecords(system) -> int:
    """Declares ``system``'s log-records state and its ``LOG_RECORDS``
    state output port, which the ``EventLogSink`` reads; returns the state
    index to ``publish`` into."""
    index = system.DeclareAbstractState(Value(LogRecords()))
    system.DeclareStateOutputPort(LOG_RECORDS, index)
    return index


def ExportLogRecords(builder, prefix: str):
    """Exports the ``LOG_RECORDS`` port of every system of ``builder`` (a
    ``DiagramBuilder``) that logs, as ``<prefix>.<system name>``, in the
    order the systems were added: the event clock's order, which the
    trial log keeps (``trial_log.EventLogSink``)."""
    for system in builder.GetSystems():
        if system.HasOutputPort(LOG_RECORDS):
            builder.ExportOutput(system.GetOutputPort(LOG_RECORDS),
                                 f"{prefix}.{system.get_name()}")
