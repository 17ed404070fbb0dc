"""A sweep's results on disk: outcome rows in Parquet parts as they arrive, read back to resume.

DIR/runs/part-*.parquet each hold some runs' outcome rows (key, seed, status, reason, measures),
written whole: to a temporary name, flushed to disk, then renamed, so that a part is either all
there or absent. A sweep killed at any moment leaves complete parts and at most a *.tmp, which the
next start removes; a part that cannot be read (a disk that failed under it) is set aside as
*.bad and its runs run again, so nothing half-written poisons a resume. Resuming reads every part
and runs only the runs whose key none holds.

DIR/results.parquet is the table of the SPEC's runs in the SPEC's order (`write_table`), written
at the end, atomically; the same sweep writes the same file, byte for byte, however its runs were
batched or interrupted. Parquet (pyarrow) rather than CSV: typed columns (float64 exactly, NaN
and inf as themselves, integers and text), compact, and read directly by pandas, polars and
DuckDB. A lock (flock on DIR/.lock) keeps a second sweep out of a folder in use; the kernel
releases it when its process dies, even by SIGKILL.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import time
from pathlib import Path

from ..core.checks import ConfigError

PYARROW_HINT = "pip install -e '.[sweep]' (or pip install pyarrow)"
RESULTS = "results.parquet"


class SweepError(ConfigError):
    """A sweep that cannot start here (a folder in use, pyarrow missing); one line."""


def arrow():
    """(pyarrow, pyarrow.parquet), or SweepError saying how to install them."""
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise SweepError(f"vmc sweep writes its table with pyarrow: {PYARROW_HINT}") from None
    return pyarrow, pyarrow.parquet


def write_atomic(path: Path, table) -> None:
    """Write a pyarrow table as Parquet at `path`, whole or not at all (temporary file, fsync, rename)."""
    _, pq = arrow()
    tmp = path.with_name(path.name + ".tmp")
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)  # the rename itself on disk
    finally:
        os.close(fd)


class ResultStore:
    """The outcome rows of DIR's runs: `load` what is there, `add` rows as they arrive (written in
    parts at most `flush_seconds` apart, the first at once), `close` at the end."""

    def __init__(self, out_dir: str | os.PathLike, flush_seconds: float = 1.0):
        arrow()
        self.dir = Path(out_dir)
        self.runs = self.dir / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)
        self._lock_file = open(self.dir / ".lock", "a+")
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock_file.seek(0)
            holder = self._lock_file.read().strip() or "?"
            self._lock_file.close()
            raise SweepError(f"{self.dir} is in use by another vmc sweep (pid {holder}); wait for it or use "
                             f"another --out") from None
        self._lock_file.seek(0)
        self._lock_file.truncate()
        self._lock_file.write(str(os.getpid()))
        self._lock_file.flush()
        for tmp in self.runs.glob("*.tmp"):
            tmp.unlink()
        self.flush_seconds = flush_seconds
        self.buffer: list[dict] = []
        self.last_flush = -math.inf
        self.written = 0
        self.set_aside: list[str] = []  # parts that could not be read

    def load(self) -> dict[str, dict]:
        """key -> outcome row of every run in a readable part (the first of duplicates)."""
        _, pq = arrow()
        rows: dict[str, dict] = {}
        for part in sorted(self.runs.glob("*.parquet")):
            try:
                found = pq.read_table(part).to_pylist()
                if found and not {"key", "seed", "status"} <= set(found[0]):
                    raise ValueError("not a part of a sweep")
            except Exception as exc:  # unreadable: set aside, its runs run again
                os.replace(part, part.with_suffix(".bad"))
                self.set_aside.append(f"{part.name} ({type(exc).__name__})")
                continue
            for row in found:
                rows.setdefault(row["key"], row)
        return rows

    def add(self, rows: list[dict]) -> None:
        self.buffer.extend(rows)
        if time.monotonic() - self.last_flush >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        if not self.buffer:
            return
        pa, _ = arrow()
        name = f"part-{time.time_ns()}-{os.getpid()}-{self.written:06d}.parquet"
        write_atomic(self.runs / name, pa.Table.from_pylist(self.buffer))
        self.written += 1
        self.buffer = []
        self.last_flush = time.monotonic()

    def compact(self, rows: dict[str, dict]) -> None:
        """Replace all parts by one holding `rows` (written before the old ones go, so a kill in
        between leaves duplicates of equal rows, never a loss)."""
        self.flush()
        old = sorted(self.runs.glob("*.parquet"))
        if len(old) <= 1 or not rows:
            return
        pa, _ = arrow()
        merged = self.runs / f"part-{time.time_ns()}-{os.getpid()}-merged.parquet"
        write_atomic(merged, pa.Table.from_pylist(list(rows.values())))
        for part in old:
            part.unlink()

    def close(self) -> None:
        try:
            self.flush()
        finally:
            if not self._lock_file.closed:
                fcntl.flock(self._lock_file, fcntl.LOCK_UN)
                self._lock_file.close()


def column_type(values: list):
    """The Arrow type of a varied field's column: bool, int64, float64 or text (lists, mixed: JSON)."""
    pa, _ = arrow()
    if all(isinstance(v, bool) for v in values):
        return pa.bool_(), values
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64(), values
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pa.float64(), [float(v) for v in values]
    if all(isinstance(v, str) for v in values):
        return pa.string(), values
    return pa.string(), [v if isinstance(v, str) else json.dumps(v) for v in values]


ARROW_TYPES = {"str": "string", "int": "int64", "float": "float64"}


def write_table(path: Path, rows: list[dict], fields: list[str], measures: list[tuple[str, str]]) -> None:
    """results.parquet: run, point, seed, key, the varied fields, then the measures, row by row."""
    pa, _ = arrow()
    columns, schema = {}, []
    for name in ("run", "point", "seed"):
        columns[name] = [r[name] for r in rows]
        schema.append(pa.field(name, pa.int64()))
    columns["key"] = [r["key"] for r in rows]
    schema.append(pa.field("key", pa.string()))
    for name in fields:
        kind, values = column_type([r[name] for r in rows])
        columns[name] = values
        schema.append(pa.field(name, kind))
    for name, kind in measures:
        columns[name] = [r[name] for r in rows]
        schema.append(pa.field(name, getattr(pa, ARROW_TYPES[kind])()))
    write_atomic(path, pa.table(columns, schema=pa.schema(schema)))


def read_table(path: str | os.PathLike):
    """results.parquet as a pyarrow Table."""
    _, pq = arrow()
    return pq.read_table(path)
