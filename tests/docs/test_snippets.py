"""Every fenced ``python`` block of README.md and docs/*.md runs as written.

The blocks of one file run in order in one namespace (a later block may use an earlier one's
names), in a temporary working directory. A block that is not meant to run (a schematic, an
outline with ``...``) is preceded by the line ``<!-- not-run: <reason> -->``; the reason is
required."""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```", flags=re.S | re.M)
NOT_RUN = re.compile(r"<!--\s*not-run:\s*(.*?)\s*-->\s*$")


def blocks(path: pathlib.Path) -> list[tuple[int, str, str | None]]:
    """(line, code, not-run reason or None) of each python block."""
    text = path.read_text()
    out = []
    for m in FENCE.finditer(text):
        before = text[:m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        nr = NOT_RUN.search(before)
        out.append((text[:m.start()].count("\n") + 1, m.group(1), nr.group(1) if nr else None))
    return out


def test_not_run_markers_give_a_reason():
    for p in DOCS:
        for line, _, reason in blocks(p):
            assert reason is None or reason.strip(), f"{p.name}:{line}: a not-run marker needs a reason"


def test_readme_has_runnable_blocks():
    assert sum(r is None for _, _, r in blocks(ROOT / "README.md")) >= 3


@pytest.mark.parametrize("path", [p for p in DOCS if any(r is None for _, _, r in blocks(p))],
                         ids=lambda p: p.name)
def test_doc_snippets_run(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "__snippet__"}
    ran = 0
    for line, code, reason in blocks(path):
        if reason is not None:
            continue
        exec(compile(code, f"{path.name}:{line}", "exec"), ns)  # noqa: S102 - our own docs, the point of the test
        ran += 1
    assert ran
