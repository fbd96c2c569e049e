"""The report's document model and its two renderers.

A report is a list of :class:`Block` (headings, paragraphs, tables, figures), rendered to
GitHub-flavoured Markdown (:func:`to_markdown`; ``|`` escaped in table cells) and to one
self-contained HTML page with a table of contents (:func:`to_html`; figures embedded as base64
PNG), so the two never disagree.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Block:
    kind: str            # "h1" | "h2" | "h3" | "p" | "table" | "figure" | "pre" | "link"
    text: str = ""
    rows: list | None = None
    headers: list | None = None
    path: str = ""


def _md_cell(x) -> str:
    """A GFM table cell: ``|`` escaped, line breaks joined."""
    return " ".join(str(x).split()).replace("|", "\\|")


def to_markdown(blocks: list[Block]) -> str:
    """GitHub-flavoured Markdown (tables need the GFM table extension)."""
    out = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            out.append("#" * int(b.kind[1]) + " " + b.text)
        elif b.kind == "p":
            out.append(b.text)
        elif b.kind == "pre":
            out.append("```\n" + b.text + "\n```")
        elif b.kind == "table":
            out.append("| " + " | ".join(_md_cell(h) for h in b.headers) + " |\n|" + "---|" * len(b.headers) + "\n"
                       + "\n".join("| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows))
        elif b.kind == "figure":
            out.append(f"![{b.text}]({Path(b.path).name})\n\n*{b.text}*")
        elif b.kind == "link":
            out.append(f"[{b.text}]({Path(b.path).name})")
    return "\n\n".join(out) + "\n"


def _slug(text: str, taken: set[str]) -> str:
    base = "-".join("".join(c if c.isalnum() else " " for c in text.lower()).split())[:60] or "section"
    slug, k = base, 2
    while slug in taken:
        slug, k = f"{base}-{k}", k + 1
    taken.add(slug)
    return slug


def to_html(blocks: list[Block], base: Path) -> str:
    """A self-contained HTML page (figures embedded as base64 PNG) with a table of contents of
    the h2 and h3 headings after the title."""
    body, toc, taken = [], [], set()
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            anchor = _slug(b.text, taken)
            body.append(f'<{b.kind} id="{anchor}">{html.escape(b.text)}</{b.kind}>')
            if b.kind != "h1":
                toc.append((b.kind, anchor, b.text))
        elif b.kind == "p":
            body.append(f"<p>{html.escape(b.text)}</p>")
        elif b.kind == "pre":
            body.append(f"<pre>{html.escape(b.text)}</pre>")
        elif b.kind == "table":
            head = "".join(f"<th>{html.escape(str(h))}</th>" for h in b.headers)
            rows = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in b.rows)
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif b.kind == "link":
            body.append(f'<p><a href="{html.escape(Path(b.path).name)}">{html.escape(b.text)}</a></p>')
        elif b.kind == "figure":
            data = base64.b64encode((base / Path(b.path).name).read_bytes()).decode()
            body.append(f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(b.text)}">'
                        f"<figcaption>{html.escape(b.text)}</figcaption></figure>")
    sections: list[tuple[str, str, list]] = []  # (anchor, text, [(anchor, text) of its h3])
    for kind, anchor, text in toc:
        if kind == "h2" or not sections:
            sections.append((anchor, text, []))
        else:
            sections[-1][2].append((anchor, text))
    items = []
    for anchor, text, subs in sections:
        inner = "".join(f'<li><a href="#{a}">{html.escape(t)}</a></li>' for a, t in subs)
        items.append(f'<li><a href="#{anchor}">{html.escape(text)}</a>' + (f"<ul>{inner}</ul>" if inner else "")
                     + "</li>")
    nav = '<nav id="contents"><h2>Contents</h2><ul>' + "".join(items) + "</ul></nav>"
    first = 1 if body and body[0].startswith("<h1") else 0
    body.insert(first, nav)
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #bbb;padding:3px 6px}"
             "th{background:#eee}img{max-width:100%}pre{background:#f6f6f6;padding:.5em;font-size:80%;overflow:auto}"
             "nav{background:#f6f6f6;padding:.2em 1em;margin:1em 0}nav h2{font-size:110%}")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>ltplan paper reproduction</title>"
            f"<style>{style}</style></head><body>" + "\n".join(body) + "</body></html>\n")
