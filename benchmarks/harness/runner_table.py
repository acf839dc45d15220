"""The sweep runner's table (see :mod:`benchmarks.harness.runner`, which re-exports every name here):
a run's rows as a :class:`pandas.DataFrame` sorted by key (:func:`frame`), the Parquet file with its
schema metadata (:func:`read_table` / :func:`write_table`), the checks of the table's place before
anything runs (:func:`writable_dir`, :func:`check_table`) and the store that journals each finished
job's rows and merges them into the file (:class:`_Store`)."""

from __future__ import annotations

import json
import math
import os
import pathlib
import subprocess
import tempfile
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import pandas as pd

#: columns the runner adds to every row (a task's row must not return these)
RUNNER_COLUMNS = ("task_row", "status", "error", "wall_s", "task_id")
METADATA_KEY = b"friction_env"


class TableError(ValueError):
    """The table cannot be used: its folder cannot be written, or the file is not a runner table, or it
    was made by other tasks. The message is one line naming the path and what to do."""


class StaleTableError(TableError):
    """The table holds tasks the new task list does not cover (another spec's table)."""


# ---------------------------------------------------------------------------- values and order
def _scalar(name: str, v: Any) -> Any:
    """A Parquet-friendly Python scalar (numpy scalars unwrapped); anything else is a TypeError."""
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if math.isnan(v) else float(v)  # a NaN is a missing value: None (Parquet null)
    if isinstance(v, np.ndarray) and v.shape == ():
        return _scalar(name, v.item())
    raise TypeError(f"column {name!r}: {type(v).__name__} value {v!r:.80} is not a scalar "
                    "(allowed: None, bool, int, float, str)")


def _is_missing(v: Any) -> bool:
    return v is None or v is pd.NA or (isinstance(v, (float, np.floating)) and math.isnan(v))


def order_key(v: Any) -> tuple:
    """Sort key of one value: a total order over mixed types (missing < bool < number < str < other)."""
    if _is_missing(v):
        return (0, 0)
    if isinstance(v, (bool, np.bool_)):
        return (1, int(v))
    if isinstance(v, (int, float, np.integer, np.floating)):
        return (2, float(v), repr(v))
    if isinstance(v, str):
        return (3, v)
    return (4, repr(v))


def _key_of(key: Sequence[tuple[str, Any]]) -> tuple:
    """A hashable, type-faithful identity of a key ((name, kind, value), ...); 1 == 1.0 but "1" != 1."""
    out: list[tuple[str, str, Any]] = []
    for name, v in key:
        v = _scalar(name, v)
        if _is_missing(v):
            out.append((name, "none", None))
        elif isinstance(v, bool):
            out.append((name, "bool", v))
        elif isinstance(v, (int, float)):
            out.append((name, "num", float(v)))
        else:
            out.append((name, "str", v))
    return tuple(out)


# ---------------------------------------------------------------------------- Parquet table
def _column_kinds(values: list[Any]) -> set[str]:
    kinds = set()
    for v in values:
        if _is_missing(v):
            continue
        kinds.add("bool" if isinstance(v, bool) else "num" if isinstance(v, (int, float)) else "str")
    return kinds


def _sorted_rows(rows: list[dict[str, Any]], key_names: Sequence[str]) -> list[dict[str, Any]]:
    """Rows sorted by key then task_row (stable: rows equal in both keep their order)."""
    return sorted(rows, key=lambda r: tuple(order_key(r.get(k)) for k in key_names) + (r.get("task_row", 0),))


def frame(rows: list[dict[str, Any]], key_names: Sequence[str]) -> pd.DataFrame:
    """Rows (dicts of scalars) as a DataFrame sorted by key then task_row: the key columns, the
    rows' own columns (first seen first), the runner's columns. Every frame the runner returns or
    reads is built here, so a table read back equals the frame of the run that wrote it."""
    rows = _sorted_rows(rows, key_names)
    cols: list[str] = list(key_names)
    seen = set(cols) | set(RUNNER_COLUMNS)
    for r in rows:
        for c in r:
            if c not in seen:
                seen.add(c)
                cols.append(c)
    cols += [c for c in RUNNER_COLUMNS if any(c in r for r in rows)]
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        kinds = _column_kinds(vals)
        if len(kinds) > 1:  # mixed kinds (e.g. road 0.3 and "snow"): an object column of the values
            data[c] = pd.Series(vals, dtype=object)
        elif kinds == {"num"} and all(isinstance(v, int) for v in vals):
            data[c] = pd.Series(vals, dtype="int64")
        elif kinds == {"num"} and all(_is_missing(v) or isinstance(v, int) for v in vals):
            data[c] = pd.Series([pd.NA if _is_missing(v) else v for v in vals], dtype="Int64")
        elif kinds == {"num"}:
            data[c] = pd.Series([np.nan if v is None else float(v) for v in vals], dtype="float64")
        elif kinds == {"bool"} and all(isinstance(v, bool) for v in vals):
            data[c] = pd.Series(vals, dtype=bool)
        else:  # strings, bools with missing values, all missing
            data[c] = pd.Series([None if _is_missing(v) else v for v in vals], dtype=object)
    return pd.DataFrame(data, columns=cols, index=pd.RangeIndex(len(rows)))


def _records(df: pd.DataFrame) -> list[dict[str, Any]]:
    """A frame back to rows of Python scalars (missing values as None)."""
    out = []
    for rec in df.to_dict("records"):
        out.append({k: None if _is_missing(v) else _scalar(k, v) for k, v in rec.items()})
    return out


def git_commit() -> str:
    """``git rev-parse HEAD`` of this source tree ("unknown" outside a checkout)."""
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=pathlib.Path(__file__).resolve().parent,
                           capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return r.stdout.strip() if r.returncode == 0 and r.stdout.strip() else "unknown"


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("friction_env")
    except PackageNotFoundError:
        return "unknown"


def read_table(path: str | os.PathLike) -> tuple[pd.DataFrame, dict[str, Any]]:
    """A runner table and its metadata (the ``friction_env`` JSON of the Parquet schema)."""
    import pyarrow.parquet as pq

    t = pq.read_table(path)
    meta = json.loads((t.schema.metadata or {}).get(METADATA_KEY, b"{}"))
    df = t.to_pandas()
    for c in meta.get("json_columns", []):
        df[c] = pd.Series([None if _is_missing(v) else json.loads(v) for v in df[c]], dtype=object)
    return frame(_records(df), meta.get("key_columns", [])), meta


def write_table(path: pathlib.Path, df: pd.DataFrame, meta: dict[str, Any]) -> None:
    """Write atomically (temporary file, fsync, rename). Columns of mixed kinds are JSON text
    (listed in the metadata's ``json_columns`` and decoded by :func:`read_table`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    df = df.copy()
    json_cols = []
    for c in df.columns:
        if df[c].dtype == object and len(_column_kinds(list(df[c]))) > 1:
            df[c] = [None if _is_missing(v) else json.dumps(v) for v in df[c]]
            json_cols.append(c)
    meta = {**meta, "json_columns": json_cols}
    t = pa.Table.from_pandas(df, preserve_index=False)
    t = t.replace_schema_metadata({**(t.schema.metadata or {}), METADATA_KEY: json.dumps(meta, default=repr)})
    tmp = path.with_name(path.name + ".tmp")
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(t, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def writable_dir(folder: str | os.PathLike, what: str = "the output folder") -> pathlib.Path:
    """Check that ``folder`` is (or can be made as) a folder this process can write, without creating it:
    its first existing ancestor must be a folder in which a probe file can be created (and is removed
    again). Returns that ancestor; a :class:`TableError` (one line: the path, what to do) otherwise."""
    folder = pathlib.Path(folder)
    anc = folder
    while not anc.exists() and anc != anc.parent:
        if anc.is_symlink():  # a dangling link: mkdir would fail on it
            raise TableError(f"{anc}: a broken symbolic link in the path of {what} {folder}; remove it or choose "
                             "another folder")
        anc = anc.parent
    if not anc.is_dir():
        where = "is a file" if anc == folder else f"is a file, so {what} {folder} cannot be made under it"
        raise TableError(f"{anc}: {where}; {what} must be a folder: choose another path (or move the file away)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-probe-", dir=anc)
    except OSError as exc:
        raise TableError(f"{anc}: cannot write there ({exc.strerror or _first_line(exc)}), so {what} {folder} "
                         "cannot be written; choose another folder or make it writable") from None
    os.close(fd)
    os.unlink(probe)
    return anc


def check_table(path: str | os.PathLike) -> None:
    """Before any task runs: the table's folder can be written and what is already there is usable
    (the table a runner table, not a folder; the journal a file). A :class:`TableError` otherwise."""
    path = pathlib.Path(path)
    writable_dir(path.parent, "the table's folder")
    journal = path.with_name(path.name + ".journal.jsonl")
    for p, what in ((path, "table"), (journal, "journal"), (path.with_name(path.name + ".tmp"), "temporary file")):
        if p.is_dir():
            raise TableError(f"{p}: a folder where the {what} {p.name} belongs; remove it or choose another "
                             "output folder")
    if path.exists() and not os.access(path, os.R_OK):
        raise TableError(f"{path}: the table exists but cannot be read; make it readable, or delete it (its "
                         "episodes rerun) or choose another output folder")
    if journal.exists() and not os.access(journal, os.R_OK | os.W_OK):
        raise TableError(f"{journal}: the journal of an interrupted run cannot be read and appended to; make it "
                         "readable and writable, or delete it (its tasks rerun)")


def _read_existing(path: pathlib.Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """:func:`read_table` of a table already at ``path``, every failure a one-line :class:`TableError`."""
    import pyarrow.parquet as pq

    what_to_do = "delete it (or move it away) to start afresh (every task then reruns), or choose another output folder"
    try:
        schema_meta = pq.read_schema(path).metadata or {}
    except Exception as exc:  # noqa: BLE001 - any failure to read it: not a usable table
        raise TableError(f"{path}: not a readable Parquet table ({_first_line(exc)}); {what_to_do}") from None
    if METADATA_KEY not in schema_meta:
        raise TableError(f"{path}: a Parquet file without the sweep runner's metadata (key "
                         f"{METADATA_KEY.decode()!r}): not a table the runner wrote; {what_to_do}")
    try:
        return read_table(path)
    except Exception as exc:  # noqa: BLE001 - a damaged file or metadata: not a usable table
        raise TableError(f"{path}: a damaged runner table ({_first_line(exc)}); {what_to_do}") from None


class _Store:
    """The table: rows by task key, an append-only journal, and the Parquet file."""

    def __init__(self, path: pathlib.Path | None, key_names: list[str], meta: dict[str, Any]):
        self.path = path
        self.key_names = key_names
        self.meta = meta
        self.rows: dict[tuple, list[dict[str, Any]]] = {}
        self.old_meta: dict[str, Any] = {}
        self._journal: Any = None
        if path is None:
            return
        self.journal_path = path.with_name(path.name + ".journal.jsonl")
        if path.exists():
            df, self.old_meta = _read_existing(path)
            old_keys = self.old_meta.get("key_columns", list(df.columns[:0]))
            recs = _records(df)
            own = self.old_meta.get("row_columns")
            if own and len(own.get("index", [])) == len(recs):  # each row's own columns, not the padded union
                recs = [{c: r[c] for c in own["sets"][j] if c in r} for r, j in zip(recs, own["index"])]
            for r in recs:
                self._put(r, old_keys)
        if self.journal_path.exists():  # a crashed run's rows: merged before anything else
            n_tasks = n_rows = 0
            for rows in self._read_journal():
                n_tasks += 1
                for r in rows:
                    n_rows += 1
                    self._put(r, self.old_meta.get("key_columns", key_names))
            self.flush(runs_entry={"journal_merged": True, "merge_date": meta.get("run_date"),
                                   "tasks_recovered": n_tasks, "rows_recovered": n_rows,
                                   "note": "the journal of a run that ended without merging it (killed), merged "
                                           "at the start of the next run; that run's own entry is missing"},
                       new_meta=False)

    def _read_journal(self) -> Iterator[list[dict[str, Any]]]:
        """The journal's tasks (each a list of rows); one line holds one task's rows, so a torn last line (a killed run)
        drops exactly the task being written."""
        with open(self.journal_path, encoding="utf-8", errors="replace") as f:
            for line in f:
                try:
                    rows = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(rows, list) and rows and all(isinstance(r, dict) for r in rows):
                    yield rows  # anything else is no task's rows (damage), dropped like a torn line

    def _put(self, r: dict[str, Any], key_names: Sequence[str]) -> None:
        k = _key_of([(n, r.get(n)) for n in key_names])
        lst = self.rows.setdefault(k, [])
        if r.get("task_row", 0) == 0:
            lst.clear()  # a task's rows replace the previous attempt's (an error retried)
        lst.append(r)

    def status(self, key: tuple) -> tuple[str | None, str | None]:
        rs = self.rows.get(key)
        if not rs:
            return None, None
        return ("ok" if all(r.get("status") == "ok" for r in rs) else "error"), rs[0].get("task_id")

    def add(self, key: tuple, rows: list[dict[str, Any]]) -> None:
        self.rows[key] = rows
        if self.path is None:
            return
        if self._journal is None:
            self.journal_path.parent.mkdir(parents=True, exist_ok=True)
            self._journal = open(self.journal_path, "a")
        self._journal.write(json.dumps(rows) + "\n")
        self._journal.flush()
        os.fsync(self._journal.fileno())

    def all_rows(self) -> list[dict[str, Any]]:
        return [r for rs in self.rows.values() for r in rs]

    def flush(self, runs_entry: dict[str, Any] | None, new_meta: bool = True) -> None:
        """Merge everything into the Parquet file (atomic), then drop the journal. ``runs_entry`` is
        appended to the ``runs`` history; ``new_meta`` False keeps the table's own metadata (a
        journal merged at start-up: the rows are the old run's)."""
        if self.path is None:
            return
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        runs = list(self.old_meta.get("runs", []))
        if runs_entry is not None:
            runs.append(runs_entry)
        base = self.meta if new_meta else (self.old_meta or self.meta)
        key_columns = self.key_names if new_meta else self.old_meta.get("key_columns", self.key_names)
        rows = _sorted_rows(self.all_rows(), key_columns)
        sets: dict[tuple[str, ...], int] = {}
        index = [sets.setdefault(tuple(r), len(sets)) for r in rows]
        meta = {**base, "runs": runs, "key_columns": key_columns,
                "row_columns": {"sets": [list(c) for c in sets], "index": index}}
        write_table(self.path, frame(rows, key_columns), meta)
        self.old_meta = meta
        if self.journal_path.exists():
            self.journal_path.unlink()
