"""The run viewer: ``ltplan view RUN...`` writes one self-contained HTML page (and optionally a
GIF/MP4) that animates one or more runs on a shared time slider.

Modules: :mod:`.data` (runs from CSVs and plan side files), :mod:`.assets` (the page's script
and style), :mod:`.html` (the page), :mod:`.video` (matplotlib animation), :mod:`.command`
(the ``view`` subcommand), :mod:`.paper` (the viewers linked from ``ltplan paper``'s report).
"""

from .html import write_viewer

__all__ = ["write_viewer"]
