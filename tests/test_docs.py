"""docs/model.md: every citation of it in code, tests, README and benchmarks resolves, nothing
cites a document outside the repository, its tables render, and its stated defaults are the code's."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ltplan.config import Weights
from ltplan.tires import SMOOTH_MAX_DEVIATION

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "model.md"
CITING = [ROOT / "README.md", *sorted((ROOT / "src").rglob("*.py")), *sorted((ROOT / "src").rglob("*.toml")),
          *sorted((ROOT / "tests").rglob("*.py")), *sorted((ROOT / "benchmarks").rglob("*.py")),
          *sorted((ROOT / "benchmarks").rglob("*.md"))]
#: Citations of documents that are not in the repository.
OUTSIDE = re.compile(r"vehicles\.md|experiments\.md|models\.md|spec section|spec fix|spec F\d| \(spec[):]|"
                     r"spec experiments|spec vehicles|spec Experiment|design sketch")


def doc_text() -> str:
    return DOC.read_text(encoding="utf-8")


def section_numbers(text: str) -> set[str]:
    return set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?) ", text, re.MULTILINE))


def cited(pattern: str) -> list[tuple[str, int, str]]:
    hits = []
    for path in CITING:
        if path.name == Path(__file__).name:
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            hits += [(f"{path.relative_to(ROOT)}:{n}", n, m) for m in re.findall(pattern, line)]
    return hits


def test_no_citation_outside_the_repository():
    bad = [f"{path.relative_to(ROOT)}:{n}: {line.strip()}" for path in CITING if path.name != Path(__file__).name
           for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if OUTSIDE.search(line)]
    assert not bad, "\n".join(bad)


def test_cited_sections_exist():
    sections = section_numbers(doc_text())
    hits = cited(r"docs/model\.md``? §(\d+(?:\.\d+)?)")
    assert hits, "nothing cites docs/model.md by section"
    missing = [f"{where}: §{num}" for where, _, num in hits if num not in sections]
    assert not missing, "\n".join(missing)


def test_every_fix_label_is_defined():
    text = doc_text()
    labels = {int(m) for _, _, m in cited(r"\bF(\d{1,2})\b")}
    assert labels, "no F-label cited anywhere"
    assert labels <= set(range(1, 13)), sorted(labels)
    for k in range(1, 13):
        assert f'<a id="f{k}"></a>**F{k}**' in text, f"F{k} has no row in section 4"


def test_internal_links_resolve():
    text = doc_text()
    ids = set(re.findall(r'<a id="([^"]+)"></a>', text))
    links = set(re.findall(r"\]\(#([^)]+)\)", text))
    assert links and not links - ids, sorted(links - ids)


def test_table_rows_match_their_header():
    """A '|' inside a cell (even in a code span) splits it in GFM: no row may have extra cells."""
    lines, in_code = [], False
    for line in doc_text().splitlines() + [""]:
        in_code ^= line.startswith("```")
        lines.append("" if in_code or line.startswith("```") else line)
    rows = [line for line in lines if line.startswith("|")]
    tables, current = [], []
    for line in lines:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    assert len(tables) >= 10 and rows
    for table in tables:
        assert re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", table[1]), table[:2]
        n = table[0].count("|")
        bad = [row for row in table if row.count("|") != n]
        assert not bad, bad


def _weights_row(text: str, name: str) -> list[float]:
    row = next(line for line in text.splitlines() if line.startswith(f"| `{name}` (`{name.lower()}`) |"))
    return [float(v) for v in row.split("|")[3].split(",")]


def test_documented_defaults_are_the_code_defaults():
    text, w = doc_text(), Weights()
    assert _weights_row(text, "Q") == list(w.q)
    assert _weights_row(text, "R") == list(w.r)
    assert _weights_row(text, "S") == list(w.s)
    assert _weights_row(text, "T") == [w.t]
    assert f"{100 * SMOOTH_MAX_DEVIATION:.2f} % of `F_peak`" in text


@pytest.mark.parametrize("fix", range(1, 13))
def test_each_fix_states_paper_code_and_reason(fix):
    row = next(line for line in doc_text().splitlines() if f'<a id="f{fix}"></a>' in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == 4 and all(len(c) > 20 for c in cells[1:]), cells
