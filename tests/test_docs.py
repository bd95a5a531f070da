"""Every Python block of the README and the documentation runs as written, and the README's
reproduction table is what the code computes.

The fenced ``python`` blocks of a page run in order, in one namespace (a page is read top to
bottom, as a session), in a temporary working folder. Shell blocks are not run. A block that
needs something the tests cannot give it (a network peer) is skipped by a line
``<!-- docs-test: skip (why) -->`` just above its fence; a page whose blocks take seconds is
marked slow by a line ``<!-- docs-test: slow -->`` anywhere in it.
"""

import json
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
#: Folders of docs/ that the build generates (never committed, never read here).
GENERATED = {"_build", "_generated", "tutorials_gallery"}

SKIP = re.compile(r"<!--\s*docs-test:\s*skip\b")
SLOW = re.compile(r"<!--\s*docs-test:\s*slow\s*-->")
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>```+|~~~+)\s*(?P<info>[^\n`]*)$")


def pages():
    """README.md and every Markdown page of docs/ that is not generated."""
    found = [ROOT / "README.md"]
    found += sorted(p for p in DOCS.rglob("*.md") if not GENERATED & set(p.relative_to(DOCS).parts))
    return found


def python_blocks(text):
    """``[(line number, code, skipped)]`` for each fenced ``python`` block of a Markdown text."""
    lines = text.split("\n")
    blocks, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, info, start = m.group("fence"), m.group("info").strip(), i
        body = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i][len(m.group("indent")):])
            i += 1
        i += 1
        language = info.split()[0] if info else ""
        if language in ("python", "py", "python3"):
            skipped = start > 0 and bool(SKIP.search(lines[start - 1]))
            blocks.append((start + 1, "\n".join(body), skipped))
    return blocks


def _param(page):
    rel = page.relative_to(ROOT)
    marks = [pytest.mark.slow] if SLOW.search(page.read_text()) else []
    return pytest.param(page, id=str(rel), marks=marks)


def test_the_block_reader_finds_blocks_and_markers():
    text = "\n".join(["# t", "```python", "a = 1", "```", "<!-- docs-test: skip (needs a peer) -->",
                      "```python", "b = 2", "```", "```bash", "echo no", "```", "~~~python", "c = 3",
                      "~~~"])
    found = python_blocks(text)
    assert [(code, skipped) for _, code, skipped in found] == [("a = 1", False), ("b = 2", True), ("c = 3", False)]
    assert [line for line, _, _ in found] == [2, 6, 12]


@pytest.mark.parametrize("page", [_param(p) for p in pages() if python_blocks(p.read_text())])
def test_every_python_block_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace = {"__name__": "__docs__"}
    for line, code, skipped in python_blocks(page.read_text()):
        if skipped:
            continue
        try:
            exec(compile(code, f"{page.relative_to(ROOT)}:{line}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{page.relative_to(ROOT)}, the block at line {line} fails: {exc!r}") from exc


# -- the README's reproduction table --------------------------------------------------------------

TABLE = re.compile(r"<!-- paper-table:[^\n]*-->\n(?P<table>.*?)\n<!-- /paper-table -->", re.S)


def readme_table():
    m = TABLE.search((ROOT / "README.md").read_text())
    assert m, "README.md has no table between <!-- paper-table: ... --> and <!-- /paper-table -->"
    return m.group("table").strip()


def test_the_readme_table_is_the_formatter_s_and_names_the_four_runs():
    from auvtrack.apps.paper_table import paper_table

    table = readme_table()
    rows = table.split("\n")[2:]
    assert [tuple(r.split(" | ")[:2]) for r in rows] == [("| line", "ANITSMC"), ("| line", "APISM"),
                                                         ("| helix", "ANITSMC"), ("| helix", "APISM")]
    # a record set built from the README's own numbers formats back to the same header
    assert paper_table(_records_like(rows)).split("\n")[0] == table.split("\n")[0]


def _records_like(rows):
    records = []
    for row in rows:
        cells = [c.strip() for c in row.strip("| ").split(" | ")]
        records.append({"scenario": cells[0], "controller": cells[1].lower(), "variant": "paper"})
    return records


@pytest.mark.skipif(not (ROOT / "results" / "metrics.json").exists(),
                    reason="results/metrics.json not written yet (auvtrack reproduce writes it)")
def test_the_readme_table_is_what_results_hold():
    from auvtrack.apps.paper_table import load_records, paper_table

    records = load_records(ROOT / "results" / "metrics.json")
    assert readme_table() == paper_table(records), (
        "README.md's table differs from results/metrics.json's: paste the output of "
        "`python -m auvtrack.apps.paper_table results/metrics.json` between its markers")


@pytest.mark.slow
def test_the_readme_table_is_what_the_four_paper_runs_compute(tmp_path):
    from auvtrack.apps.paper_table import paper_table
    from auvtrack.apps.reproduce import reproduce

    records = reproduce(out=tmp_path, extras=False, workers=1, stream=open(os.devnull, "w"))
    assert json.loads((tmp_path / "metrics.json").read_text()) == records
    assert readme_table() == paper_table(records), (
        "README.md's table is not what the four paper runs compute now: paste the output of "
        "`python -m auvtrack.apps.paper_table results/metrics.json` between its markers")
