"""The run viewer: ``ltplan view RUN...`` writes one self-contained HTML page (and optionally a
GIF/MP4) that animates one or more runs on a shared time slider.

Modules: :mod:`.data` (runs from CSVs and plan side files), :mod:`.assets` (the page's script
and style), :mod:`.html` (the page), :mod:`.video` (matplotlib animation), :mod:`.command`
(the ``view`` subcommand), :mod:`.paper` (the viewers linked from ``ltplan paper``'s report).

``write_viewer`` (:func:`ltplan.viewer.html.write_viewer`) is imported on first use, so that
importing :mod:`.command` for the CLI's parser stays cheap.
"""

__all__ = ["write_viewer"]


def __getattr__(name: str):
    if name == "write_viewer":
        from .html import write_viewer

        return write_viewer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
