"""The report's rendering: blocks (text, commands, tables, figures, errors) in sections -> one HTML
page (plain HTML, inline CSS, no scripts, images by relative path), the same content as Markdown,
and every table as a Parquet file (``tables/<name>.parquet``, via pandas + pyarrow).

Also the generic renderer used for a part without one of its own (its JSON's scalars and lists of
records as tables), so that a new benchmark shows up without code here; the per-part renderers (a
part's JSON -> blocks) are :mod:`benchmarks.harness.report_sections` (importable from here too)."""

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


#: the per-part renderers, in :mod:`benchmarks.harness.report_sections` (importable from here)
SECTION_NAMES = ("FLOOR_MISSED", "render_decision_params", "render_following", "render_mu_calibration",
                 "render_mu_tracking", "render_robustness", "render_stopping_distance", "render_throughput",
                 "render_vehicle_core")


def __getattr__(name: str) -> Any:
    if name in SECTION_NAMES:
        from benchmarks.harness import report_sections

        return getattr(report_sections, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
