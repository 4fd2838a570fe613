"""The results CSV of a study: one row per finished trial, appended as
trials finish, safe against a row torn by a crash.

Every row ends with a ``row_check`` column, the CRC-32 of the row's other
cells. A row whose cell count or check does not match (a write cut short
by a killed process or a full disk) is not a finished trial: it is left
out when the file is read, so its spec runs again, and the file is
rewritten without it before anything is appended, so that it stays
readable.

A file that is not a results CSV at all (another header, bytes that are not
text, a folder in its place) is ``UnreadableResults``; a study sets it aside
under a new name (``set_aside_unreadable``) and starts clean.
"""

import csv
import io
import os
import zlib
from pathlib import Path

from gazedrake.experiment.specs import SPEC_FIELDS
from gazedrake.output_files import append_whole, whole_file

RESULT_FIELDS = (
    "spec_id", "status", "error", "wall_time", "objects_placed",
    "objects_spawned", "objects_dropped", "spawns_skipped",
    "options_run_right", "options_run_left", "options_failed_right",
    "options_failed_left", "fixations", "grasps_failed", "decisions",
    "mean_decision_time", "decision_time_median", "decision_time_p95")
CHECK_FIELD = "row_check"
COLUMNS = SPEC_FIELDS + RESULT_FIELDS + (CHECK_FIELD,)
_INT_COLUMNS = {"seed", "objects_placed", "objects_spawned",
                "objects_dropped", "spawns_skipped", "options_run_right",
                "options_run_left", "options_failed_right",
                "options_failed_left", "fixations", "grasps_failed",
                "decisions"}
_FLOAT_COLUMNS = {"sensitivity", "duration", "wall_time",
                  "mean_decision_time", "decision_time_median",
                  "decision_time_p95"}
_TEXT_COLUMNS = {"error", "factor", "level"}


REQUIRED_COLUMNS = SPEC_FIELDS + ("spec_id", "status")
"""The columns every version of the results file has had: a header
without them is another file's."""


class UnreadableResults(ValueError):
    """A results path that holds no results CSV; the message says why."""


def _check(cells) -> str:
    return f"{zlib.crc32(chr(31).join(cells).encode()):08x}"


def _cells(row: dict) -> list[str]:
    """The CSV cells of ``row`` (None as empty), the check last."""
    cells = ["" if row.get(k) is None else str(row[k])
             for k in COLUMNS[:-1]]
    return cells + [_check(cells)]


def _line(cells) -> str:
    out = io.StringIO()
    csv.writer(out).writerow(cells)
    return out.getvalue()


def _text(path: Path) -> str:
    """The file's text; ``UnreadableResults`` when it is not a UTF-8 text
    file."""
    if path.is_dir():
        raise UnreadableResults("is a folder")
    try:
        with path.open(newline="", encoding="utf-8") as stream:
            text = stream.read()
    except UnicodeDecodeError:
        raise UnreadableResults("is not a text file") from None
    if "\x00" in text:
        raise UnreadableResults("is not a text file")
    return text


def _records(text: str) -> list[list[str]]:
    """The CSV records of ``text``; ``UnreadableResults`` when its header is
    not a results file's."""
    try:
        records = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as error:
        raise UnreadableResults(f"is not CSV ({error})") from None
    if records and not set(REQUIRED_COLUMNS) <= set(records[0]):
        raise UnreadableResults("has another file's header")
    return records


def _scan(path: Path) -> tuple[list[dict], bool]:
    """The intact rows of ``path`` (as text) and whether the file holds
    anything else (torn rows, an older header, no final newline). Raises
    ``UnreadableResults`` for a file that is no results CSV."""
    if not path.exists() or (path.is_file() and path.stat().st_size == 0):
        return [], False
    text = _text(path)
    records = _records(text)
    header, body = (records[0], records[1:]) if records else ([], [])
    checked = bool(header) and header[-1] == CHECK_FIELD
    rows, damaged = [], header != list(COLUMNS) or not text.endswith("\n")
    for cells in body:
        if len(cells) != len(header) or (
                checked and _check(cells[:-1]) != cells[-1]):
            damaged = True
            continue
        rows.append(dict(zip(header, cells)))
    return rows, damaged


def set_aside_unreadable(path) -> str | None:
    """Moves an unreadable results file (or folder) at ``path`` to the first
    free ``<name>.unreadable[-N]`` beside it and returns a one-line note
    saying so; None when the file is readable or absent."""
    path = Path(path)
    try:
        _scan(path)
        return None
    except UnreadableResults as error:
        reason = str(error)
    target, number = path.with_name(path.name + ".unreadable"), 1
    while target.exists():
        number += 1
        target = path.with_name(f"{path.name}.unreadable-{number}")
    os.replace(path, target)
    return (f"{path} {reason}: moved it to {target.name} and started a new "
            "results file")


def read_rows(path) -> list[dict]:
    """The intact rows of a results CSV, numbers as numbers (None: empty).
    Torn rows are left out (see the module docstring)."""
    return [_typed(row) for row in _scan(Path(path))[0]]


def _typed(row: dict) -> dict:
    out = {}
    for key, value in row.items():
        if key == CHECK_FIELD:
            continue
        if value == "" and key not in _TEXT_COLUMNS:
            out[key] = "[]" if key == "overrides" else None
        elif key in _INT_COLUMNS:
            out[key] = int(float(value))
        elif key in _FLOAT_COLUMNS:
            out[key] = float(value)
        else:
            out[key] = value
    return out


def _rewrite(path: Path, rows) -> None:
    """Replaces ``path`` by a file of ``rows`` in one step (a crash leaves
    the old file or the new one, never a mix)."""
    with whole_file(path, "w", newline="") as stream:
        stream.write(_line(COLUMNS))
        for row in rows:
            stream.write(_line(_cells(row)))


def drop_failed(path) -> None:
    """Removes the error rows (and any torn row) so those specs run
    again."""
    path = Path(path)
    _rewrite(path, [r for r in read_rows(path) if r["status"] == "ok"])


class ResultsFile:
    """Appends rows to a results CSV, one complete line per write, synced
    to disk; a write that fails (a full disk) leaves the file as it was
    and raises ``WriteFailed``. Opening it repairs a damaged file first
    (see the module docstring)."""

    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rows, damaged = _scan(self.path)
        if damaged or not self.path.exists() or \
                self.path.stat().st_size == 0:
            _rewrite(self.path, [_typed(r) for r in rows])
        self._stream = self.path.open("a", newline="")

    def write(self, row: dict) -> None:
        append_whole(self._stream, _line(_cells(row)))

    def close(self) -> None:
        self._stream.close()
