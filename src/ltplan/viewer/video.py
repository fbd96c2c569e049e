"""The viewer's animation as a video file, with matplotlib's animation writers.

``.gif``: :class:`matplotlib.animation.PillowWriter` (no system tools needed; frames kept as
palette images while the animation is drawn). ``.mp4``:
:class:`matplotlib.animation.FFMpegWriter`, which needs ``ffmpeg`` on the PATH; without it the
request is refused with a one-line :class:`ltplan.errors.InputError`.

Each frame shows what the page shows at one time: the map around the egos (road, trails, the
plan made at that step, ego and obstacle footprints) and up to four time plots with a cursor.
Frames are the logged times of the runs (every ``every``-th), played at ``fps`` frames per
second (10 fps and every step of 0.1 s is real time).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["render_video", "VIDEO_SUFFIXES", "check_video_path"]

VIDEO_SUFFIXES = (".gif", ".mp4")
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f",
          "#bcbd22")
#: Plots in the video, in order of preference (the first four that some run has).
VIDEO_CHANNELS = ("speed", "y_e", "yaw_rate", "lat_acc", "steer", "friction")
#: Width of the map window around the egos [m].
MAP_WINDOW_M = 90.0


def _gif_writer(fps: float):
    """matplotlib's PillowWriter, keeping each frame as a 256-colour palette image (1 byte per
    pixel, as the GIF will hold it) instead of RGB: a third of the memory for long runs."""
    from matplotlib import animation

    class PaletteGifWriter(animation.PillowWriter):
        def grab_frame(self, **savefig_kwargs):
            super().grab_frame(**savefig_kwargs)
            frames = getattr(self, "_frames", None)
            if frames and frames[-1].mode == "RGB":
                frames[-1] = frames[-1].quantize(colors=256)

    return PaletteGifWriter(fps=fps)


def check_video_path(path: str | Path, option: str = "--video") -> Path:
    """``path`` if it ends in .gif, or .mp4 with ffmpeg available; else a one-line InputError."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError("", option, "must end in .gif or .mp4", str(path))
    if suffix == ".mp4":
        from matplotlib import animation

        if not animation.FFMpegWriter.isAvailable():
            raise InputError("", option, "writing MP4 needs ffmpeg, which is not installed (not on PATH); "
                             "install ffmpeg or write a .gif", str(path))
    return path


def _arr(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _box(x: float, y: float, h: float, length: float, width: float) -> np.ndarray:
    c, s = math.cos(h), math.sin(h)
    local = 0.5 * np.array([[length, -width], [length, width], [-length, width], [-length, -width]])
    return np.column_stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]])


def _pose(t_run: np.ndarray, x: np.ndarray, y: np.ndarray, h: np.ndarray, t: float) -> tuple[int, float, float, float]:
    """Step index at or before ``t`` and the pose interpolated linearly in time."""
    i = int(np.clip(np.searchsorted(t_run, t + 1e-9, side="right") - 1, 0, len(t_run) - 1))
    if i >= len(t_run) - 1 or t <= t_run[i]:
        return i, x[i], y[i], h[i]
    f = min(1.0, (t - t_run[i]) / (t_run[i + 1] - t_run[i]))
    dh = math.atan2(math.sin(h[i + 1] - h[i]), math.cos(h[i + 1] - h[i]))
    return i, x[i] + f * (x[i + 1] - x[i]), y[i] + f * (y[i + 1] - y[i]), h[i] + f * dh


def render_video(data: dict, path: str | Path, fps: float = 10.0, every: int = 1, dpi: int = 90) -> Path:
    """Write the animation of ``data`` (:func:`ltplan.viewer.data.page_data`) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.patches import Polygon

    path = check_video_path(path)
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError("", "--fps", "must be a positive number", fps)
    if every < 1:
        raise InputError("", "--every", "must be a positive integer", every)
    runs = [dict(r, _t=_arr(r["t"]), _x=_arr(r["x"]), _y=_arr(r["y"]), _h=_arr(r["heading"]),
                 _c=COLORS[k % len(COLORS)]) for k, r in enumerate(data["runs"])]
    times = np.unique(np.concatenate([r["_t"] for r in runs]))[::every]
    chans = [c for key in VIDEO_CHANNELS for c in data["channels"] if c["key"] == key][:4]

    fig = plt.figure(figsize=(10, 4.2 + 1.6 * math.ceil(len(chans) / 2)))
    grid = fig.add_gridspec(1 + math.ceil(len(chans) / 2), 2, height_ratios=[2.4] + [1] * math.ceil(len(chans) / 2))
    ax = fig.add_subplot(grid[0, :])
    road = data["road"]
    if "left" in road and "right" in road:
        lx, ly, rx, ry = (_arr(v) for v in (*road["left"], *road["right"]))
        ax.fill(np.concatenate([lx, rx[::-1]]), np.concatenate([ly, ry[::-1]]), color="#e4e4e4", zorder=0)
        ax.plot(lx, ly, color="#444", lw=1.2)
        ax.plot(rx, ry, color="#444", lw=1.2)
    ax.plot(_arr(road["centre"][0]), _arr(road["centre"][1]), color="#999", lw=0.8, ls="--")
    artists = []
    for r in runs:
        trail, = ax.plot([], [], color=r["_c"], lw=1.2, alpha=0.5)
        plan, = ax.plot([], [], color=r["_c"], lw=1.5, ls="--", marker=".", ms=3)
        ego = Polygon(np.zeros((4, 2)), closed=True, fc=r["_c"], ec=r["_c"], alpha=0.65, label=r["name"], zorder=3)
        ax.add_patch(ego)
        obs = []
        for o in r["obstacles"]:
            patch = Polygon(np.zeros((4, 2)), closed=True, fc="#777", ec="#333", zorder=2)
            ax.add_patch(patch)
            obs.append((o, _arr(o["x"]), _arr(o["y"]), _arr(o["heading"]), patch))
        artists.append((r, trail, plan, ego, obs))
    ax.legend(loc="upper left", fontsize=8, ncol=min(4, len(runs)))
    clock = ax.text(0.99, 0.95, "", transform=ax.transAxes, ha="right", va="top", fontsize=10)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    cursors = []
    for n, ch in enumerate(chans):
        pax = fig.add_subplot(grid[1 + n // 2, n % 2])
        for r in runs:
            for j, line in enumerate(ch["lines"]):
                if line["col"] in r["series"]:
                    pax.plot(r["_t"], _arr(r["series"][line["col"]]), color=r["_c"], lw=1,
                             ls=("-", "--", ":", "-.")[j % 4])
        pax.set_title(f"{ch['title']} [{ch['unit']}]", fontsize=9)
        pax.tick_params(labelsize=8)
        pax.set_xlabel("t [s]", fontsize=8)
        cursors.append(pax.axvline(times[0], color="k", lw=0.8))
    fig.tight_layout()
    extent = ax.get_window_extent()
    half_y = 0.5 * MAP_WINDOW_M * extent.height / extent.width  # equal scales on x and y

    def frame(t: float):
        centre = []
        for r, trail, plan, ego, obs in artists:
            i, x, y, h = _pose(r["_t"], r["_x"], r["_y"], r["_h"], t)
            centre.append((x, y))
            trail.set_data(r["_x"][:i + 1], r["_y"][:i + 1])
            if r["plan"] is not None:
                plan.set_data(_arr(r["plan"]["x"][i]), _arr(r["plan"]["y"][i]))
            ego.set_xy(_box(x, y, h, *r["size"]))
            for o, ox, oy, oh, patch in obs:
                if np.isfinite(ox[i]) and np.isfinite(oy[i]):
                    patch.set_xy(_box(ox[i], oy[i], oh[i], *o["size"]))
        cx, cy = np.mean(centre, axis=0)
        ax.set_xlim(cx - MAP_WINDOW_M / 2, cx + MAP_WINDOW_M / 2)
        ax.set_ylim(cy - half_y, cy + half_y)
        clock.set_text(f"t = {t:.1f} s")
        for c in cursors:
            c.set_xdata([t, t])

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = _gif_writer(fps) if path.suffix.lower() == ".gif" else animation.FFMpegWriter(fps=fps)
    try:
        with writer.saving(fig, str(path), dpi):  # one figure draw per frame
            for t in times:
                frame(float(t))
                writer.grab_frame()
    finally:
        plt.close(fig)
    return path
