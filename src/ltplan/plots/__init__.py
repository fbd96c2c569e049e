"""Figures of the paper's experiments (PNG files).

Each module keeps its data preparation (which signals, in which units, with which labels) apart
from its drawing code. Importing this package selects matplotlib's non-interactive ``Agg``
backend, so plots can be written on machines without a display (servers, CI).
"""

import matplotlib

matplotlib.use("Agg")

from .validation import plot_sine_steer, sine_steer_panels  # noqa: E402

__all__ = ["plot_sine_steer", "sine_steer_panels"]
