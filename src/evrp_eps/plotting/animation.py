"""An animation of a plan: EVs moving over the map with battery gauges and the clock.

Positions and batteries come from the recorded actions: an EV on a move is
interpolated linearly between its two nodes, by the share of the trip's time
(km / speed) gone since the move's exact start (a drive under way at a live
start is drawn from where the state says it left, or at its destination where the
state does not say), and stands at its node otherwise; its battery is the record's
piecewise-linear trajectory. GIF via Pillow (always there with matplotlib); MP4
when an ffmpeg writer is available.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from evrp_eps.plotting.fonts import Labeller, literal
from evrp_eps.plotting.plots import (BS_DOWN, BS_UP, ROUTE_GID, ev_colour, file_figure, node_xy,
                                     plot_routes)
from evrp_eps.problem.clock import clock_text, duration_text
from evrp_eps.problem.io import atomic_path
from evrp_eps.solvers.base import Result


GAUGE_LABELS_UP_TO = 40
"""The battery gauges are labelled by EV id up to this many EVs."""


def ev_positions(solution: Result, t_h: float) -> np.ndarray:
    """(n_ev, 2) map positions of every EV at time ``t_h`` (see :func:`node_xy`)."""
    d = solution.data
    xy, _, _ = node_xy(d)
    first = (d.n_bs + d.ev_start_cs if d.start is None
             else np.array([e.node for e in d.start.evs], dtype=np.int64))
    out = xy[first].astype(float).copy()
    for k in range(d.n_ev):
        for n, a in enumerate(solution.record.actions(k)):
            if a.start_h > t_h:
                break
            if a.kind == "move" and a.from_node != a.node and (t_h < a.end_h
                                                               or a.end_h >= d.horizon_h):
                # the share of the whole trip (a move under way at T is cut there: its
                # action ends at T with the EV part of the way, where it stays)
                trip_h = d.distance_km[a.from_node, a.node] / d.params.speed_kmh
                gone_h = min(t_h, a.end_h) - a.start_h
                live = d.start.evs[k] if d.start is not None else None
                if n == 0 and live is not None and live.activity == "driving":
                    # a drive under way at a live start: part of it is behind the EV
                    gone_h += trip_h - (live.until_h - d.start.time_h)
                f = min(1.0, max(0.0, gone_h / trip_h)) if trip_h > 0 else 1.0
                out[k] = xy[a.from_node] + f * (xy[a.node] - xy[a.from_node])
            else:
                out[k] = xy[a.node]
    return out


def ev_batteries(solution: Result, t_h: float) -> np.ndarray:
    """(n_ev,) battery (kWh) of every EV at ``t_h``, from the exact trajectories."""
    d = solution.data
    return np.array([np.interp(t_h, *solution.record.ev_trajectory(k)) for k in range(d.n_ev)])


def bs_batteries(solution: Result, t_h: float) -> np.ndarray:
    """(n_bs,) battery (kWh) of every BS at ``t_h``, from the exact trajectories."""
    d = solution.data
    return np.array([np.interp(t_h, *solution.record.bs_trajectory(i)) for i in range(d.n_bs)])


def frame_clock(solution: Result, t_h: float) -> str:
    """The clock a frame shows at ``t_h`` h on the plan's clock: ``t = h:mm``, after
    the wall-clock time when the instance has a start time (as schedules write it)."""
    since = f"t = {duration_text(t_h)}"
    start = solution.data.start_time
    return f"{clock_text(start, t_h)} ({since})" if start else since


def frame_times(solution: Result, frames: int) -> np.ndarray:
    d = solution.data
    return np.linspace(0.0 if d.start is None else d.start.time_h, d.horizon_h, frames)


FIGURE_IN = (10, 5)
"""Size of the animation's figure (inches): a frame is ``dpi`` times that in pixels."""
MAX_DPI = 400
"""Dots per inch at most: 4,000 x 2,000 pixels a frame (8 million)."""
GIF_PIXEL_BUDGET = 400_000_000
"""Pixels of all frames of a GIF together at most: the GIF writer holds every frame in
memory until the end (about 1.6 GB at 4 bytes a pixel); an .mp4 streams its frames."""


class AnimationOptionError(ValueError):
    """An option :func:`animate` cannot take; ``option`` names it."""

    def __init__(self, option: str, message: str):
        super().__init__(f"animate: {message}")
        self.option = option


def check_animation_options(frames: int = 120, fps: int = 12, dpi: int = 80,
                            gif: bool = False) -> None:
    """TypeError or :class:`AnimationOptionError` naming an option of :func:`animate`
    it cannot take; ``gif``: the frames must also fit in memory together."""
    for name, value, least in (("frames", frames, 2), ("fps", fps, 1), ("dpi", dpi, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"animate: {name} = {value!r} must be an integer")
        if value < least:
            raise AnimationOptionError(name, f"{name} = {value} must be >= {least}")
    if dpi > MAX_DPI:
        raise AnimationOptionError("dpi", f"dpi = {dpi} must be at most {MAX_DPI} "
                                   f"({FIGURE_IN[0] * MAX_DPI} x {FIGURE_IN[1] * MAX_DPI} "
                                   "pixels a frame)")
    pixels = frames * FIGURE_IN[0] * FIGURE_IN[1] * dpi * dpi
    if gif and pixels > GIF_PIXEL_BUDGET:
        most = GIF_PIXEL_BUDGET // (FIGURE_IN[0] * FIGURE_IN[1] * dpi * dpi)
        raise AnimationOptionError("frames", f"frames = {frames} at dpi = {dpi} is {pixels:,} "
                                   f"pixels, which a GIF holds in memory at once (at most "
                                   f"{GIF_PIXEL_BUDGET:,}): at most {most} frames at that "
                                   "dpi, or write an .mp4")


def check_animation_path(path: str | os.PathLike) -> Path:
    """``path`` if an animation can be written there (``.gif``, or ``.mp4`` with
    ffmpeg, into an existing folder); else a ValueError saying why (callers add
    what the path was given as)."""
    from matplotlib import animation

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        if path.name.lower() in (".gif", ".mp4"):  # (a suffix alone is a hidden name)
            raise ValueError(f"{path.name!r} has no name before {path.name!r}; e.g. "
                             f"plan{path.name}")
        raise ValueError(f"{path.name!r} must end in .gif or .mp4")
    if path.is_dir():
        raise ValueError(f"{str(path)!r} is a folder; give a file name")
    if not path.expanduser().resolve().parent.is_dir():
        raise ValueError(f"folder {str(path.expanduser().resolve().parent)!r} does not exist")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError("no ffmpeg on this machine for an .mp4; write a .gif")
    return path


def animate(solution: Result, path: str | os.PathLike, frames: int = 120, fps: int = 12,
            dpi: int = 80, progress: bool = False) -> Path:
    """Write the animation to ``path`` (``.gif``, or ``.mp4`` with ffmpeg); returns it.
    ``progress`` shows a bar of the frames drawn (on stderr): a large plan takes a
    second or more per frame."""
    from matplotlib import animation
    from matplotlib.colors import ListedColormap

    try:
        path = check_animation_path(path)
    except ValueError as exc:
        raise ValueError(f"animate: {exc}") from None
    check_animation_options(frames, fps, dpi, gif=path.suffix.lower() == ".gif")
    if path.suffix.lower() == ".gif":
        writer = animation.PillowWriter(fps=fps)
    else:
        writer = animation.FFMpegWriter(fps=fps)
    d = solution.data
    fig = file_figure(figsize=FIGURE_IN)
    ax_map, ax_bat = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 1]})
    plot_routes(solution, ax=ax_map, bs_state="now")  # (each frame colours the BSs)
    for routes in ax_map.collections:  # keep the routes faint: the EVs move over them
        if routes.get_gid() == ROUTE_GID:
            routes.set_alpha(0.25)
    times = frame_times(solution, frames)
    dots = ax_map.scatter(*ev_positions(solution, 0.0).T, s=70, zorder=5,
                          c=[ev_colour(k) for k in range(d.n_ev)], edgecolors="k")
    # each EV's gauge on its own capacity (a fleet may mix 60 and 100 kWh EVs)
    cap = d.ev_capacity_kwh
    bars = ax_bat.barh(range(d.n_ev), 100 * ev_batteries(solution, times[0]) / cap,
                       color=[ev_colour(k) for k in range(d.n_ev)])
    ax_bat.set_xlim(0, 100)
    if d.n_ev <= GAUGE_LABELS_UP_TO:
        names = Labeller()
        # (the names the map's legend gives them, so that a gauge reads as its EV)
        ticks = [names.label(d.ev_label(k), d.ev_ids[k], f"EV {k}") for k in range(d.n_ev)]
        ax_bat.set_yticks(range(d.n_ev), [text for text, _ in ticks])
        for tick, (_, font) in zip(ax_bat.get_yticklabels(), ticks):
            if font:  # (a font that has the id's characters)
                tick.set_fontfamily(font["fontfamily"])
        names.warn()
    else:  # (more ids than fit: they would run into each other)
        ax_bat.set_yticks([])
        ax_bat.set_ylabel(f"{d.n_ev} EVs, in the fleet's order")
    ax_bat.invert_yaxis()
    ax_bat.set_xlabel("battery (% of its capacity)")
    xy, _, _ = node_xy(d)
    bs_dots = ax_map.scatter(xy[: d.n_bs, 0], xy[: d.n_bs, 1], s=25, zorder=4,
                             c=np.zeros(d.n_bs), cmap=ListedColormap([BS_DOWN, BS_UP]),
                             vmin=0, vmax=1)
    clock = fig.suptitle("")
    title = literal(f"{d.name or 'plan'} ({solution.solver})")

    def draw(i):
        t = times[i]
        dots.set_offsets(ev_positions(solution, t))
        bs_dots.set_array((bs_batteries(solution, t) > 0).astype(float))  # red: down
        for bar, e, c in zip(bars, ev_batteries(solution, t), cap):
            bar.set_width(100 * e / c)
        clock.set_text(f"{title}   {frame_clock(solution, t)}")
        return [dots, bs_dots, clock, *bars]

    draw(0)
    # the layout once, from the first frame: re-running the constrained
    # layout for every frame measured every label again (most of a frame's time)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    # written beside the target and renamed over it once whole: an interruption
    # (matplotlib writes out the frames made so far) leaves no cut-off file there
    bar = tqdm(total=frames, desc="animation", unit="frame", disable=not progress,
               leave=False)
    try:
        with atomic_path(path) as tmp:
            anim.save(tmp, writer=writer, dpi=dpi,
                      progress_callback=lambda *_: bar.update(1))
    finally:
        bar.close()
    return path
