"""The results CSV of a study: one row per finished trial, appended as
trials finish, safe against a row torn by a crash.

Every row ends with a ``row_check`` column, the CRC-32 of the row's other
cells in the order of ``COLUMNS``. Cells are read by the header's names,
so a file whose columns were reordered (a spreadsheet's) reads whole. A
line whose cell count or check does not match, or that holds a NUL byte
(a write cut short by a killed process or a full disk, a cell changed by
hand) is not a finished trial: it is left out when the file is read, so
its spec runs again, and before anything is appended the file is copied
whole to ``results.csv.damaged`` (then ``-2``, ...) and rewritten without
those lines, with a one-line note saying so: nothing is deleted.

A file that is not a results CSV at all (another header, bytes that are not
text, a folder in its place) is ``UnreadableResults``; a study sets it aside
under a new name (``set_aside_unreadable``) and starts clean.
"""

import csv
import dataclasses as dc
import io
import os
import zlib
from pathlib import Path

from gazedrake.experiment.specs import SPEC_FIELDS
from gazedrake.output_files import append_whole, whole_file, write_whole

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


@dc.dataclass
class _Scan:
    """What a results file holds: its intact rows, how many of its lines
    failed their check, and whether it must be rewritten before appending
    (damaged lines, another column order or an older header, no final
    newline)."""

    rows: list = dc.field(default_factory=list)
    damaged: int = 0
    rewrite: bool = False


def _scan(path: Path) -> _Scan:
    """Reads ``path`` (see the module docstring). Raises
    ``UnreadableResults`` for a file that is no results CSV."""
    if not path.exists() or (path.is_file() and path.stat().st_size == 0):
        return _Scan()
    text = _text(path)
    lines = text.splitlines(keepends=True)
    clean = [line for line in lines if "\x00" not in line]
    records = _records("".join(clean))
    header, body = (records[0], records[1:]) if records else ([], [])
    order = [header.index(name) for name in COLUMNS] if set(header) == set(COLUMNS) else None
    scan = _Scan(damaged=len(lines) - len(clean))
    for cells in body:
        if len(cells) != len(header) or (order is not None and _check(
                [cells[i] for i in order[:-1]]) != cells[order[-1]]):
            scan.damaged += 1
            continue
        scan.rows.append(dict(zip(header, cells)))
    scan.rewrite = bool(scan.damaged) or header != list(COLUMNS) or not text.endswith("\n")
    return scan


def _free_name(path: Path, suffix: str) -> Path:
    """The first of ``<name>.<suffix>``, ``<name>.<suffix>-2``, ... beside
    ``path`` that does not exist."""
    target, number = path.with_name(f"{path.name}.{suffix}"), 1
    while target.exists():
        number += 1
        target = path.with_name(f"{path.name}.{suffix}-{number}")
    return target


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
    target = _free_name(path, "unreadable")
    os.replace(path, target)
    return (f"{path} {reason}: moved it to {target.name} and started a new "
            "results file")


def damaged_lines(path) -> int:
    """How many lines of a results CSV failed their check (torn, changed,
    a NUL byte): the lines ``read_rows`` leaves out."""
    return _scan(Path(path)).damaged


def read_rows(path) -> list[dict]:
    """The intact rows of a results CSV, numbers as numbers (None: empty),
    one per trial: of a trial given twice (a line copied), the later row.
    Torn rows are left out (see the module docstring)."""
    latest = {row.get("spec_id"): _typed(row) for row in _scan(Path(path)).rows}
    return list(latest.values())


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


def _keep_damaged(path: Path, damaged: int) -> str | None:
    """Copies ``path`` whole to ``<name>.damaged[-N]`` when ``damaged`` of
    its lines failed their check, before a rewrite leaves them out; the
    one-line note saying so (None when none did)."""
    if not damaged:
        return None
    backup = _free_name(path, "damaged")
    write_whole(backup, path.read_bytes())
    many = damaged > 1
    return (f"{damaged} line{'s' if many else ''} of {path.name} failed {'their' if many else 'its'} check "
            f"(torn, changed or a NUL byte): the file as it was is kept as {backup.name}, and "
            f"{'those trials run' if many else 'that trial runs'} again")


def drop_failed(path) -> str | None:
    """Removes the error rows so those specs run again; a damaged line is
    kept aside first (``_keep_damaged``, whose note it returns)."""
    path = Path(path)
    note = _keep_damaged(path, _scan(path).damaged)
    _rewrite(path, [r for r in read_rows(path) if r["status"] == "ok"])
    return note


class ResultsFile:
    """Appends rows to a results CSV, one complete line per write, synced
    to disk; a write that fails (a full disk) leaves the file as it was
    and raises ``WriteFailed``. Opening it repairs a damaged file first
    (see the module docstring)."""

    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        scan = _scan(self.path)
        self.note = _keep_damaged(self.path, scan.damaged)
        if scan.rewrite or not self.path.exists() or \
                self.path.stat().st_size == 0:
            _rewrite(self.path, [_typed(r) for r in scan.rows])
        self._stream = self.path.open("a", newline="")


    def write(self, row: dict) -> None:
        append_whole(self._stream, _line(_cells(row)))

    def close(self) -> None:
        self._stream.close()
