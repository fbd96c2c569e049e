"""The viewer page: one self-contained HTML file (style, script and data inlined; works offline).

:func:`build_html` embeds the data of :func:`ltplan.viewer.data.page_data` as JSON in
``<script type="application/json" id="ltplan-data">`` and the script of
:mod:`ltplan.viewer.assets`; :func:`write_viewer` reads runs and writes the page in one call.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Sequence

from .assets import CSS, JS
from .data import load_runs, page_data

__all__ = ["build_html", "embed_json", "write_viewer", "DATA_ID"]

#: id of the script element holding the page's data.
DATA_ID = "ltplan-data"


def embed_json(data: dict) -> str:
    """``data`` as compact JSON safe inside a ``<script>`` element (no ``</`` or ``<!--``)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def build_html(data: dict) -> str:
    """The page for ``data`` (a :func:`page_data` structure)."""
    title = html.escape(data.get("title", "ltplan run viewer"))
    speeds = "".join(f'<option value="{v}"{" selected" if v == 1 else ""}>{v:g}x</option>'
                     for v in (0.1, 0.25, 0.5, 1, 2, 4, 8))
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{title}</title><style>{CSS}</style>"
        # errors are collected from the start, for the browser tests and for the curious
        "<script>window.ltplanErrors=[];window.addEventListener('error',function(e){"
        "window.ltplanErrors.push(String(e.message||e));});</script>"
        "</head><body>"
        "<h1 id='title'></h1><div id='legend'></div>"
        "<div id='controls'><button id='play' type='button'>play</button>"
        "<input id='slider' type='range' aria-label='time'>"
        "<span id='time'></span>"
        f"<label>speed <select id='speed'>{speeds}</select></label>"
        "<label><input id='follow' type='checkbox' checked> follow</label>"
        "<label><input id='plans' type='checkbox' checked> plans</label>"
        "<label><input id='trails' type='checkbox' checked> trails</label>"
        "<button id='fit' type='button'>fit all</button></div>"
        "<canvas id='map'></canvas><div id='plots'></div><div id='foot'></div>"
        f"<script type='application/json' id='{DATA_ID}'>{embed_json(data)}</script>"
        f"<script>{JS}</script>"
        "</body></html>\n")


def write_viewer(runs: Sequence[str | Path], out: str | Path, names: Sequence[str] | None = None,
                 title: str = "") -> Path:
    """Write the viewer of run CSVs / folders ``runs`` to ``out`` (``.html``) and return its path.

    ``names``: legend names, one per run CSV (default: the CSV file stems). Runs on different
    roads, or unreadable runs, raise a one-line :class:`ltplan.errors.InputError`.
    """
    data = page_data(load_runs(runs, names), title)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(build_html(data), encoding="utf-8")
    return out
