"""The report's rendering: blocks (text, commands, tables, figures, errors) in sections -> one HTML
page (plain HTML, inline CSS, no scripts, images by relative path), the same content as Markdown,
and every table as a Parquet file (``tables/<name>.parquet``, via pandas + pyarrow).

Also the per-part renderers (a part's JSON -> blocks) and the generic renderer used for a part
without one (its JSON's scalars and lists of records as tables), so that a new benchmark shows up
without code here."""

from __future__ import annotations

import html
import json
import math
import pathlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from friction_env.params import G_MPS2

# ---------------------------------------------------------------- blocks


def normalise(df: pd.DataFrame) -> pd.DataFrame:
    """A table Parquet stores and reads back unchanged: string column names, a plain index, object
    columns of one kind (bools, numbers -> float64, strings; anything else -> its JSON text)."""
    df = df.reset_index(drop=True).copy()
    df.columns = [str(c) for c in df.columns]
    for c in df.columns:
        if df[c].dtype != object:
            continue
        vals = [v for v in df[c] if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if vals and all(isinstance(v, bool) for v in vals):
            continue
        if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            df[c] = pd.to_numeric(df[c].astype(object).where(df[c].notna(), None), errors="coerce").astype(float)
            continue
        if vals and all(isinstance(v, str) for v in vals):
            continue
        df[c] = [None if v is None or (isinstance(v, float) and math.isnan(v))
                 else (v if isinstance(v, str) else json.dumps(v, default=str)) for v in df[c]]
    return df


@dataclass
class Text:
    """A paragraph; `code` spans and **bold** are kept, everything else is plain text."""

    text: str


@dataclass
class Code:
    """A command (or log) block."""

    text: str


@dataclass
class Table:
    """A table: shown on the page (the first ``max_rows`` rows) and written whole to
    ``tables/<name>.parquet``."""

    name: str
    df: pd.DataFrame
    caption: str = ""
    max_rows: int | None = 60

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", self.name):
            raise ValueError(f"table name {self.name!r}: letters, digits, _ . - only")
        self.df = normalise(self.df)


@dataclass
class Figure:
    path: str  # relative to the page
    caption: str = ""


@dataclass
class Error:
    text: str


Block = Text | Code | Table | Figure | Error


@dataclass
class Section:
    """A part's section. ``status`` is whether it ran (ok | failed | not run; a failed section fails the
    job); ``flags`` are what its rows say against their floors on this machine (e.g. "floor missed on
    this machine: ..."): shown in the heading in place of "ok", they do not fail the job."""

    id: str
    title: str
    status: str = "ok"  # ok | failed | not run
    commands: list[str] = field(default_factory=list)
    blocks: list[Block] = field(default_factory=list)
    wall_s: float | None = None
    flags: list[str] = field(default_factory=list)

    @property
    def heading_status(self) -> str:
        """The status the heading shows: the flags of a section that ran, else its status."""
        return "; ".join(self.flags) if self.flags and self.status == "ok" else self.status


@dataclass
class Page:
    title: str
    meta: list[tuple[str, str]]
    sections: list[Section]
    intro: list[Block] = field(default_factory=list)

    def tables(self) -> list[Table]:
        return [b for s in self.sections for b in [*s.blocks] if isinstance(b, Table)] + \
            [b for b in self.intro if isinstance(b, Table)]


# ---------------------------------------------------------------- formatting


def fmt(v: Any) -> str:
    """A cell: floats to 4 significant digits (no exponent for ordinary magnitudes), bools yes/no."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        a = abs(v)
        if a == 0:
            return "0"
        if a >= 1e6 or a < 1e-4:
            return f"{v:.3e}"
        if a >= 1000:
            return f"{v:.0f}"
        return f"{v:.4g}"
    return str(v)


def _inline_html(text: str) -> str:
    out = html.escape(text)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", out)


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:24px auto;max-width:1180px;
color:#1d1d1f;line-height:1.4;padding:0 12px}
h1{font-size:1.6em;margin-bottom:4px}h2{font-size:1.3em;border-bottom:2px solid #ccd;padding-bottom:3px;
margin-top:36px}
table{border-collapse:collapse;margin:8px 0 14px 0;font-size:0.86em}
th,td{border:1px solid #ccd;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#eef0f6}tr:nth-child(even) td{background:#f9f9fc}
td.num{text-align:right;font-variant-numeric:tabular-nums}
caption{caption-side:top;text-align:left;font-weight:600;padding:4px 0}
code,pre{font-family:ui-monospace,Menlo,Consolas,monospace;font-size:0.9em}
pre{background:#f3f4f8;border:1px solid #dde;padding:8px;overflow-x:auto;white-space:pre-wrap}
pre.error{background:#fff0f0;border-color:#e99;color:#800}
.status{font-size:0.75em;padding:2px 8px;border-radius:10px;margin-left:8px;vertical-align:middle}
.ok{background:#d8f2dc;color:#145c24}.failed{background:#f8d7da;color:#842029}
.notrun{background:#e2e3e5;color:#41464b}.flag{background:#fff3cd;color:#664d03}
.figs{display:flex;flex-wrap:wrap;gap:12px;align-items:flex-start}
figure{margin:6px 0 12px 0;max-width:570px}figure img{max-width:100%;border:1px solid #dde}
.tw{overflow-x:auto;max-width:100%}
figcaption{font-size:0.85em;color:#555}
.note{font-size:0.85em;color:#555}
"""


def _status_class(status: str) -> str:
    return {"ok": "ok", "failed": "failed"}.get(status, "notrun")


def _section_badge(s: Section) -> str:
    cls = "flag" if s.flags and s.status == "ok" else _status_class(s.status)
    return f'<span class="status {cls}">{html.escape(s.heading_status)}</span>'


def _table_html(t: Table) -> str:
    df = t.df
    shown = df if t.max_rows is None else df.head(t.max_rows)
    num = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in df.columns]
    rows = []
    for rec in shown.itertuples(index=False):
        cells = "".join(f'<td class="num">{html.escape(fmt(v))}</td>' if n else f"<td>{html.escape(fmt(v))}</td>"
                        for v, n in zip(rec, num))
        rows.append(f"<tr>{cells}</tr>")
    head = "".join(f"<th>{html.escape(c)}</th>" for c in df.columns)
    cap = html.escape(t.caption) if t.caption else ""
    link = f'<a href="tables/{t.name}.parquet"><code>tables/{t.name}.parquet</code></a>'
    if len(shown) == 0 and len(df):
        return (f'<p><b>{cap}</b>: {len(df)} rows x {len(df.columns)} columns, not shown; in {link}</p>')
    more = (f'<p class="note">{len(shown)} of {len(df)} rows shown; all in {link}</p>' if len(shown) < len(df)
            else f'<p class="note">table: {link}</p>')
    return (f'<div class="tw"><table><caption>{cap}</caption><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(rows)}</tbody></table></div>{more}")


def _block_html(b: Block) -> str:
    if isinstance(b, Text):
        return f"<p>{_inline_html(b.text)}</p>"
    if isinstance(b, Code):
        return f"<pre>{html.escape(b.text)}</pre>"
    if isinstance(b, Error):
        return f'<pre class="error">{html.escape(b.text)}</pre>'
    if isinstance(b, Figure):
        src = html.escape(b.path, quote=True)
        cap = html.escape(b.caption or b.path)
        return (f'<figure><a href="{src}"><img src="{src}" alt="{cap}"></a><figcaption>{cap}</figcaption>'
                "</figure>")
    return _table_html(b)


def render_html(page: Page) -> str:
    meta = "".join(f"<tr><th>{html.escape(k)}</th><td>{_inline_html(v)}</td></tr>" for k, v in page.meta)
    toc = "".join(f'<li><a href="#{s.id}">{html.escape(s.title)}</a>{_section_badge(s)}</li>'
                  for s in page.sections)
    body = []
    for s in page.sections:
        parts = [f'<section id="{s.id}"><h2>{html.escape(s.title)}{_section_badge(s)}</h2>']
        if s.commands:
            parts.append("<p>Reproduce:</p><pre>" + html.escape("\n".join(s.commands)) + "</pre>")
        if s.wall_s is not None:
            parts.append(f'<p class="note">wall time {s.wall_s:.1f} s</p>')
        k = 0
        while k < len(s.blocks):  # consecutive figures side by side
            if isinstance(s.blocks[k], Figure):
                j = k
                while j < len(s.blocks) and isinstance(s.blocks[j], Figure):
                    j += 1
                parts.append('<div class="figs">' + "".join(_block_html(b) for b in s.blocks[k:j]) + "</div>")
                k = j
            else:
                parts.append(_block_html(s.blocks[k]))
                k += 1
        parts.append("</section>")
        body.append("\n".join(parts))
    intro = "\n".join(_block_html(b) for b in page.intro)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(page.title)}</title><style>{CSS}</style></head><body>\n"
            f"<h1>{html.escape(page.title)}</h1>\n<table>{meta}</table>\n{intro}\n"
            f"<h2>Contents</h2><ul>{toc}</ul>\n" + "\n".join(body) + "\n</body></html>\n")


def _table_md(t: Table) -> str:
    df = t.df
    shown = df if t.max_rows is None else df.head(t.max_rows)
    if len(shown) == 0 and len(df):
        return f"**{t.caption}**: {len(df)} rows x {len(df.columns)} columns, not shown; in " \
               f"[`tables/{t.name}.parquet`](tables/{t.name}.parquet)"
    lines = [f"**{t.caption}**", ""] if t.caption else []
    lines.append("| " + " | ".join(_md_cell(c) for c in df.columns) + " |")
    lines.append("|" + "---|" * len(df.columns))
    for rec in shown.itertuples(index=False):
        lines.append("| " + " | ".join(_md_cell(fmt(v)) for v in rec) + " |")
    lines.append("")
    note = f"{len(shown)} of {len(df)} rows shown; all in " if len(shown) < len(df) else "table: "
    lines.append(f"{note}[`tables/{t.name}.parquet`](tables/{t.name}.parquet)")
    return "\n".join(lines)


def _block_md(b: Block) -> str:
    if isinstance(b, Text):
        return b.text
    if isinstance(b, Code):
        return "```\n" + b.text + "\n```"
    if isinstance(b, Error):
        return "**Error:**\n\n```\n" + b.text + "\n```"
    if isinstance(b, Figure):
        return f"![{b.caption or b.path}]({b.path})"
    return _table_md(b)


def render_markdown(page: Page) -> str:
    out = [f"# {page.title}", "", "| | |", "|---|---|"]
    out += [f"| {_md_cell(k)} | {_md_cell(v)} |" for k, v in page.meta]
    out.append("")
    out += [_block_md(b) + "\n" for b in page.intro]
    out += ["## Contents", ""]
    out += [f"- [{s.title}](#{s.id}) — {_md_cell(s.heading_status)}" for s in page.sections]
    for s in page.sections:
        out += ["", f'<a id="{s.id}"></a>', "", f"## {s.title} — {s.heading_status}", ""]
        if s.commands:
            out += ["Reproduce:", "", "```bash", *s.commands, "```", ""]
        if s.wall_s is not None:
            out += [f"wall time {s.wall_s:.1f} s", ""]
        for b in s.blocks:
            out += [_block_md(b), ""]
    return "\n".join(out).rstrip() + "\n"


def write_tables(page: Page, out: pathlib.Path) -> list[pathlib.Path]:
    """Every table of the page to ``out/tables/<name>.parquet``; table names must be unique."""
    d = out / "tables"
    d.mkdir(parents=True, exist_ok=True)
    seen: set[str] = set()
    paths = []
    for t in page.tables():
        if t.name in seen:
            raise ValueError(f"two tables named {t.name!r}")
        seen.add(t.name)
        p = d / f"{t.name}.parquet"
        t.df.to_parquet(p, index=False)
        paths.append(p)
    return paths


# ---------------------------------------------------------------- part renderers


@dataclass
class Ctx:
    """What a part renderer knows besides the part's JSON."""

    part: str
    grid: str = "quick"  # quick | full | part defaults
    #: what the section's heading says instead of "ok" (a renderer adds e.g. a missed floor)
    flags: list[str] = field(default_factory=list)

    def table(self, stem: str, rows: Any, caption: str = "", max_rows: int | None = 60) -> Table:
        df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(rows)
        return Table(f"{self.part}__{stem}", df, caption, max_rows)


Renderer = Callable[[dict[str, Any], Ctx], list[Block]]


def short_json(v: Any) -> str:
    """JSON text with floats to 4 significant digits (for a cell)."""
    def r(x: Any) -> Any:
        if isinstance(x, float):
            return float(f"{x:.4g}")
        if isinstance(x, list):
            return [r(y) for y in x]
        if isinstance(x, dict):
            return {k: r(y) for k, y in x.items()}
        return x
    return json.dumps(r(v), default=str)


def _flat(d: dict[str, Any], prefix: str = "", depth: int = 3) -> dict[str, Any]:
    """Nested dicts -> one level with dotted keys; lists -> their JSON text (short) or a length note."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and depth > 0:
            out.update(_flat(v, key + ".", depth - 1))
        elif isinstance(v, (list, dict)):
            s = short_json(v)
            out[key] = s if len(s) <= 120 else f"[{len(v)} items]"
        else:
            out[key] = v
    return out


def _is_records(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def render_generic(data: dict[str, Any], ctx: Ctx) -> list[Block]:
    """Any part's JSON: its top-level scalars (nested dicts flattened) in one table, each list of
    records (and each dict of records) as a table of its own; ``machine`` is on the page's top."""
    blocks: list[Block] = []
    scalars: dict[str, Any] = {}
    for k, v in data.items():
        if k == "machine":
            continue
        if _is_records(v):
            blocks.append(ctx.table(k, [_flat(r, depth=2) for r in v], k, max_rows=40))
        elif isinstance(v, dict) and v and all(isinstance(x, dict) for x in v.values()) and \
                all(not isinstance(y, dict) for x in v.values() for y in x.values()):
            blocks.append(ctx.table(k, [{"key": kk, **_flat(x, depth=0)} for kk, x in v.items()], k))
        elif isinstance(v, dict):
            scalars.update(_flat(v, k + ".", depth=2))
        elif isinstance(v, list):
            if len(v) <= 20:
                scalars[k] = short_json(v)
            else:
                scalars[k] = f"[{len(v)} items]"
        else:
            scalars[k] = v
    if scalars:
        blocks.insert(0, ctx.table("values", [{"key": k, "value": fmt(v) if not isinstance(v, str) else v}
                                              for k, v in scalars.items()], "values", max_rows=80))
    return blocks


def render_vehicle_core(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    rows = []
    for s in d["fig2_segments"]:
        r = {"segment": s["segment"], "t0_s": s["t0_s"], "t1_s": s["t1_s"], "mu": s["mu"]}
        for w in ("fl", "fr", "rl", "rr"):
            r[f"lock_{w}_s"] = s.get(f"lock_time_{w}_s")
            r[f"max_slip_{w}"] = s.get(f"max_slip_{w}")
        r["all_four_lock"] = s["all_four_lock"]
        rows.append(r)
    return [Text("Fig. 2 maneuver (Tb = 3000 N m, steer 0.15 rad, mu 0.3 / 0.85 / 0.3 / 0.5) on the truth model: "
                 "wheel lock per friction segment (lock = slip > 0.99; the report: all four wheels lock on the "
                 "mu = 0.3 parts)."),
            ctx.table("fig2_segments", rows, "Fig. 2: wheel lock per segment")]


_EST_COLS = ("case", "mode", "mu_true_final", "mu_hat_final", "abs_error_final", "settling_time_s",
             "force_corr_min", "max_slip_true", "mu_std_final", "nis_mean", "diverged_any")


def render_mu_tracking(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    rows = [{k: r.get(k) for k in _EST_COLS} for r in d["records"]]
    corr = [{"case": r["case"], "mode": r["mode"], **{f"corr_{k}": v for k, v in r.get("force_corr", {}).items()}}
            for r in d["records"] if r.get("mode") == "fixed"]
    s = d.get("summary", {})
    blocks: list[Block] = [
        Text("Figs. 2/3/8, 7 and a Fig. 10-style set: the EKF and the friction identification against the truth, "
             "with the report's fixed-P identification (`fixed`), the excitation-aware mode, and the envs' robust "
             "identification (`robust`; `robust_tyre`: told the tyre model is right)."),
        ctx.table("records", rows, "final error, 5 % settling time (from the last mu change), force correlations"),
        ctx.table("force_corr_fixed", corr, "EKF force estimate vs truth: correlation per force (fixed P)"),
    ]
    if s:
        blocks.append(ctx.table("summary", [{"fig10_cases": s.get("fig10_cases"),
                                             "fig10_fixed_within_0.05": s.get("fig10_fixed_within_0.05"),
                                             "fig10_fixed_worst_settling_s": s.get("fig10_fixed_worst_settling_s")}],
                                "Fig. 10 summary (fixed P)"))
        rep = s.get("report")
        if isinstance(rep, dict):
            blocks.append(ctx.table("report_claims", [{"figure": k, "the report": v} for k, v in rep.items()],
                                    "the report's claims"))
    return blocks


def render_robustness(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    rows = []
    for r in d["records"]:
        row = {k: r.get(k) for k in ("case", "abs_error_final", "max_abs_error_settled_segments", "settling_time_s",
                                     "force_corr_min")}
        for j, e in enumerate(r.get("segment_errors", [])):
            row[f"err_segment_{j}"] = e
        row.update({f"corr_{k}": v for k, v in r.get("force_corr", {}).items()})
        rows.append(row)
    return [Text("Figs. 11-12: truth = the driver-only car with the Taurus STI tyre; estimation = the fully loaded "
                 "model and the P185/70R13 tyre set, without and with a static load sensor (`_robust`: the envs' "
                 "robust identification). Errors: max |mu-hat - mu| over the settled (second) half of each "
                 "segment. The report: " + str(d.get("report", ""))),
            ctx.table("records", rows, "mu error and force correlations per variant")]


def render_decision_params(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    br = [{"gap": k, **v} for k, v in d["brake_ratio_mu0.3"].items()]
    rep = d.get("report", {})
    return [Text(f"Fig. 17: stopping-distance prediction from mu against simulated controlled (PID/ideal) stops from "
                 f"55 mph: max |error| **{fmt(d['max_prediction_error_m'])} m** (the report: "
                 f"{fmt(rep.get('max_prediction_error_m'))} m). Brake ratio (eq. 8) 55 -> 30 mph at mu 0.3 +- 0.05 "
                 f"(the report: {rep.get('br_mu0.3_dx75')} at 75 m, {rep.get('br_mu0.3_large_gap')} at the "
                 "larger gap)."),
            ctx.table("controlled_stops", d["controlled_stops"], "predicted vs simulated stops from 55 mph"),
            ctx.table("brake_ratio", br, "brake ratio at mu 0.3 (lo / hi: mu -+ 0.05)"),
            ctx.table("stopping_distance_curves", d["stopping_distance_curves"],
                      "minimum stopping distance vs mu (bands mu +- 0.05)", max_rows=20)]


def render_stopping_distance(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    s = d["summary"]
    blocks: list[Block] = [Text("The report's braking systems as Braking-v0 rollouts (the report's estimator for the "
                                "reproduction figures; the envs' default on the library surfaces).")]
    f14 = []
    for mu, x in s["fig14"].items():
        row: dict[str, Any] = {"mu": float(mu)}
        row.update({f"{k}_m": v for k, v in x["distances_m"].items()})
        row.update({k: x[k] for k in ("pid_ekf_vs_no_abs_pct", "pid_ekf_vs_abs_pct", "pid_ekf_vs_pid_ideal_pct")})
        f14.append(row)
    blocks.append(ctx.table("fig14", f14, "Fig. 14: stopping distance from 55 mph (seed 0; % = how much shorter "
                                          "PID/EKF stops)"))
    seeds = [{"mu": float(mu), "system": name.replace("_over_seeds_m", ""), **x[name]}
             for mu, x in s["fig14"].items() for name in x if name.endswith("_over_seeds_m")]
    blocks.append(ctx.table("fig14_seeds", seeds, "Fig. 14 systems with sensor feedback over noise seeds [m]"))
    surf = [{"surface": k, **{f"{n}_m": v for n, v in x["median_distances_m"].items()},
             "shortest_first": ", ".join(x["order_shortest_first"]), "all_stable": x["all_stable"],
             "all_stopped": x["all_stopped"]} for k, x in s.get("surfaces", {}).items()]
    if surf:
        blocks.append(ctx.table("surfaces", surf, "library surfaces, 55 mph, the envs' default estimator "
                                                  "(median over seeds)"))
    sweep = [{"surface": k, **{f"{n}_mean_m": v for n, v in x["mean_over_speeds_m"].items()},
              "shortest_first": ", ".join(x["order_shortest_first"]), "all_stopped": x["all_stopped"]}
             for k, x in s.get("surfaces_sweep", {}).items()]
    if sweep:
        blocks.append(ctx.table("surfaces_sweep", sweep, "stopping distance on the surfaces, mean over the initial "
                                                         "speeds"))
    f15 = [{"system": k, **v, "peak_ax_g": v["peak_ax_mps2"] / G_MPS2, "peak_ay_g": v["peak_ay_mps2"] / G_MPS2}
           for k, v in s.get("fig15", {}).items()]
    blocks.append(ctx.table("fig15", f15, "Fig. 15: Tb 4700 N m, steer 0.15 rad, mu 0.85"))
    recs = d.get("records", [])
    f16 = [{k: r[k] for k in ("mu", "system", "setpoint_pct", "mean_ax_mps2", "mean_ay_mps2", "stable")}
           | {"mean_ax_g": r["mean_ax_mps2"] / G_MPS2, "mean_ay_g": r["mean_ay_mps2"] / G_MPS2}
           for r in recs if r.get("figure") == "fig16"]
    if f16:
        blocks.append(ctx.table("fig16", f16, "Fig. 16: set-point (% of peak slip) trade-off, mean |a| while "
                                              "v > 5 m/s"))
    f13 = s.get("fig13", {})
    blocks.append(Text(f"Fig. 13 (PID/EKF on mu 0.5): |estimated - actual| front peak slip "
                       f"{fmt(f13.get('max_abs_diff_before_last_0.5s'))} before the last 0.5 s, "
                       f"{fmt(f13.get('max_abs_diff_last_0.5s'))} in it."))
    if recs:
        blocks.append(ctx.table("records", recs, "every rollout", max_rows=0))
    learned = d.get("learned")
    if isinstance(learned, dict) and learned.get("summary"):
        blocks += _learned_braking_blocks(learned, ctx)
    elif "learned" in d:
        blocks.append(Text("Learned braking policies: section skipped (none shipped or `--no-learned`)."))
    return blocks


def _learned_braking_blocks(ld: dict[str, Any], ctx: Ctx) -> list[Block]:
    ls = ld["summary"]
    out: list[Block] = [Text("**Learned braking policies** (`learned` section, `benchmarks.learned_braking`, in "
                             "the policies' own env: the envs' default estimator, slip set-point actions): "
                             + ", ".join(f"`{k}`: `{v}`" for k, v in (ld.get("policies") or {}).items()))]
    f14 = [{"system": name, "mu": float(mu), **x} for name, cells in ls.get("fig14", {}).items()
           for mu, x in cells.items()]
    out.append(ctx.table("learned_fig14", f14, f"Fig. 14 cells, {ld.get('seeds')} noise seeds each"))
    vs = []
    for name, x in ls.get("vs_pid_ekf", {}).items():
        row: dict[str, Any] = {"system": name}
        for j, v in enumerate(x.get("fig14_pct", [])):
            row[f"fig14_cell{j}_vs_pid_ekf_pct"] = v
        row["sweep_mean_vs_pid_ekf_pct"] = x.get("sweep_mean_pct")
        row["all_stable"] = x.get("all_stable")
        row.update({f"goal_{k}": v for k, v in x.get("goals", {}).items()})
        vs.append(row)
    out.append(ctx.table("learned_vs_pid_ekf", vs, "stopping distance relative to PID/EKF (%; negative = shorter); "
                                                   "goals: " + json.dumps(ls.get("goals", {}))))
    ood = [{"case": case, "system": name, **x} for case, rows in ls.get("ood", {}).items() for name, x in rows.items()]
    if ood:
        out.append(ctx.table("learned_ood", ood, "held-out conditions (mean stopping distance)"))
    return out


def render_following(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    blocks: list[Block] = [Text(f"Following-v0, the estimator-in-the-loop safety benchmark: {d.get('n_records')} "
                                f"episodes (seeds {d.get('seeds')}); one record per scenario x surface x agent x "
                                "obs mode x seed.")]
    blocks.append(ctx.table("summary_agent_mode", d["summary_agent_mode"], "summary per agent x obs mode"))
    blocks.append(ctx.table("cost_of_estimation", d["cost_of_estimation"],
                            "cost of estimation: mode minus oracle (collision rate, mean impact speed)"))
    checks = d.get("checks", {})
    flat = [{"check": k, "value": short_json(v) if isinstance(v, (list, dict)) else fmt(v)}
            for k, v in checks.items() if not k.endswith("_misses") and k != "low_mu_estimated_vs_assumed"]
    blocks.append(ctx.table("checks", flat, "checks (BrakeRatioLogic on the feasible cases)"))
    low = [{"agent": a, **{k: v for k, v in x.items() if k != "per_scenario"}}
           for a, x in checks.get("low_mu_estimated_vs_assumed", {}).items()]
    if low:
        blocks.append(ctx.table("checks_low_mu", low, "mu <= 0.5: estimated vs assumed mu (collision rate, impact "
                                                      "speed)"))
    misses = [{"check": k, **m} for k, v in checks.items() if k.endswith("_misses") for m in v]
    if misses:
        blocks.append(ctx.table("feasible_misses", misses, "feasible cases BrakeRatioLogic did not avoid"))
    if d.get("learned_checks"):
        lc = [{"policy@obs": k, "goal_met": v.get("goal_met"),
               **{f"{split}.{key}": v[split].get(key) for split in v if isinstance(v[split], dict)
                  for key in ("n", "feasible_collisions", "n_feasible", "mean_speed_mps", "rms_jerk_mps3")}}
              for k, v in d["learned_checks"].items()]
        blocks.append(ctx.table("learned_checks", lc, "learned following policies vs BrakeRatioLogic (same obs mode)"))
    fb = [{k: (short_json(v) if isinstance(v, list) else v) for k, v in r.items() if k != "series"}
          for r in d.get("fig17b", [])]
    if fb:
        blocks.append(ctx.table("fig17b", fb, "Fig. 17b as rollouts: a straight-line stop from 55 mph closing on "
                                              "30 mph, mu 0.3"))
    blocks.append(ctx.table("feasibility", d.get("feasibility", []), "physical-feasibility reference per case"))
    blocks.append(ctx.table("summary_agent_mode_surface", d.get("summary_agent_mode_surface", []),
                            "summary per agent x obs mode x surface", max_rows=40))
    blocks.append(ctx.table("records", d.get("records", []), "every episode", max_rows=0))
    return blocks


_CAL_KEYS = ("n_runs", "n_samples", "coverage_90", "confidently_wrong_fraction", "dangerously_high_fraction",
             "mismatch_flag_fraction", "median_interval_width_matched", "mean_abs_error_matched")


def render_mu_calibration(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    ests = [e for e in ("before", "robust_tyre", "after", "after_holdout") if isinstance(d.get(e), dict)]
    summ = [{"estimator": e, **{k: d[e].get(k) for k in _CAL_KEYS}} for e in ests]
    goals = [{"metric": k, "goal": g, **{e: ("met" if d[e]["goals"][k]["met"] else "MISSED") for e in ests}}
             for k, g in d.get("goals", {}).items()]
    groups = [{"estimator": e, "group": grp.replace("by_", ""), "value": name, **x}
              for e in ests for grp in ("by_maneuver", "by_mismatch", "by_surface")
              for name, x in d[e].get(grp, {}).items()]
    recs = [{"estimator": e, **r} for e, rs in d.get("records", {}).items() for r in rs]
    blocks: list[Block] = [
        Text(f"Is the friction estimate's stated uncertainty honest? {d.get('n_runs')} seeded random stops "
             f"(seed {d.get('seed')}) on `{d.get('vehicle')}`; estimators: " +
             "; ".join(f"`{k}`: {json.dumps(v)}" for k, v in d.get("estimators", {}).items())),
        ctx.table("summary", summ, "calibration per estimator"),
        ctx.table("goals", goals, "goals"),
        ctx.table("by_group", groups, "by maneuver, mismatch and surface", max_rows=30),
    ]
    if recs:
        blocks.append(ctx.table("records", recs, "every run x estimator", max_rows=0))
    return blocks


#: the throughput figures: (key, label, floor key, goal key, higher is better)
_THROUGHPUT = (
    ("truth_realtime_factor", "truth simulation, Fig. 2 maneuver [x real time]", "floor_truth_realtime_factor",
     "goal_truth_realtime_factor", True),
    ("commonroad_realtime_factor", "CommonRoad multi-body model, straight braking [x real time]", None, None, True),
    ("truth_over_commonroad_same_maneuver", "truth / CommonRoad on the same maneuver", None, None, True),
    ("estimator_us_per_sample", "estimator sample (EKF + 13 hypotheses) [us]", "floor_estimator_us_per_sample",
     "goal_estimator_us_per_sample", False),
    ("report_flop_at_machine_peak_us", "the report's 139 K FLOP at this machine's 1-thread peak [us]", None, None,
     False),
    ("offline_one_hour_40hz_s", "one hour of 40 Hz log offline [s]", "floor_offline_one_hour_s", None, False),
    ("braking_env_steps_per_s", "Braking-v0 single env [steps/s]", "floor_braking_env_steps_per_s",
     "goal_braking_env_steps_per_s", True),
    ("vector_env_steps_per_s", "Braking-v0 native vector env N=256 [steps/s]", "floor_vector_env_steps_per_s", None,
     True),
    ("vector_over_compiled_per_car_step", "vector env / compiled stack step per car step",
     "floor_vector_over_compiled_per_car_step", None, False),
    ("following_env_steps_per_s", "Following-v0 single env [steps/s]", "floor_following_env_steps_per_s", None, True),
    ("following_vector_env_steps_per_s", "Following-v0 native vector env N=256 [steps/s]", None, None, True),
    ("highway_fast_steps_per_s", "highway-env highway-fast-v0 [steps/s]", None, None, True),
    ("highway_friction_steps_per_s", "friction_env/Highway-v0 [steps/s]", None, None, True),
    ("highway_friction_over_highway_fast", "Highway-v0 / highway-fast-v0 (interleaved)",
     "floor_highway_friction_over_highway_fast", None, True),
    ("highway_friction_over_highway_fast_lo90", "  its 90 % interval: lower end (floor met with confidence?)",
     "floor_highway_friction_over_highway_fast", None, True),
    ("highway_friction_over_highway_fast_hi90", "  its 90 % bootstrap interval: upper end", None, None, True),
)


#: the heading's prefix of a section with rows below their floor
FLOOR_MISSED = "floor missed on this machine"


def _measured(label: str, value: Any) -> str:
    """A row's label and value for a heading: "Braking-v0 single env 8123 steps/s"."""
    m = re.fullmatch(r"\s*(.*?)\s*\[(.+)\]\s*", label)
    name, unit = (m.group(1), m.group(2)) if m else (label.strip(), "")
    return f"{name} {fmt(value)}{' ' + unit if unit else ''}"


def render_throughput(d: dict[str, Any], ctx: Ctx) -> list[Block]:
    rows = []
    known = set()
    missed = []
    parent = ""
    for key, label, fk, gk, up in _THROUGHPUT:
        if key not in d:
            continue
        known.update({key, fk, gk})
        v, fl, go = d.get(key), d.get(fk) if fk else None, d.get(gk) if gk else None
        met = None if fl is None or v is None else (v >= fl if up else v <= fl)
        rows.append({"metric": label, "key": key, "value": v, "floor": fl, "goal": go, "floor_met": met})
        if not label.startswith(" "):
            parent = label
        if met is False:
            what = _measured(label, v) if not label.startswith(" ") else \
                f"{_measured(parent, v)} ({label.strip()})"
            missed.append(f"{what} < floor {fmt(fl)}" if up else f"{what} > floor {fmt(fl)}")
    if missed:
        ctx.flags.append(f"{FLOOR_MISSED}: " + "; ".join(missed))
    intro = "Throughput on this machine (one core per measurement)."
    if missed:
        intro += (f" **{len(missed)} of {sum(r['floor'] is not None for r in rows)} figures with a floor miss it "
                  "here** (`floor_met` no). The floors are set for the project's 2-core machine: on a loaded or "
                  "slower one a miss alone does not tell a slower machine from slower code; "
                  "`python -m benchmarks.compare_timing A B` compares two commits on one machine.")
    blocks: list[Block] = [Text(intro), ctx.table("figures", rows, "throughput figures")]
    rest = {k: v for k, v in d.items() if k not in known and k != "machine"}
    blocks.append(ctx.table("other", [{"key": k, "value": v if isinstance(v, str) else fmt(v)}
                                      for k, v in _flat(rest, depth=2).items()], "every other throughput value",
                            max_rows=80))
    return blocks
