"""Safe file writing: whole files appear atomically, CSV rows are written whole.

A file written by ``atomic_write`` either has its complete new content or does not exist (or keeps
its old content): the data go to a temporary file in the same folder, which is flushed, fsynced and
renamed over the target; a failed write (a full disk, say) removes the temporary file and raises.
``CsvWriter`` appends rows with one ``write`` each and cuts the file back to its last whole row if
a write fails or is short, so a killed or failed run never leaves half a row.
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        if n <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        view = view[n:]


def atomic_write(path: Path, data: bytes | str, durable: bool = False) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``.

    ``durable`` also fsyncs the folder, so the rename itself survives a power cut."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    raw = data if isinstance(data, bytes) else data.encode("utf-8")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            _write_all(fd, raw)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    if durable:
        _fsync_dir(path.parent)


def write_json(path: Path, obj) -> None:
    atomic_write(path, json.dumps(obj, indent=2, default=float) + "\n")


def _format_row(values) -> str:
    return ",".join(f"{v:.10g}" if isinstance(v, float) else str(v) for v in values) + "\n"


class LineWriter:
    """An append-only text file written line by line, each line whole (one ``write``).

    ``start`` is the file's initial content, written atomically (replacing any old file); with
    ``append=True`` an existing file is kept and continued instead."""

    def __init__(self, path: Path, start: str = "", append: bool = False):
        self.path = Path(path)
        if not (append and self.path.exists()):
            atomic_write(self.path, start)
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        self.good = os.fstat(self.fd).st_size

    @property
    def closed(self) -> bool:
        return self.fd is None

    def line(self, text: str) -> None:
        data = (text.rstrip("\n") + "\n").encode("utf-8")
        try:
            _write_all(self.fd, data)
        except BaseException:
            try:  # never leave half a line behind
                os.ftruncate(self.fd, self.good)
            except OSError:
                pass
            raise
        self.good += len(data)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


class CsvWriter(LineWriter):
    """Append-only CSV: header once, each row written whole (one ``write``, flushed to the OS).

    ``rows`` starts the file with these rows (written atomically with the header); this is how a
    resumed run rewrites a file to the rows its checkpoint knows. Floats are written with 10
    significant digits."""

    def __init__(self, path: Path, columns: list[str], rows=None):
        super().__init__(path, ",".join(columns) + "\n" + "".join(_format_row(r) for r in (rows or [])))

    def row(self, values) -> None:
        self.line(_format_row(values))
