"""Shared helpers: JSON output, machine description, lazy matplotlib."""

from __future__ import annotations

import json
import os
import pathlib
import platform
import sys
import time
from typing import Any

import numpy as np


def cpu_model(cpuinfo: str | os.PathLike = "/proc/cpuinfo") -> str | None:
    """The CPU's model name: Linux's ``/proc/cpuinfo`` "model name" (distinct names joined by " + ", e.g.
    two sockets of different CPUs; "Hardware" / "Processor" / "cpu model" where an architecture has no
    "model name"), macOS's ``sysctl machdep.cpu.brand_string``, else :func:`platform.processor`; None
    when nothing names it."""
    try:
        text = pathlib.Path(cpuinfo).read_text(errors="replace")
    except OSError:
        text = ""
    for field in ("model name", "hardware", "processor", "cpu model"):
        names: list[str] = []
        for line in text.splitlines():
            key, sep, value = line.partition(":")
            value = value.strip()
            # "processor" is the core index on x86 (a number), the model on some ARM kernels
            if sep and key.strip().lower() == field and value and not value.isdigit() and value not in names:
                names.append(value)
        if names:
            return " + ".join(names)
    if sys.platform == "darwin":
        import subprocess

        try:
            r = subprocess.run(["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True, text=True,
                               timeout=5)
            if r.returncode == 0 and r.stdout.strip():
                return r.stdout.strip()
        except (OSError, subprocess.SubprocessError):
            pass
    return platform.processor().strip() or None


def machine() -> dict[str, Any]:
    import numba

    return {
        "python": sys.version.split()[0], "platform": platform.platform(), "processor": platform.processor(),
        "cpu_model": cpu_model(), "cpu_count": os.cpu_count(), "numpy": np.__version__, "numba": numba.__version__,
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def machine_line(m: dict[str, Any]) -> str:
    """One line naming the machine: "2 CPUs, AMD EPYC, Linux-..." (the CPU model from ``cpu_model``, or
    ``processor`` for a machine block written before it, else "CPU model unknown")."""
    model = m.get("cpu_model") or m.get("processor") or "CPU model unknown"
    return f"{m.get('cpu_count', '?')} CPUs, {model}, {m.get('platform', '?')}"


def _default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite(o: Any) -> Any:
    """Strict JSON: non-finite floats (e.g. a settling time that never happened) become null."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if np.isfinite(o) else None
    return o


def write_json(path: str | None, obj: dict[str, Any]) -> None:
    if not path:
        return
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(_finite(obj), indent=2, default=_default, allow_nan=False) + "\n")
    print(f"wrote {p}")


def plots_dir(cfg: Any) -> pathlib.Path | None:
    """The config's ``plots`` folder (--plots; created), or None when no plots were asked for."""
    if not getattr(cfg, "plots", None):
        return None
    p = pathlib.Path(cfg.plots)
    p.mkdir(parents=True, exist_ok=True)
    return p


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def best_of(fn, repeats: int = 5) -> float:
    """Smallest wall time of `repeats` calls (seconds)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best
