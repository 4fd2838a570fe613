"""Writing output files whole or not at all, and locking an output folder.

A full disk (or any other failed write) must leave no half-written file
behind: ``write_whole`` writes into a temporary file beside the target and
renames it over the target only once everything is on disk, and
``append_whole`` cuts a failed append back to where it started. Both raise
``WriteFailed``, whose message is one line naming the file.

``FolderLock`` keeps a second process from writing the same output folder
while a first one runs (two studies in one folder would both run every
trial).
"""

import contextlib
import fcntl
import os
from pathlib import Path


class WriteFailed(OSError):
    """An output file could not be written (full disk, no permission, a
    read-only file system); nothing half-written was left. The message is
    one line naming the file."""

    def __init__(self, path, error: OSError):
        reason = error.strerror or " ".join(str(error).split())
        super().__init__(error.errno, f"cannot write {path}: {reason}")
        self.path = Path(path)


class FolderLocked(RuntimeError):
    """Another process holds the lock of an output folder."""


def temporary_path(path: Path) -> Path:
    """The hidden temporary file that ``write_whole`` fills before renaming
    it to ``path``: in the same folder, so the rename is atomic, and with
    the same suffix, for the writers that append theirs (numpy's)."""
    return path.with_name(f".{path.stem}.part{path.suffix}")


@contextlib.contextmanager
def _renamed_when_whole(path):
    """Yields the temporary path beside ``path`` to write, and renames it
    over ``path`` when the block ends without error; on any error the
    temporary file is removed and ``path`` is left as it was. OSError
    becomes ``WriteFailed``."""
    path = Path(path)
    temporary = temporary_path(path)
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException as error:
        with contextlib.suppress(OSError):
            temporary.unlink()
        if isinstance(error, OSError) and not isinstance(error, WriteFailed):
            raise WriteFailed(path, error) from error
        raise


def save_whole(path, save) -> None:
    """Calls ``save(temporary)`` (a writer that takes a path, such as
    numpy's ``savez``) and renames the file it wrote to ``path``, whole or
    not at all (``_renamed_when_whole``)."""
    with _renamed_when_whole(path) as temporary:
        save(temporary)


@contextlib.contextmanager
def whole_file(path, mode: str = "w", **open_arguments):
    """Opens a temporary file for writing that becomes ``path`` when the
    block ends without error (synced, then renamed over it), whole or not
    at all (``_renamed_when_whole``)."""
    with _renamed_when_whole(path) as temporary:
        with temporary.open(mode, **open_arguments) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())


def write_whole(path, data: str | bytes) -> None:
    """Writes ``data`` (text as UTF-8) to ``path`` whole or not at all."""
    mode = "wb" if isinstance(data, bytes) else "w"
    encoding = None if isinstance(data, bytes) else "utf-8"
    with whole_file(path, mode, encoding=encoding) as stream:
        stream.write(data)


def append_whole(stream, text: str) -> None:
    """Appends ``text`` to the open text ``stream`` and syncs it; if that
    fails, the file is cut back to its length before, so no partial line
    stays, and ``WriteFailed`` is raised."""
    stream.flush()
    start = os.fstat(stream.fileno()).st_size
    try:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    except OSError as error:
        with contextlib.suppress(OSError):
            os.ftruncate(stream.fileno(), start)
        raise WriteFailed(stream.name, error) from error


class FolderLock:
    """An exclusive lock on ``folder`` (``flock`` on ``folder/.lock``), held
    while the ``with`` block runs. The kernel releases it when the process
    ends, however it ends, so a killed study never leaves a stale lock.
    Raises ``FolderLocked`` when another process holds it."""

    NAME = ".lock"

    def __init__(self, folder):
        self.path = Path(folder) / self.NAME
        self._descriptor = None

    def __enter__(self):
        descriptor = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as error:
            holder = os.read(descriptor, 32).decode(errors="replace").strip()
            os.close(descriptor)
            raise FolderLocked(
                f"{self.path.parent} is in use by another process"
                f"{f' (pid {holder})' if holder.isdigit() else ''}") from error
        os.ftruncate(descriptor, 0)
        os.write(descriptor, f"{os.getpid()}\n".encode())
        self._descriptor = descriptor
        return self

    def __exit__(self, *exc):
        os.close(self._descriptor)   # releases the lock
        self._descriptor = None
