"""Offline processing of a recorded log (the report's Stage 2).

    python -m friction_env.estimate LOG.csv --vehicle NAME_OR_FILE --out OUT.csv|OUT.parquet

Identification: the envs' (``ENV_MU_DEFAULTS``: robust, interval mode, fine grid, library curve
shapes) by default; ``--report`` for the report's eqs. 4-7; ``--mode``, ``--hypotheses``,
``--shapes`` override either.

Input columns (SI units; see docs/estimation.md): ``t_s, r_radps, p_radps, omega_fl_radps,
omega_fr_radps, omega_rl_radps, omega_rr_radps, ax_mps2, ay_mps2, delta_f_rad, T_fl_Nm,
T_fr_Nm, T_rl_Nm, T_rr_Nm``; optional ``drive_torque_Nm``, ``valid_omega_<w>`` (0/1) and
``static_load_N``; other columns are ignored.

Bad input is one line on stderr and exit status 2, naming the file, the column and the row: a
missing, unreadable or empty file, a missing column, a cell that is not a number, a time stamp that
is not finite, outside +-1e10 s or not strictly increasing, a median sample time outside
[0.001, 0.1] s, an input channel outside its physical range (steer, brake and drive torques,
static_load_N, valid flags), wheel speeds, rates or accelerations whose size says "wrong units", an
output path that cannot be written (checked before any work). Handled and reported on stderr: a
measured channel's sample that is empty or not finite (left out of that sample's update), a gap
in time longer than 1.5 sample times and at most ``--max-gap-s`` (bridged by propagation without
update), a longer gap (a new segment: the estimator restarts from the first measurement after
it). The same compiled estimator step as the envs processes every sample; the output is written
while the log is processed, to a temporary file renamed to ``--out`` at the end.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import pathlib
import queue
import re
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import ConfigError
from .dynamics import WHEELS
from .estimation.estimator import (
    DEFAULT_MAX_GAP_S,
    ENV_MU_DEFAULTS,
    MAX_GAP_LIMIT_S,
    REPORT_MU,
    STATIC_LOAD_RANGE,
    EKFConfig,
    Estimator,
    LogFrame,
    MuIdConfig,
    frame_log,
    log_arrays,
    results_arrays,
    results_columns,
)
from .maneuver import MAX_DRIVE_TORQUE_NM, MAX_STEER_RAD, MAX_WHEEL_BRAKE_TORQUE_NM
from .sensors import INPUT_NAMES, Z_NAMES

REQUIRED = ("t_s",) + Z_NAMES + INPUT_NAMES
OPTIONAL = ("drive_torque_Nm", *(f"valid_omega_{w}" for w in WHEELS), "static_load_N")
MAX_WHEEL_SPEED_RADPS = 350.0  # 112 m/s at R_w = 0.32 m: anything above is not rad/s
MAX_RATE_RADPS = 3.0  # yaw or roll rate above ~170 deg/s: deg/s mistaken for rad/s
MAX_ACCEL_MPS2 = 30.0  # ~3 g: probably g-units mixed up or a broken channel
MAX_ABS_TIME_S = 1e10  # 317 years: larger time stamps are not seconds (and lose sub-sample resolution)
#: a measured brake torque may read slightly below zero (the sensor's zero offset and noise); a brake
#: cannot drive a wheel, so anything further below is a broken channel or a sign convention
BRAKE_TORQUE_MIN_NM = -100.0
#: (column, lo, hi, unit, hint): the physical range of each input channel
INPUT_RANGES = (
    ("delta_f_rad", -MAX_STEER_RAD, MAX_STEER_RAD, "rad", "front-wheel steer angle in rad (degrees? x 0.01745)"),
    *((f"T_{w}_Nm", BRAKE_TORQUE_MIN_NM, MAX_WHEEL_BRAKE_TORQUE_NM, "N m",
       "measured brake torque of one wheel, >= 0 when braking") for w in WHEELS),
    ("drive_torque_Nm", -MAX_DRIVE_TORQUE_NM, MAX_DRIVE_TORQUE_NM, "N m", "total drive torque at the front wheels"),
)
CHUNK = 5_000  #: rows per compiled call and per written block (bounds the output buffers)
READ_BLOCK_BYTES = 1 << 18  #: the CSV reader's block: bounds the memory of reading
#: (columns, limit, unit, hint): a value above the limit means the column is in the wrong units
UNIT_CHECKS = (
    (tuple(f"omega_{w}_radps" for w in WHEELS), MAX_WHEEL_SPEED_RADPS, "rad/s",
     "wheel speeds must be in rad/s (rpm? divide by 9.549)"),
    (("r_radps", "p_radps"), MAX_RATE_RADPS, "rad/s", "rates must be in rad/s (deg/s? multiply by 0.01745)"),
    (("ax_mps2", "ay_mps2"), MAX_ACCEL_MPS2, "m/s^2", "accelerations must be in m/s^2"),
)
OUT_SUFFIXES = (".csv", ".parquet")


class LogError(ConfigError):
    """A recorded log cannot be processed; the message names the file, the column and the row."""


# ------------------------------------------------------------------------------------ paths


def check_input_path(path: str) -> None:
    """Refuse a log that does not exist, is not a file, cannot be read or is empty."""
    if not os.path.exists(path):
        raise LogError(f"{path}: no such file")
    if not os.path.isfile(path):
        raise LogError(f"{path}: not a file")
    try:
        with open(path, "rb") as fh:
            first = fh.read(1)
    except OSError as e:
        raise LogError(f"{path}: cannot be read ({e.strerror or e})") from None
    if not first:
        raise LogError(f"{path}: the file is empty; a CSV log with a header line {','.join(REQUIRED[:3])},... "
                       "and one row per sample is needed")


def check_output_path(path: str, log_path: str | None = None) -> str:
    """The output format ("csv" or "parquet") of ``path``; raise unless it can be written (a
    temporary file is created in its directory and removed)."""
    if os.path.isdir(path):
        raise ConfigError(f"--out {path}: is a directory; name a file inside it")
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in OUT_SUFFIXES:
        raise ConfigError(f"--out {path}: unknown format {suffix or '(no suffix)'!r}; allowed suffixes: "
                          f"{', '.join(OUT_SUFFIXES)}")
    if log_path is not None and os.path.exists(path) and os.path.exists(log_path) and os.path.samefile(path, log_path):
        raise ConfigError(f"--out {path}: is the input log; name another file")
    parent = os.path.dirname(path) or "."
    if not os.path.isdir(parent):
        what = "is not a directory" if os.path.exists(parent) else "does not exist; create it first"
        raise ConfigError(f"--out {path}: directory {parent!r} {what}")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise ConfigError(f"--out {path}: exists and cannot be overwritten (permission denied)")
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=".estimate-check-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise ConfigError(f"--out {path}: cannot write in directory {parent!r} ({e.strerror or e})") from None
    return suffix[1:]


# ------------------------------------------------------------------------------------ reading


def _header(path: str) -> list[str]:
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        row = next(csv.reader(fh), None)
    if not row or not any(c.strip() for c in row):
        raise LogError(f"{path}: no header line; the first line must name the columns ({','.join(REQUIRED[:3])},...)")
    return [c.strip() for c in row]


TRUE_VALUES = ("1", "True", "TRUE", "true")
FALSE_VALUES = ("0", "False", "FALSE", "false")


def _is_flag(column: str) -> bool:
    return column.startswith("valid_omega_")


def _first_bad_cell(path: str, column: str) -> tuple[int, str]:
    """(data row, 0-based; the cell) of the first cell of ``column`` that is not a number (a flag
    column: not one of TRUE_VALUES / FALSE_VALUES); (-1, "") if none."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    t = pcsv.read_csv(path, convert_options=pcsv.ConvertOptions(include_columns=[column],
                                                                 column_types={column: pa.string()}))
    for k, v in enumerate(t.column(0).to_pylist()):
        if v is None or not v.strip():
            continue
        if _is_flag(column):
            if v.strip() not in TRUE_VALUES + FALSE_VALUES:
                return k, v
            continue
        try:
            float(v)
        except ValueError:
            return k, v
    return -1, ""


def _bad_line(path: str, n_fields: int) -> int:
    """The 1-based line of the first data row whose field count differs from the header's (0: none)."""
    with open(path, newline="", encoding="utf-8", errors="replace") as fh:
        for i, row in enumerate(csv.reader(fh), start=1):
            if i > 1 and row and len(row) != n_fields:
                return i
    return 0


@dataclass
class LogData:
    """A log read by :func:`read_log`: the measured channels ``Z`` (n, 8) in Z_NAMES order, the
    inputs ``U`` (n, 6: INPUT_NAMES, then the drive torque, zeros when the column is absent),
    ``flags`` (n, 4: the valid_omega_<w> columns, 1 where absent), ``t`` and ``static_load`` (or
    None); ``columns``: every known column present, as views into these."""

    t: np.ndarray
    Z: np.ndarray
    U: np.ndarray
    flags: np.ndarray
    static_load: np.ndarray | None
    columns: dict[str, np.ndarray]


def _count_lines(path: str) -> int:
    n = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 23):
            n += block.count(b"\n")
    return n + 1


def _arrow_error(path: str, header: list[str], cols: list[str], e: Exception) -> LogError:
    """One line naming the file, the column and the row for a pyarrow reading error."""
    msg = str(e).splitlines()[0] if str(e) else type(e).__name__
    m = re.search(r"In CSV column #(\d+)", msg)
    if m and "conversion error" in msg:
        i = int(m.group(1))
        names = ([header[i]] if i < len(header) and header[i] in cols else []) + cols
        for name in names:
            row, cell = _first_bad_cell(path, name)
            if row >= 0:
                what = "is not 0 or 1 (true / false)" if _is_flag(name) else "is not a number"
                return LogError(f"{path}: column {name!r} row {row} (data row, 0-based; line {row + 2} of the file): "
                                f"{cell!r} {what}")
    if "Expected" in msg and "columns" in msg:
        line = _bad_line(path, len(header))
        return LogError(f"{path}: line {line} (data row {line - 2}, 0-based) has a different number of fields than "
                        f"the header's {len(header)}")
    return LogError(f"{path}: cannot be read as CSV ({msg[:200]})")


def read_log(path: str) -> LogData:
    """The known columns of a CSV log (empty cells: NaN), streamed block by block into the arrays
    the estimator uses; raise LogError naming the file, the column and the row for a missing column
    or a cell that is not a number."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    check_input_path(path)
    header = _header(path)
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise LogError(f"{path}: missing required column(s) {missing}; required: {list(REQUIRED)}")
    dup = sorted({c for c in header if header.count(c) > 1 and c in REQUIRED + OPTIONAL})
    if dup:
        raise LogError(f"{path}: column(s) {dup} appear more than once in the header")
    cols = [c for c in REQUIRED + OPTIONAL if c in header]
    opts = pcsv.ConvertOptions(include_columns=cols, true_values=list(TRUE_VALUES), false_values=list(FALSE_VALUES),
                               column_types={c: pa.bool_() if _is_flag(c) else pa.float64() for c in cols})
    cap = _count_lines(path)  # >= the data rows; untouched tail pages of np.empty cost no memory
    t = np.empty(cap)
    Z = np.empty((cap, len(Z_NAMES)))
    U = np.zeros((cap, len(INPUT_NAMES) + 1))
    flags = np.ones((cap, len(WHEELS)))
    static = np.empty(cap) if "static_load_N" in cols else None
    dest: dict[str, tuple[np.ndarray, int | None]] = {"t_s": (t, None)}
    dest.update({c: (Z, j) for j, c in enumerate(Z_NAMES)})
    dest.update({c: (U, j) for j, c in enumerate((*INPUT_NAMES, "drive_torque_Nm"))})
    dest.update({f"valid_omega_{w}": (flags, j) for j, w in enumerate(WHEELS)})
    if static is not None:
        dest["static_load_N"] = (static, None)
    n = 0
    try:
        # small blocks through the system allocator: a bounded read-ahead (pyarrow's default pool keeps
        # the pages of its 1 MB blocks: +60 MB on a 1-hour log, against +20 MB here)
        reader = pcsv.open_csv(path, read_options=pcsv.ReadOptions(block_size=READ_BLOCK_BYTES), convert_options=opts,
                               memory_pool=pa.system_memory_pool())
        for batch in reader:
            m = batch.num_rows
            if n + m > cap:  # cannot happen (a row ends in a newline or the file): say so, do not overrun
                raise LogError(f"{path}: more rows than lines; the file changed while it was read?")
            for name, col in zip(batch.schema.names, batch.columns):
                arr, j = dest[name]
                if _is_flag(name):  # 0/1, an empty cell NaN (refused by validate_log)
                    col = col.cast(pa.float64())
                v = col.to_numpy(zero_copy_only=False)
                if j is None:
                    arr[n:n + m] = v
                else:
                    arr[n:n + m, j] = v
            n += m
    except pa.ArrowInvalid as e:
        raise _arrow_error(path, header, cols, e) from None
    except (pa.ArrowException, OSError, UnicodeDecodeError) as e:
        raise LogError(f"{path}: cannot be read as CSV ({str(e).splitlines()[0][:200]})") from None
    if n == 0:
        raise LogError(f"{path}: the log has a header but no data rows")
    data = LogData(t[:n], Z[:n], U[:n], flags[:n], None if static is None else static[:n], {})
    for name in cols:
        arr, j = dest[name]
        if j is not None:
            data.columns[name] = (data.Z if arr is Z else data.U if arr is U else data.flags)[:, j]
        elif name == "t_s":
            data.columns[name] = data.t
        elif data.static_load is not None:
            data.columns[name] = data.static_load
    return data


# ------------------------------------------------------------------------------------ checking


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def _at(name: str, k: int) -> str:
    """Where data row k (0-based) is: in a CSV also its line (the header is line 1)."""
    if name.lower().endswith((".csv", ".csv.gz")):
        return f"row {k} (0-based data row; line {k + 2} of the file)"
    return f"row {k} (0-based data row)"


def validate_log(log: Mapping[str, Any], name: str = "log", vehicle: Any = None) -> dict[str, Any]:
    """Check a log (a DataFrame or a mapping of column arrays); raise LogError (naming ``name``, the
    column and the row, 0-based data rows) or return notes on handled irregularities:
    ``nan_samples_per_channel``, ``sample_dt_s``, ``static_load_N`` (or None) and, if the column
    varies, ``static_load_range_N``. ``vehicle``: the estimation model, for the static load's range."""
    from .params import G_MPS2, get_vehicle

    cols = {c: np.asarray(log[c], dtype=float) for c in REQUIRED + OPTIONAL if c in log}
    for c in REQUIRED:
        if c not in cols:
            raise LogError(f"{name}: missing required column {c!r}; required: {list(REQUIRED)}")
    t = cols["t_s"]
    if len(t) < 2:
        raise LogError(f"{name}: the log needs at least 2 rows, has {len(t)}")
    bad = ~np.isfinite(t)
    if bad.any():
        k = _first(bad)
        raise LogError(f"{name}: column 't_s' {_at(name, k)}: {float(t[k])!r} is not a finite time (empty, NaN, inf or "
                       "overflowing); every row needs a time stamp in s")
    big = np.abs(t) > MAX_ABS_TIME_S
    if big.any():
        k = _first(big)
        raise LogError(f"{name}: column 't_s' {_at(name, k)}: {t[k]:g} s is outside the allowed range "
                       f"[{-MAX_ABS_TIME_S:g}, {MAX_ABS_TIME_S:g}] s (time stamps in seconds; milliseconds? "
                       "divide by 1000)")
    d = np.diff(t)
    if np.any(d <= 0):
        k = _first(d <= 0) + 1
        raise LogError(f"{name}: column 't_s' must be strictly increasing; {_at(name, k)} has t = {t[k]:.17g} <= "
                       f"{t[k - 1]:.17g} ({_at(name, k - 1)})")
    dt = float(np.median(d))
    if not 0.001 <= dt <= 0.1:
        raise LogError(f"{name}: column 't_s': the median sample time {dt:g} s is outside the allowed range "
                       "[0.001, 0.1] s (10-1000 Hz; time stamps in seconds? milliseconds: divide by 1000)")
    for c, lo, hi, unit, hint in INPUT_RANGES:
        if c not in cols:
            continue
        a = cols[c]
        nonfin = ~np.isfinite(a)
        if nonfin.any():
            k = _first(nonfin)
            raise LogError(f"{name}: column {c!r} {_at(name, k)}: {float(a[k])!r} is not a finite number; "
                           "an input channel needs a value at every sample")
        out = (a < lo) | (a > hi)
        if out.any():
            k = _first(out)
            raise LogError(f"{name}: column {c!r} {_at(name, k)}: {a[k]:g} {unit} is outside the allowed range "
                           f"[{lo:g}, {hi:g}] {unit} ({hint})")
    for w in WHEELS:
        c = f"valid_omega_{w}"
        if c in cols:
            a = cols[c]
            bad = ~((a == 0.0) | (a == 1.0))
            if bad.any():
                k = _first(bad)
                raise LogError(f"{name}: column {c!r} {_at(name, k)}: {float(a[k])!r}; allowed: 0 or 1 "
                               "(1: the wheel speed is valid)")
    for cs, limit, unit, hint in UNIT_CHECKS:
        for c in cs:
            a = np.abs(cols[c])
            big = a > limit  # NaN compares False: NaN samples are left out, not refused
            if big.any():
                k = _first(big)
                raise LogError(f"{name}: column {c!r} {_at(name, k)}: {a[k]:g} exceeds {limit:g} {unit}; {hint}")
    notes: dict[str, Any] = {"sample_dt_s": dt, "static_load_N": None}
    nan_z = {c: int(np.count_nonzero(~np.isfinite(cols[c]))) for c in Z_NAMES}
    notes["nan_samples_per_channel"] = {c: n for c, n in nan_z.items() if n}
    if "static_load_N" in cols:
        a = cols["static_load_N"]
        nonfin = ~np.isfinite(a)
        if nonfin.any():
            k = _first(nonfin)
            raise LogError(f"{name}: column 'static_load_N' {_at(name, k)}: {float(a[k])!r} is not a finite "
                           "number (the static load sensor's reading of m_s g in N, one value per row)")
        if vehicle is not None:
            veh = get_vehicle(vehicle)
            ms_g = veh.mass_sprung_kg * G_MPS2
            lo, hi = STATIC_LOAD_RANGE[0] * ms_g, STATIC_LOAD_RANGE[1] * ms_g
            out = (a < lo) | (a > hi)
            if out.any():
                k = _first(out)
                raise LogError(f"{name}: column 'static_load_N' {_at(name, k)}: {a[k]:g} N is outside the allowed "
                               f"range [{lo:.0f}, {hi:.0f}] N ({STATIC_LOAD_RANGE[0]:g}-{STATIC_LOAD_RANGE[1]:g} x the "
                               f"sprung weight m_s g = {ms_g:.0f} N of the model {veh.name!r})")
        notes["static_load_N"] = float(a[0])
        if float(a.min()) != float(a.max()):
            notes["static_load_range_N"] = (float(a.min()), float(a.max()))
    return notes


# ------------------------------------------------------------------------------------ processing


def process_log(log: Mapping[str, Any], estimator: Estimator, progress: bool = False,
                max_gap_s: float | None = DEFAULT_MAX_GAP_S) -> Any:
    """Estimates (a DataFrame of the documented columns) for a log (a DataFrame or a mapping of
    column arrays), validated first; ``attrs["notes"]``: :func:`validate_log`'s notes plus ``gaps``
    (bridged: (row, gap s)) and ``segments`` (restarts: (row, gap s))."""
    import pandas as pd

    notes = validate_log(log, vehicle=estimator.vehicle)
    t, Z, valid, Uin = log_arrays(log)
    frame = frame_log(t, notes["sample_dt_s"], max_gap_s=max_gap_s)
    notes.update(_gap_notes(t, frame))
    bar = _progress(len(t)) if progress else None
    parts = [pd.DataFrame(results_arrays(r, estimator.hypotheses))
             for r in _iter_progress(estimator.iter_arrays(t, Z, Uin, valid, chunk=CHUNK, frame=frame), bar)]
    if bar is not None:
        bar.close()
    out = pd.concat(parts, ignore_index=True)
    out.attrs["notes"] = notes
    return out


def _estimator_arrays(data: LogData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, z, valid, inputs) of a validated log, as :func:`log_arrays` makes them, in place: a
    channel's sample is invalid where it is not finite or its valid_omega flag is 0, and zeroed."""
    Z = data.Z
    valid = np.isfinite(Z)
    Z[~valid] = 0.0
    valid[:, 2:6] &= data.flags != 0.0
    return data.t, Z, valid, data.U


def _gap_notes(t: np.ndarray, frame: LogFrame) -> dict[str, list[tuple[int, float]]]:
    d = np.diff(t)
    starts = frame.segment_starts[1:]
    return {"gaps": [(int(k), float(d[k - 1])) for k in frame.bridged],
            "segments": [(int(k), float(d[k - 1])) for k in starts]}


def _progress(total: int) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, unit="sample", desc="estimating", file=sys.stderr)


def _iter_progress(it: Any, bar: Any) -> Any:
    for r in it:
        if bar is not None:
            a, b = (int(v) for v in r["rows"])
            bar.update(b - a)
        yield r


class _Writer:
    """Writes result chunks (CSV or Parquet, through pyarrow) in a background thread while the
    estimator runs, to a temporary file in the output's directory (renamed at :meth:`close`)."""

    def __init__(self, path: str, fmt: str, columns: list[str], hyps: np.ndarray):
        import pyarrow as pa

        self.path, self.fmt, self.columns, self.hyps = path, fmt, columns, hyps
        parent = os.path.dirname(path) or "."
        fd, self.tmp = tempfile.mkstemp(dir=parent, prefix=f".{os.path.basename(path)}.", suffix=".part")
        os.close(fd)
        kinds = {"mismatch": pa.bool_(), "diverged": pa.bool_()}
        self.schema = pa.schema([(c, kinds.get(c, pa.float64())) for c in columns])
        self.rows = 0
        self.cpu_s = 0.0
        self.error: BaseException | None = None
        self.q: queue.Queue[Any] = queue.Queue(maxsize=1)
        self.thread = threading.Thread(target=self._run, name="estimate-writer", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import pyarrow as pa

        writer: Any = None
        try:
            pool = pa.system_memory_pool()  # returns freed blocks: the output's memory stays one chunk's
            if self.fmt == "csv":
                import pyarrow.csv as pcsv

                writer = pcsv.CSVWriter(self.tmp, self.schema, memory_pool=pool)
            else:
                import pyarrow.parquet as pq

                writer = pq.ParquetWriter(self.tmp, self.schema, compression="snappy", use_dictionary=False,
                                          memory_pool=pool)
            while True:
                res = self.q.get()
                if res is None:
                    break
                c0 = time.thread_time()
                arrays = results_arrays(res, self.hyps, self.columns)
                table = pa.table({c: pa.array(np.ascontiguousarray(arrays[c]), memory_pool=pool)
                                  for c in self.columns}, schema=self.schema)
                writer.write_table(table)
                self.rows += table.num_rows
                self.cpu_s += time.thread_time() - c0
        except BaseException as e:  # reported by close()
            self.error = e
            while self.q.get() is not None:  # drain: the producer must not block
                pass
        finally:
            if writer is not None:
                with contextlib.suppress(Exception):
                    writer.close()

    def put(self, res: dict[str, np.ndarray]) -> None:
        if self.error is None:
            self.q.put(res)

    def close(self) -> None:
        self.q.put(None)
        self.thread.join()
        if self.error is not None:
            self.abort()
            e = self.error
            raise ConfigError(f"--out {self.path}: writing failed ({type(e).__name__}: {e})")
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if self.thread.is_alive():
            self.q.put(None)
            self.thread.join()
        with contextlib.suppress(OSError):
            os.unlink(self.tmp)


def _parse_columns(spec: str | None, available: list[str]) -> list[str]:
    if spec is None:
        return available
    cols = [c.strip() for c in spec.split(",") if c.strip()]
    if not cols:
        raise ConfigError("--columns is empty; name output columns separated by commas (e.g. t_s,mu_hat,mu_lo90)")
    unknown = [c for c in cols if c not in available]
    if unknown:
        raise ConfigError(f"--columns: unknown column(s) {unknown}; allowed: {available}")
    if len(set(cols)) != len(cols):
        raise ConfigError(f"--columns names a column twice: {cols}")
    return cols


def _mu_config(a: argparse.Namespace) -> MuIdConfig:
    base = dict(REPORT_MU) if a.report else dict(ENV_MU_DEFAULTS)
    given = {k: v for k, v in (("mode", a.mode), ("hypotheses", a.hypotheses), ("shapes", a.shapes)) if v is not None}
    return MuIdConfig(weights=a.weights, bad_wheels=tuple(a.bad_wheel), **{**base, **given})


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m friction_env.estimate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", help="input CSV")
    ap.add_argument("--vehicle", default="taurus-1990-sim", help="registered vehicle name or .toml/.json file")
    ap.add_argument("--out", required=True, help="output file: .csv or .parquet")
    ap.add_argument("--columns", default=None,
                    help="comma-separated output columns (default: all, see docs/estimation.md)")
    ap.add_argument("--tire", default="sti")
    ap.add_argument("--sensors", default="simulation", help="sensor preset whose Table 4 variances form R")
    ap.add_argument("--weights", default="braking", help="P preset (braking, steering, combined)")
    ap.add_argument("--report", action="store_true",
                    help="the report's eqs. 4-7 (fixed P, the report's grid for the vehicle, the tyre's curve "
                         "family, no robust parts) instead of the envs' identification")
    ap.add_argument("--robust", action="store_true",
                    help="accepted for compatibility: the envs' robust identification is the default (no effect)")
    ap.add_argument("--mode", default=None, choices=["fixed", "excitation", "interval"],
                    help="identification mode (default: interval; with --report fixed)")
    ap.add_argument("--bad-wheel", action="append", default=[], choices=list(WHEELS),
                    help="leave this wheel out of mu identification (repeatable)")
    ap.add_argument("--hypotheses", default=None, choices=["report", "field", "wide", "fine"],
                    help="hypothesis grid preset (default: fine; with --report the report's for the vehicle)")
    ap.add_argument("--shapes", default=None, choices=["tyre", "library"],
                    help="curve families of the hypotheses (default: library; with --report tyre)")
    ap.add_argument("--max-gap-s", type=float, default=DEFAULT_MAX_GAP_S,
                    help=f"a gap in t_s longer than this starts a new segment, the estimator restarted from the "
                         f"next measurement (default {DEFAULT_MAX_GAP_S:g} s; at most {MAX_GAP_LIMIT_S:g} s); "
                         "shorter gaps are bridged by propagation without update")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--timing", action="store_true",
                    help="print the phases' wall and CPU times as one JSON line on stderr ('timing: {...}')")
    return ap


def _say(msg: str) -> None:
    print(msg, file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    try:
        return _main(a)
    except ConfigError as e:
        _say(f"error: {e}")
        return 2
    except KeyboardInterrupt:
        _say("interrupted: nothing written")
        return 130


def _main(a: argparse.Namespace) -> int:
    w0, c0 = time.perf_counter(), time.process_time()
    phases: dict[str, list[float]] = {}

    def mark(name: str, w: float, c: float) -> tuple[float, float]:
        w1, c1 = time.perf_counter(), time.process_time()
        acc = phases.setdefault(name, [0.0, 0.0])
        acc[0] += w1 - w
        acc[1] += c1 - c
        return w1, c1

    if a.robust and a.report:
        raise ConfigError("--robust and --report contradict each other; the robust identification is the default, "
                          "--report selects the report's eqs. 4-7")
    if a.robust:
        _say("note: --robust has no effect: the envs' robust identification is the default (--report for the "
             "report's eqs. 4-7)")
    if not np.isfinite(a.max_gap_s) or not 0.0 < a.max_gap_s <= MAX_GAP_LIMIT_S:
        raise ConfigError(f"--max-gap-s = {a.max_gap_s:g} is outside the allowed range (0, {MAX_GAP_LIMIT_S:g}] s")
    fmt = check_output_path(a.out, a.log)
    mu_cfg = _mu_config(a)
    est = Estimator(a.vehicle, a.tire, a.sensors, mu=mu_cfg)
    columns = _parse_columns(a.columns, results_columns(est.hypotheses))
    check_input_path(a.log)
    w, c = mark("setup", w0, c0)
    data = read_log(a.log)
    w, c = mark("read", w, c)
    notes = validate_log(data.columns, a.log, vehicle=est.vehicle)
    dt = notes["sample_dt_s"]
    if a.max_gap_s <= 1.5 * dt:
        raise ConfigError(f"--max-gap-s = {a.max_gap_s:g} s must exceed 1.5 sample times ({1.5 * dt:g} s)")
    t, Z, valid, Uin = _estimator_arrays(data)
    del data
    frame = frame_log(t, dt, max_gap_s=a.max_gap_s)
    gaps = _gap_notes(t, frame)
    w, c = mark("check", w, c)
    if notes["static_load_N"] is not None:
        est = Estimator(a.vehicle, a.tire, a.sensors, mu=mu_cfg, static_load_N=notes["static_load_N"])
    if abs(dt - est.ekf.sample_dt_s) > 1e-9:  # RK4 substeps for the log's own sample time
        est = Estimator(a.vehicle, a.tire, a.sensors, ekf=EKFConfig(sample_dt_s=dt), mu=mu_cfg,
                        static_load_N=notes["static_load_N"])
    if notes.get("static_load_range_N"):
        lo, hi = notes["static_load_range_N"]
        _say(f"note: static_load_N varies ({lo:g} .. {hi:g} N); the first row's {notes['static_load_N']:g} N is used")
    if gaps["gaps"]:
        _say(f"note: {len(gaps['gaps'])} gap(s) in t_s longer than 1.5 sample times bridged by propagation without "
             f"update (row, gap s): {_short(gaps['gaps'])}")
    if gaps["segments"]:
        _say(f"note: {len(gaps['segments'])} gap(s) in t_s longer than --max-gap-s {a.max_gap_s:g} s: a new segment "
             f"each, the estimator restarted from the measurement at the row (row, gap s): "
             f"{_short(gaps['segments'])}")
    if notes["nan_samples_per_channel"]:
        _say(f"note: empty or non-finite samples left out per channel: {notes['nan_samples_per_channel']}")
    writer = _Writer(a.out, fmt, columns, est.hypotheses)
    w, c = mark("setup", w, c)
    bar = _progress(len(t)) if not a.no_progress and len(t) > 2 * CHUNK else None
    last: dict[str, float] = {}
    est_w = est_c = 0.0
    try:
        it = est.iter_arrays(t, Z, Uin, valid, chunk=CHUNK, frame=frame)
        while True:
            ws, cs = time.perf_counter(), time.thread_time()
            res = next(it, None)
            est_w += time.perf_counter() - ws
            est_c += time.thread_time() - cs
            if res is None:
                break
            writer.put(res)
            if bar is not None:
                bar.update(len(res["t_s"]))
            o = res["out"][-1]
            last = {"mu_hat": float(o[results_index("mu_hat")]), "lo": float(o[results_index("mu_lo90")]),
                    "hi": float(o[results_index("mu_hi90")]), "mismatch": bool(o[results_index("mismatch")])}
        w2 = time.perf_counter()
        writer.close()
        phases["write_tail"] = [time.perf_counter() - w2, 0.0]
    except BaseException:
        writer.abort()
        raise
    finally:
        if bar is not None:
            bar.close()
    phases["estimate"] = [est_w, est_c]
    phases["write"] = [0.0, writer.cpu_s]
    flag = "UP: the forces fit no hypothesis (cannot tell)" if last["mismatch"] else "down"
    _say(f"wrote {a.out} ({writer.rows} rows, {len(columns)} columns, {len(frame.segment_starts)} segment(s)); "
         f"final mu_hat {last['mu_hat']:.3f}, 90 % interval [{last['lo']:.3f}, {last['hi']:.3f}], "
         f"mismatch flag {flag}")
    if a.timing:
        total = [time.perf_counter() - w0, time.process_time() - c0]
        _say("timing: " + json.dumps({"rows": int(len(t)), "total_wall_s": total[0], "total_cpu_s": total[1],
                                      "peak_rss_mb": _peak_rss_mb(),
                                      **{f"{k}_wall_s": v[0] for k, v in phases.items()},
                                      **{f"{k}_cpu_s": v[1] for k, v in phases.items()}}))
    return 0


def _peak_rss_mb() -> float | None:
    """This process's peak resident memory [MB] (``VmHWM``, Linux; None elsewhere). Not
    ``getrusage``'s ``ru_maxrss``: on Linux that carries the parent's size at fork over exec."""
    try:
        for line in pathlib.Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def results_index(name: str) -> int:
    """The column of an estimator output row (``res["out"]``) holding ``name``."""
    from .estimation import core as C

    return {"mu_hat": C.O_MU_HAT, "mu_lo90": C.O_MU_LO90, "mu_hi90": C.O_MU_HI90, "mismatch": C.O_MISMATCH}[name]


def _short(items: list[tuple[int, float]], n: int = 5) -> str:
    s = ", ".join(f"({k}, {g:.4g})" for k, g in items[:n])
    return s + (f", ... ({len(items) - n} more)" if len(items) > n else "")


def _pyarrow_without_pandas() -> None:
    """In the CLI's own process: pyarrow imports pandas on its first array conversion (to recognise
    pandas objects), about 40 MB of resident memory this CLI never uses. pyarrow tries that import
    once; let that one attempt fail so that pyarrow works without pandas (an ``import pandas``
    afterwards still works; only pyarrow's pandas conversions are off in this process)."""
    if "pandas" in sys.modules:
        return
    import importlib.abc

    import pyarrow as pa

    class _NoPandas(importlib.abc.MetaPathFinder):
        def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
            if name == "pandas":
                raise ImportError("pandas is not imported by the offline CLI")

    finder = _NoPandas()
    sys.meta_path.insert(0, finder)
    try:
        pa.array([0.0])
    finally:
        sys.meta_path.remove(finder)


if __name__ == "__main__":
    _pyarrow_without_pandas()
    sys.exit(main())
