"""The results store: an append-only JSON Lines file, one record per finished cell.

Why JSON Lines: a record is one line, appended with a single ``write`` and ``fsync``\\ ed before the
next cell is reported done, so a crash (``kill -9``, power loss) can at worst leave the *last* line
torn; that line is recognised (no final newline, or not JSON) and cut off when the store is next
opened for writing, and its cell simply runs again. Everything else is plain text that people,
``jq``, ``grep`` and ``pandas.read_json(path, lines=True)`` read directly, with no dependency and
no pickle. SQLite would be as safe but opaque to those tools; Parquet cannot append a row at a time.

Only the process running the study writes (workers send their records back to it). A lock file
(``<store>.lock``, ``flock``) refuses a second writer on the same store with a clear message.
Records are never rewritten: a retried cell appends a new record, and readers take the last record
of each cell (:meth:`ResultsStore.latest`).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path
from typing import Any

from ..errors import SpecframeError, SpecframeWarning
from .grid import RECORD_SCHEMA

STORE_NAME = "results.jsonl"


class StoreError(SpecframeError):
    """A results store that cannot be used (damaged in the middle, locked, or from a newer version)."""


def _finite(value: Any) -> Any:
    """NaN and ±inf become null: strict JSON for every reader."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def resolve_store(path: str | os.PathLike) -> Path:
    """A store file: ``path`` itself, or ``path/results.jsonl`` when ``path`` is a folder."""
    path = Path(path)
    return path / STORE_NAME if path.is_dir() or not path.suffix else path


class ResultsStore:
    """Records of one study on disk.

    ``ResultsStore(path)`` reads (and never changes) the file; :meth:`open_for_append` takes the
    writer's lock, repairs a torn last line and returns a store that :meth:`append`\\ s.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = resolve_store(path)
        self._fd: int | None = None
        self._lock_fd: int | None = None
        self._records: list[dict[str, Any]] | None = None

    # --- reading -----------------------------------------------------------------------------------

    def _parse(self) -> tuple[list[dict[str, Any]], int, int]:
        """``(records, good_bytes, total_bytes)``: the records of complete lines and where they end."""
        if not self.path.exists():
            return [], 0, 0
        data = self.path.read_bytes()
        records, offset = [], 0
        lines = data.split(b"\n")
        for number, line in enumerate(lines[:-1], start=1):  # every line followed by a newline
            end = offset + len(line) + 1
            try:
                record = json.loads(line)
                if not isinstance(record, dict) or "cell" not in record:
                    raise ValueError("not a record object")
            except ValueError as exc:
                if end == len(data) or not any(lines[number:]):
                    break  # the torn last line of a crash, newline included
                raise StoreError(
                    f"{self.path}, line {number}: not a study record ({exc}); the file was edited or damaged. "
                    f"Remove that line (the other records are kept) or move the file away to start over"
                ) from None
            schema = record.get("schema", RECORD_SCHEMA)
            if not isinstance(schema, int) or schema > RECORD_SCHEMA:
                raise StoreError(f"{self.path}, line {number}: record schema {schema!r} is newer than this "
                                 f"specframe reads ({RECORD_SCHEMA}); upgrade specframe")
            records.append(record)
            offset = end
        return records, offset, len(data)

    def records(self) -> list[dict[str, Any]]:
        """Every complete record, in the order written."""
        if self._records is None:
            self._records = self._parse()[0]
        return list(self._records)

    def latest(self) -> dict[str, dict[str, Any]]:
        """The last record of each cell, by cell id."""
        return {r["cell"]: r for r in self.records()}

    def finished(self, *, retry_failed: bool = False) -> set[str]:
        """Ids of cells a rerun skips: every recorded cell, or only the successful ones."""
        return {c for c, r in self.latest().items() if not retry_failed or r.get("status") == "ok"}

    # --- writing -----------------------------------------------------------------------------------

    def open_for_append(self) -> "ResultsStore":
        """Take the writer's lock, cut a torn last line, and open the file for appending."""
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock_path = self.path.with_name(self.path.name + ".lock")
        self._lock_fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._lock_fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(self._lock_fd)
            self._lock_fd = None
            raise StoreError(f"another process (pid {holder}) is writing {self.path}; wait for it to finish, or "
                             "give this run another --output folder") from None
        os.ftruncate(self._lock_fd, 0)
        os.pwrite(self._lock_fd, str(os.getpid()).encode(), 0)
        records, good, total = self._parse()
        if good < total:
            warnings.warn(f"{self.path}: the last {total - good} bytes are an unfinished record (the previous run "
                          "was killed while writing it); they were removed and that cell runs again",
                          SpecframeWarning, stacklevel=2)
            with open(self.path, "r+b") as f:
                f.truncate(good)
                f.flush()
                os.fsync(f.fileno())
        self._records = records
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        return self

    def append(self, record: dict[str, Any]) -> None:
        """Write one record durably (one line, one write, fsync) before returning."""
        if self._fd is None:
            raise StoreError(f"{self.path} is not open for writing; call open_for_append() first")
        line = (json.dumps(_finite(record), sort_keys=True, allow_nan=False, default=str) + "\n").encode()
        view = memoryview(line)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        os.fsync(self._fd)
        if self._records is not None:
            self._records.append(json.loads(line))

    def close(self) -> None:
        for name in ("_fd", "_lock_fd"):
            fd = getattr(self, name)
            if fd is not None:
                os.close(fd)
                setattr(self, name, None)

    def __enter__(self) -> "ResultsStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
