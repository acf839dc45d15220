"""The sweep runner: run independent tasks locally (in-process or a process pool) or on Ray, into
one table of rows sorted by their key, with resume and per-task error records.

A :class:`Job` — the runner's unit of work (``Task`` before; :class:`friction_env.envs.task.Task`
is the env's task) — names an importable function (``"package.module:function"``), its JSON-able
keyword arguments and its key (the episode key columns, unique in a sweep). ``fn(**params)``
returns one row (a dict of scalars) or a list of rows (a task may batch several seeds in a native
vector env; each row then carries its own extra columns such as ``seed``). :func:`run_tasks`
adds the key columns, ``task_row`` (the row's index in its task's list, 0 for a single row),
``status`` ("ok" / "error"), ``error`` (message and a short traceback; None when ok) and
``wall_s``, and returns a :class:`pandas.DataFrame` sorted by the key columns then ``task_row``
(a total order over mixed types: None < bools < numbers < strings). A task that raises, or
returns something that is not a row, is one "error" row (its key columns, no values) and does
not stop the others.

Backends: ``"local"`` (``workers`` None / 1: in this process, no pool; more: a spawn-context
``ProcessPoolExecutor`` fed at most ``2 * workers`` tasks at a time; a worker process that dies
breaks the pool, which is rebuilt: the tasks in flight are rerun one at a time in a single-worker
pool and only the one whose worker dies again is an error row, the others and the queue go on)
and ``"ray"`` (``ray.init(address=ray_address)``, or a local cluster of ``num_cpus=workers``; one
remote task per Job, gathered as they finish; only a cluster this call started is shut down;
``workers`` with ``ray_address``, or ``ray_address`` with the local backend, is ignored with a
:class:`RunnerOptionWarning`). The result does not depend on the backend or the worker count.
A crashed task's ``wall_s`` is the time from its submission until the crash was seen (finite).

Missing values: a NaN a task returns is stored as None (Parquet null), like a None; in a frame a
numeric column shows it as NaN / ``<NA>``, :func:`records` and :func:`read_table` as None.

``table``: a Parquet file. Rows already there with status "ok" are kept and their tasks skipped
(resume; a kept task whose ``task_id`` — a hash of fn and params — differs from the new one is an
error: the table was made by another spec; so is a table holding keys the tasks do not cover,
:class:`StaleTableError`). Errored tasks are retried. Each finished task's rows
are appended to a journal beside the table (``<table>.journal.jsonl``, flushed and fsynced
before the next task is counted); the journal is merged into the Parquet file (written to a
temporary file and renamed) at the end of the run, on any exception out of it, and at the start
of the next run if a crash left it behind: an interruption loses at most the tasks in flight.
The Parquet schema metadata (key ``friction_env``) holds JSON: the caller's ``metadata`` (e.g.
the sweep spec), the package version, the git commit, the run date, the history of runs (a
journal merged at start-up is an entry of its own), the key columns and each row's own columns
(``row_columns``: a resumed table's column order is that of an uninterrupted run: key columns,
the rows' columns in first appearance over the sorted rows, the runner's).

The table's place is checked before any task runs (:func:`check_table`): a folder that is a file
or cannot be written (a probe file is created and removed there, so the check holds for root and
read-only file systems too), a table path that is a folder, a file that is not a runner table
(corrupt, or another program's Parquet) and a journal that cannot be appended to are each a
:class:`TableError` naming the path and what to do; nothing has run then.

Ctrl-C (KeyboardInterrupt) stops the run: the local pool's workers ignore SIGINT and are
terminated (their tasks in flight are lost, as after a kill), the rows written so far are merged
into the table, and :class:`RunInterrupted` (a KeyboardInterrupt) is raised with how many of the
tasks are done; rerunning the same tasks resumes.

``stop_after=k`` is the test hook for an interrupted sweep: once k rows of this run are durably
written, :class:`SweepInterrupted` is raised out of :func:`run_tasks` (the remaining tasks are
cancelled, in-flight ones lost).

``progress_label(text)`` (a context manager) prefixes the progress bar of every run inside it
(the report's ``part k of N: name``); :func:`bar_active` tells whether a bar is showing.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import datetime as _dt
import hashlib
import importlib
import json
import logging
import math
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
import traceback
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

#: columns the runner adds to every row (a task's row must not return these)
RUNNER_COLUMNS = ("task_row", "status", "error", "wall_s", "task_id")
METADATA_KEY = b"friction_env"
RAY_MISSING = "the ray backend needs Ray: pip install 'friction_env[ray]'"


@dataclass(frozen=True)
class Job:
    """One unit of work: ``fn(**params)`` in a worker process.

    fn: ``"package.module:function"``, importable in a worker process.
    params: JSON-able keyword arguments of fn; they define the task.
    key: the episode key columns ``((name, value), ...)``, unique in a sweep.
    """

    fn: str
    params: dict
    key: tuple[tuple[str, Any], ...]


def __getattr__(name: str) -> Any:
    """``Task``, the old name of :class:`Job` (``friction_env.envs.task.Task`` is the env's task):
    still importable, with a DeprecationWarning."""
    if name == "Task":
        warnings.warn("benchmarks.harness.runner.Task is deprecated: it is called Job now (friction_env.envs.task."
                      "Task is the env's task)", DeprecationWarning, stacklevel=2)
        return Job
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class SweepInterrupted(RuntimeError):
    """Raised by :func:`run_tasks` after ``stop_after`` rows were durably written."""


class TableError(ValueError):
    """The table cannot be used: its folder cannot be written, or the file is not a runner table, or it
    was made by other tasks. The message is one line naming the path and what to do."""


class StaleTableError(TableError):
    """The table holds tasks the new task list does not cover (another spec's table)."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_tasks`; raised after the rows written so far were merged into the table.

    done: tasks of the task list with an "ok" row (this run's and the table's); total: the tasks;
    errors: tasks of this run that errored; table: the table's path (None without one)."""

    def __init__(self, done: int, total: int, errors: int, table: str | None):
        self.done, self.total, self.errors, self.table = done, total, errors, table
        err = f" ({errors} errored; a rerun retries them)" if errors else ""
        if table is None:
            msg = (f"interrupted (Ctrl-C): {done} of {total} tasks done{err}; no table was given, so nothing "
                   "is kept")
        elif done == 0:
            msg = f"interrupted (Ctrl-C): 0 of {total} tasks done{err}; rerun the same command to start again"
        else:
            msg = (f"interrupted (Ctrl-C): {done} of {total} tasks done{err}, kept in {table}; rerun the same "
                   f"command to resume (it runs the other {total - done})")
        super().__init__(msg)

    def __str__(self) -> str:
        return str(self.args[0])


_LABELS: list[str] = []
_ACTIVE_BARS = [0]


@contextlib.contextmanager
def progress_label(text: str) -> Iterator[None]:
    """Prefix the progress bar of every :func:`run_tasks` inside the block with ``text``."""
    _LABELS.append(text)
    try:
        yield
    finally:
        _LABELS.pop()


def bar_active() -> bool:
    """Whether a :func:`run_tasks` progress bar is showing (in this process)."""
    return _ACTIVE_BARS[0] > 0


class RunnerOptionWarning(UserWarning):
    """A runner option that the chosen backend ignores (see :func:`option_conflicts`)."""


def option_conflicts(backend: str, workers: int | None, ray_address: str | None) -> list[str]:
    """What the backend ignores of the options given: ``workers`` with an existing Ray cluster
    (``ray_address``: its CPUs are the parallelism) and ``ray_address`` with the local backend."""
    out = []
    if backend == "ray" and ray_address and workers is not None:
        out.append(f"--workers {workers} is ignored with --ray-address {ray_address}: an existing Ray cluster runs "
                   "as many tasks at once as it has CPUs (--workers sizes only a new local cluster)")
    if backend == "local" and ray_address:
        out.append(f"--ray-address {ray_address} is ignored with --backend local (it names a Ray cluster; "
                   "add --backend ray to use it)")
    return out


def positive_int_arg(option: str, hint: str = "") -> Any:
    """An argparse type for ``option``: an integer >= 1 (errors name the option; ``hint`` follows the
    range when the value is below 1)."""
    import argparse

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option}: {text!r} is not an integer; allowed: an integer >= 1") from None
        if n < 1:
            raise argparse.ArgumentTypeError(f"{option}: {n}; allowed: an integer >= 1{hint}")
        return n

    return parse


#: argparse type of ``--workers``: an integer >= 1
workers_arg = positive_int_arg("--workers", " (omit it to run in this process)")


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


def stable_fn(fn: str) -> str:
    """``fn`` under the name it had before the benchmarks were split into ``benchmarks.experiments``
    and ``benchmarks.harness`` (``benchmarks.experiments.highway:episode`` -> ``benchmarks.highway:episode``,
    both importable): the name :func:`task_id` hashes, so the ids of tables written before the move,
    and of tasks naming the old paths, stay the same."""
    for sub in ("benchmarks.experiments.", "benchmarks.harness."):
        if fn.startswith(sub):
            return "benchmarks." + fn[len(sub):]
    return fn


def task_id(task: Job) -> str:
    """A hash of the task's fn (its :func:`stable_fn` name) and params: a resumed table must have been
    made by the same tasks."""
    blob = json.dumps([stable_fn(task.fn), task.params], sort_keys=True, default=repr)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------- the worker side
def resolve(fn: str) -> Any:
    """The function named ``"package.module:function"``."""
    if ":" not in fn:
        raise ValueError(f"Job.fn = {fn!r}: expected 'package.module:function'")
    mod, name = fn.split(":", 1)
    obj: Any = importlib.import_module(mod)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def _short_traceback(exc: BaseException, limit: int = 6) -> str:
    tb = traceback.format_exception(type(exc), exc, exc.__traceback__, limit=-limit)
    return f"{type(exc).__name__}: {exc}\n" + "".join(tb[1:-1])[-2000:]


def execute(fn: str, params: dict) -> dict[str, Any]:
    """Run one task (in whatever process calls it): {"rows": [...] | None, "error": str | None, "wall_s"}.

    Rows are normalised to Python scalars here, so that a row that is not Parquet-friendly is the
    task's error (naming the column), not a failure of the whole sweep."""
    t0 = time.perf_counter()
    try:
        out = resolve(fn)(**params)
        rows_in = out if isinstance(out, list) else [out]
        rows = []
        for j, r in enumerate(rows_in):
            if not isinstance(r, dict):
                raise TypeError(f"{fn} returned {type(r).__name__} (row {j}); expected a dict or a list of dicts")
            bad = [k for k in r if k in RUNNER_COLUMNS]
            if bad:
                raise ValueError(f"{fn}: row columns {bad} are reserved by the runner ({list(RUNNER_COLUMNS)})")
            rows.append({str(k): _scalar(str(k), v) for k, v in r.items()})
        if not rows:
            raise ValueError(f"{fn} returned no rows")
        return {"rows": rows, "error": None, "wall_s": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - a failing task is a record, not the end of the sweep
        return {"rows": None, "error": _short_traceback(exc), "wall_s": time.perf_counter() - t0}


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


# ---------------------------------------------------------------------------- backends
def _crash_row(exc: BaseException, t0: float, note: str) -> dict[str, Any]:
    """The error record of a task whose worker process died; ``wall_s`` is the time from its
    submission until the death was detected."""
    return {"rows": None, "error": f"{type(exc).__name__}: {note} ({exc})", "wall_s": time.perf_counter() - t0}


_POOL_DIED = "the worker process running this task died (a crash, os._exit or a kill: e.g. the OOM killer)"


def _worker_init() -> None:
    """A pool worker ignores SIGINT: Ctrl-C reaches the whole process group, and the main process
    alone handles it (it terminates the workers), so no worker prints a KeyboardInterrupt traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool(workers: int, ctx: Any) -> cf.ProcessPoolExecutor:
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)


def _terminate(ex: cf.ProcessPoolExecutor) -> None:
    """Stop a pool's workers now (Ctrl-C: their tasks in flight are lost, as after a kill)."""
    stop = getattr(ex, "terminate_workers", None)  # Python >= 3.14
    if stop is not None:
        stop()
        return
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


def _iter_local(items: list[tuple[int, Job]], workers: int | None, key_names: list[str]) -> Iterator[Any]:
    """In this process (workers None / 1) or on a spawn-context process pool.

    A worker that dies breaks a ProcessPoolExecutor and fails every future in it. So the pool is
    fed at most ``2 * workers`` tasks at a time (the in-flight window); when it breaks, the
    window's unfinished tasks are the suspects and the not yet submitted ones are untouched. A
    lone suspect is the culprit; several are rerun one at a time in a fresh single-worker pool
    (a new one after each death), so that only a task that kills its own worker gets the error
    record. The remaining tasks then continue on a new pool of ``workers``."""
    if not workers or workers <= 1:
        for i, t in items:
            yield i, execute(t.fn, t.params)
        return
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    todo = list(reversed(items))  # a stack: pop() gives the next task in order
    window = 2 * workers
    while todo:
        suspects: list[tuple[int, Job, float]] = []
        ex = _pool(min(workers, len(todo)), ctx)
        try:
            inflight: dict[cf.Future, tuple[int, Job, float]] = {}
            while todo or inflight:
                while todo and len(inflight) < window and not suspects:
                    i, t = todo.pop()
                    inflight[ex.submit(execute, t.fn, t.params)] = (i, t, time.perf_counter())
                if not inflight:
                    break
                done, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
                for f in done:
                    i, t, t0 = inflight.pop(f)
                    try:
                        res = f.result()
                    except BrokenProcessPool:
                        suspects.append((i, t, t0))
                        continue
                    except Exception as exc:  # noqa: BLE001 - e.g. params that do not pickle: the task's error
                        res = {"rows": None, "error": _short_traceback(exc), "wall_s": time.perf_counter() - t0}
                    yield i, res
        except KeyboardInterrupt:
            _terminate(ex)
            raise
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        if len(suspects) == 1:
            i, t, t0 = suspects[0]
            yield i, _crash_row(BrokenProcessPool("the pool broke while it was the only task in flight"), t0,
                                _POOL_DIED)
        elif suspects:
            yield from _isolate(sorted(suspects, key=lambda s: s[0]), ctx)


def _isolate(suspects: list[tuple[int, Job, float]], ctx: Any) -> Iterator[Any]:
    """Rerun the tasks in flight when a pool broke, one at a time in a single-worker pool (a fresh
    one after each death): the task whose worker dies is the culprit."""
    from concurrent.futures.process import BrokenProcessPool

    ex = None
    try:
        for i, t, _t0 in suspects:
            if ex is None:
                ex = _pool(1, ctx)
            t1 = time.perf_counter()
            try:
                res = ex.submit(execute, t.fn, t.params).result()
            except BrokenProcessPool as exc:
                res = _crash_row(exc, t1, _POOL_DIED + "; rerun alone in a fresh worker, it died again")
                ex.shutdown(wait=True)
                ex = None
            except Exception as exc:  # noqa: BLE001
                res = {"rows": None, "error": _short_traceback(exc), "wall_s": time.perf_counter() - t1}
            yield i, res
    except KeyboardInterrupt:
        if ex is not None:
            _terminate(ex)
        raise
    finally:
        if ex is not None:
            ex.shutdown(wait=True, cancel_futures=True)


def _iter_ray(items: list[tuple[int, Job]], workers: int | None, address: str | None,
              key_names: list[str]) -> Iterator[Any]:
    try:
        import ray
    except ImportError as exc:
        raise ImportError(RAY_MISSING) from exc
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
        else:
            ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False, logging_level=logging.ERROR,
                     log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(execute)
        refs = {remote.remote(t.fn, t.params): i for i, t in items}
        t_submit = time.perf_counter()
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        res = ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - a worker crash is the task's error
                        # wall_s: from submission until the crash was seen (finite, an upper bound)
                        res = {"rows": None, "error": _short_traceback(exc), "wall_s": time.perf_counter() - t_submit}
                    yield refs[ref], res
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


# ---------------------------------------------------------------------------- the entry point
def run_tasks(tasks: Sequence[Job], *, backend: str = "local", workers: int | None = None,
              ray_address: str | None = None, table: str | os.PathLike | None = None,
              metadata: dict | None = None, progress: bool = True, stop_after: int | None = None) -> pd.DataFrame:
    """Run the tasks; the rows of every task (with those kept from ``table``) sorted by key.

    See the module docstring for the row contract, the backends, resume and the test hook."""
    if backend not in ("local", "ray"):
        raise ValueError(f"backend = {backend!r}; allowed: ['local', 'ray']")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers = {workers!r}; allowed: None or an integer >= 1")
    for msg in option_conflicts(backend, workers, ray_address):
        warnings.warn(msg, RunnerOptionWarning, stacklevel=2)
    if stop_after is not None and stop_after < 1:
        raise ValueError(f"stop_after = {stop_after!r}; allowed: None or an integer >= 1")
    key_names: list[str] = []
    for t in tasks:
        for n, _ in t.key:
            if n not in key_names:
                key_names.append(n)
    clash = [n for n in key_names if n in RUNNER_COLUMNS]
    if clash:
        raise ValueError(f"key columns {clash} are reserved by the runner ({list(RUNNER_COLUMNS)})")
    keys = [_key_of(t.key) for t in tasks]
    seen: dict[tuple, int] = {}
    for i, k in enumerate(keys):
        if k in seen:
            raise ValueError(f"duplicate task key {dict(tasks[i].key)} (tasks {seen[k]} and {i})")
        seen[k] = i
    for t in tasks:
        json.dumps(t.params)  # params define the task: they must be JSON-able (TypeError names the value)
    meta = {"metadata": metadata or {}, "version": package_version(), "git_commit": git_commit(),
            "run_date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}
    if table is not None:
        check_table(table)
    store = _Store(pathlib.Path(table) if table is not None else None, key_names, meta)
    if store.old_meta.get("key_columns") not in (None, key_names) and store.rows:
        raise TableError(f"table {table}: its key columns {store.old_meta['key_columns']} differ from the tasks' "
                         f"{key_names}: it was made by other tasks; use another --out (table) or delete {table}")
    todo: list[tuple[int, Job]] = []
    for i, (t, k) in enumerate(zip(tasks, keys)):
        st, tid = store.status(k)
        if st == "ok":
            if tid is not None and tid != task_id(t):
                raise TableError(f"table {table}: task {dict(t.key)} is there with other params (task_id {tid} "
                                 f"!= {task_id(t)}); use another --out (table) or delete {table}")
            continue
        todo.append((i, t))
    wanted = set(keys)
    stale = [k for k in store.rows if k not in wanted]
    if stale:
        row0 = store.rows[stale[0]][0]
        example = {name: row0.get(name) for name, _kind, _v in stale[0]}
        raise StaleTableError(
            f"table {table}: it holds {len(stale)} task key(s) the new tasks do not cover (e.g. {example}): it was "
            f"made by another spec (or a larger grid); the new run would mix the two tables. Use another --out "
            f"(table) or delete {table}")
    bar = None
    if progress and todo:
        from tqdm import tqdm

        desc = f"tasks ({backend})" if not _LABELS else f"{_LABELS[-1]}: tasks ({backend})"
        bar = tqdm(total=len(todo), desc=desc, file=sys.stderr, unit="task", mininterval=1.0, dynamic_ncols=True)
        _ACTIVE_BARS[0] += 1
    counts = [0, 0, 0]  # rows written, tasks ok, tasks errored (this run)
    n_ok = n_err = 0
    t_start = time.perf_counter()
    try:
        try:
            _run_loop(tasks, todo, keys, store, bar, backend, workers, ray_address, key_names, stop_after, counts)
        finally:
            n_ok, n_err = counts[1], counts[2]
            if bar is not None:
                _ACTIVE_BARS[0] -= 1
                bar.close()
            store.flush({"run_date": meta["run_date"], "git_commit": meta["git_commit"], "version": meta["version"],
                         "backend": backend, "workers": workers, "tasks_run": n_ok + n_err, "tasks_failed": n_err,
                         "tasks_skipped": len(tasks) - len(todo), "wall_s": time.perf_counter() - t_start})
    except KeyboardInterrupt as exc:
        if isinstance(exc, RunInterrupted):
            raise
        done = sum(store.status(k)[0] == "ok" for k in wanted)
        raise RunInterrupted(done, len(tasks), n_err, None if table is None else str(table)) from None
    rows_out = [r for k, rs in store.rows.items() if k in wanted for r in rs]
    return frame(rows_out, key_names)


def _run_loop(tasks: Sequence[Job], todo: list[tuple[int, Job]], keys: list[tuple], store: _Store, bar: Any,
              backend: str, workers: int | None, ray_address: str | None, key_names: list[str],
              stop_after: int | None, counts: list[int]) -> None:
    """Run ``todo`` and store each task's rows as it finishes. ``counts`` = [rows written, tasks ok, tasks
    errored], kept up to date: the caller reads it however the loop ends. On Ctrl-C the backend's
    generator gets the KeyboardInterrupt too (wherever it was raised), so that a pool is terminated
    rather than waited for."""
    it = (_iter_local(todo, workers, key_names) if backend == "local"
          else _iter_ray(todo, workers, ray_address, key_names))
    try:
        for i, res in it:
            t = tasks[i]
            base = {n: _scalar(n, v) for n, v in t.key}
            tid = task_id(t)
            rows: list[dict[str, Any]] = []
            if res["rows"] is not None:
                clash_err = None
                for j, r in enumerate(res["rows"]):
                    for n, v in base.items():
                        if n in r and _key_of([(n, r[n])]) != _key_of([(n, v)]):
                            clash_err = f"row {j} column {n!r} = {r[n]!r} differs from the task key's {v!r}"
                    rows.append({**base, **r, "task_row": j, "status": "ok", "error": None,
                                 "wall_s": res["wall_s"], "task_id": tid})
                if clash_err:
                    res = {"rows": None, "error": f"ValueError: {clash_err}", "wall_s": res["wall_s"]}
            if res["rows"] is None:
                rows = [{**base, "task_row": 0, "status": "error", "error": res["error"],
                         "wall_s": res["wall_s"], "task_id": tid}]
                counts[2] += 1
            else:
                counts[1] += 1
            store.add(keys[i], rows)
            counts[0] += len(rows)
            if bar is not None:
                bar.update(1)
                if counts[2]:
                    bar.set_postfix(errors=counts[2], refresh=False)
            if stop_after is not None and counts[0] >= stop_after:
                raise SweepInterrupted(f"stop_after = {stop_after}: interrupted after {counts[0]} rows "
                                       f"({counts[1] + counts[2]} tasks) of this run")
    except KeyboardInterrupt:
        throw = getattr(it, "throw", None)
        if throw is not None:  # raised here, not in the generator: let it stop its pool / cluster
            with contextlib.suppress(KeyboardInterrupt, StopIteration):
                throw(KeyboardInterrupt())
        raise
    finally:
        close = getattr(it, "close", None)
        if close is not None:
            close()


def records(df: pd.DataFrame, columns: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The rows of a run_tasks frame as dicts of Python scalars (missing values None): ``columns`` in
    that order (a column the frame lacks is an error), or every column but the runner's. Raises if
    a task errored (a benchmark's records must be complete)."""
    if "status" in df and (df["status"] != "ok").any():
        bad = df[df["status"] != "ok"]
        raise RuntimeError(f"{len(bad)} of {len(df)} task(s) failed; first {bad.iloc[0].to_dict()}")
    cols = list(columns) if columns is not None else [c for c in df.columns if c not in RUNNER_COLUMNS]
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise KeyError(f"columns {missing} not in the frame; it has {list(df.columns)}")
    out = []
    for rec in df[cols].to_dict("records"):
        out.append({k: (None if _is_missing(v) else _scalar(k, v)) for k, v in rec.items()})
    return out


# ---------------------------------------------------------------------------- helpers for tests and timing
def noop(i: int = 0) -> dict[str, Any]:
    """A task that does nothing (the runner's per-task overhead): ``{"value": i}``."""
    return {"value": i}


def probe(i: int, fail: bool = False, n_rows: int = 1, sleep_s: float = 0.0,
          hard_exit: bool = False) -> list[dict[str, Any]]:
    """A test task: ``n_rows`` rows ``{"sub": j, "value": i * 10 + j, "half": value / 2}``; a
    ValueError when ``fail``; ``hard_exit`` kills the process (``os._exit(3)``: no clean-up, as a
    crash or SIGKILL would)."""
    if sleep_s:
        time.sleep(sleep_s)
    if hard_exit:
        os._exit(3)
    if fail:
        raise ValueError(f"probe {i}: injected failure")
    return [{"sub": j, "value": i * 10 + j, "half": (i * 10 + j) / 2.0} for j in range(n_rows)]


def task_records(df: pd.DataFrame, tasks: Sequence[Job], columns: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """:func:`records` in the order of ``tasks`` (each task's rows in their returned order): a
    benchmark's records as its own loops produced them. With ``columns``, a non-runner column of
    the frame missing from them is an error (nothing is dropped silently)."""
    if columns is not None:
        extra = [c for c in df.columns if c not in RUNNER_COLUMNS and c not in columns]
        if extra:
            raise KeyError(f"frame columns {extra} not in the record columns {list(columns)}")
    index = {_key_of(t.key): i for i, t in enumerate(tasks)}
    name_sets = list(dict.fromkeys(tuple(n for n, _ in t.key) for t in tasks))
    pos = []
    for r in df.to_dict("records"):
        for names in name_sets:
            k = _key_of([(n, None if _is_missing(r.get(n)) else r.get(n)) for n in names])
            if k in index:
                pos.append(index[k])
                break
        else:
            raise KeyError(f"a row of the frame belongs to none of the tasks: {r}")
    order = sorted(range(len(df)), key=lambda j: (pos[j], int(df["task_row"].iloc[j])))
    return records(df.iloc[order], columns)



def probe_value(value: Any) -> dict[str, Any]:
    """A test task returning ``{"value": value}`` as given (e.g. a non-scalar, which is the task's error)."""
    return {"value": value}


def add_runner_options(p: Any) -> None:
    """``--backend`` / ``--workers`` / ``--ray-address`` of a benchmark subcommand (default: in-process)."""
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where the episode grid runs (default local)")
    p.add_argument("--workers", type=workers_arg, default=None,
                   help="local: worker processes, >= 1 (default: in this process); ray: CPUs of a new local cluster "
                        "(ignored with --ray-address)")
    p.add_argument("--ray-address", dest="ray_address", default=None,
                   help="an existing Ray cluster (auto, HEAD:6379); default: a new local one")


def probe_columns(i: int, columns: list[str]) -> dict[str, Any]:
    """A test task whose row has its own columns: ``{c: i for c in columns}`` (rows of one sweep may differ)."""
    return {c: i for c in columns}
