"""Safe file writing: whole files appear atomically, CSV rows are written whole."""

from __future__ import annotations

import json
import os
from pathlib import Path


def atomic_write(path: Path, data: bytes | str) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(tmp, mode, **({} if isinstance(data, bytes) else {"encoding": "utf-8"})) as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: Path, obj) -> None:
    atomic_write(path, json.dumps(obj, indent=2, default=float) + "\n")


class CsvWriter:
    """Append-only CSV: header once, each row written and flushed whole."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = Path(path)
        self.f = open(self.path, "w", encoding="utf-8", newline="")
        self.f.write(",".join(columns) + "\n")
        self.f.flush()

    def row(self, values) -> None:
        self.f.write(",".join(f"{v:.10g}" for v in values) + "\n")
        self.f.flush()

    def close(self) -> None:
        if not self.f.closed:
            self.f.close()
