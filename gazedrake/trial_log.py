"""The trial log: every event of a trial, in order, as plain JSON records.

Systems record spawns, fixations, decisions, option starts and ends and
placements as they happen; the log is written next to the replay. Two runs
of the same scenario and seed (with a non-measured decision time) give the
same log, which is how determinism is tested.
"""

import json
from pathlib import Path

import numpy as np


def _plain(value):
    """JSON-ready copy of numpy scalars and arrays, rounded to 1e-9 so
    that the text is stable."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (np.floating, float)):
        return round(float(value), 9)
    if isinstance(value, np.integer):
        return int(value)
    return value


class TrialLog:
    """An append-only list of events ``{"time", "event", ...}``."""

    def __init__(self):
        self.events: list[dict] = []

    def record(self, time: float, event: str, **fields):
        self.events.append({"time": round(float(time), 9), "event": event,
                            **_plain(fields)})

    def of_kind(self, event: str) -> list[dict]:
        return [e for e in self.events if e["event"] == event]

    def count(self, event: str, **match) -> int:
        return sum(all(e.get(k) == v for k, v in match.items())
                   for e in self.of_kind(event))

    def write(self, path: Path, summary: dict):
        Path(path).write_text(json.dumps(
            {"summary": _plain(summary), "events": self.events}, indent=1))
