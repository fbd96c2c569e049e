"""The report renderers (ltplan.report): GFM tables that render, an HTML table of contents, and
findings rendered as sentences and check tables (no raw JSON, no long floats)."""

from __future__ import annotations

import re

import pytest

from ltplan.experiments.findings import finding
from ltplan.report import Block, to_html, to_markdown
from ltplan.report.content import _findings_blocks

markdown_it = pytest.importorskip("markdown_it", reason="markdown-it-py (test extra) renders the Markdown")


def render_gfm(text: str) -> str:
    return markdown_it.MarkdownIt("commonmark").enable("table").render(text)


def blocks_with_pipes() -> list[Block]:
    return [Block("h1", "Title"),
            Block("h2", "First"),
            Block("table", headers=["run", "peak |a_y| [g]", "peak |r| [deg/s]"],
                  rows=[["a", "0.30", "12.5"], ["b|c", "0.31", "13.0"]]),
            Block("h3", "Sub |x|"),
            Block("p", "Text with |alpha|/alpha0 = 0.85."),
            Block("h2", "Second"),
            Block("table", headers=["check", "measured"], rows=[["x", "line\nbreak"]])]


def test_markdown_tables_render_with_escaped_pipes():
    md = to_markdown(blocks_with_pipes())
    html = render_gfm(md)
    assert html.count("<table>") == 2
    assert "<th>peak |a_y| [g]</th>" in html and "<td>b|c</td>" in html
    # every header cell and every row kept its column count
    assert html.count("<th>") == 5 and html.count("<td>") == 8


def test_html_has_a_table_of_contents_linking_every_section():
    page = to_html(blocks_with_pipes(), base=None)
    nav = re.search(r'<nav id="contents">(.*?)</nav>', page, re.S).group(1)
    links = re.findall(r'href="#([^"]+)"', nav)
    ids = re.findall(r'<h[23] id="([^"]+)"', page)
    assert links == ids and len(ids) == 3
    assert page.index("<nav") > page.index("<h1")  # after the title


def test_findings_render_as_sentences_and_check_tables():
    numbers = {lab: dict(max_yaw_rate_difference_rel=v) for lab, v in (("particle", 0.3000000029999459),
                                                                       ("kinematic", 0.1234567890123))}
    f = finding(2, numbers)
    md = to_markdown(_findings_blocks([f]))
    assert "Finding 2: NOT REPRODUCED" in md
    assert "| 0.30 | >= 0.25 | +0.05 | yes |" in md   # each check in its own rounding
    assert "0.12 against >= 0.25 (margin -0.13): missed" in md
    assert not re.search(r"\d\.\d{6,}", md), "long floats in the report"
    assert "{" not in md  # no raw JSON
    assert render_gfm(md).count("<table>") == 2  # the findings table and the check table
