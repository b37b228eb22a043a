"""Views of a plan (BSs down over time, batteries, routes), drawn from the simulator's records.

Every function takes ``ax=None`` (a new figure is made when it is None),
returns the axes it drew on and never calls ``show()``; :func:`plot_summary`,
which draws a whole figure of several axes, takes ``fig=None`` and returns the
figure. Nothing here applies a
rule of the problem: the curves are the exact breakpoints that
:class:`~evrp_eps.simulation.record.EpisodeRecord` lists.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from evrp_eps.plotting.fonts import Labeller, literal
from evrp_eps.problem.clock import start_text
from evrp_eps.problem.io import check_flag
from evrp_eps.problem.layout import node_positions
from evrp_eps.solvers.base import Result


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def file_figure(figsize: tuple[float, float]):
    """A figure drawn for a file only (``savefig``), on an Agg canvas of its own: not
    pyplot's (no window, nothing to close) and without switching the program's
    backend, which would stop a notebook's later figures from showing."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def capacity_classes(capacities_kwh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct capacities sorted, class index of each BS)."""
    classes, index = np.unique(np.round(np.asarray(capacities_kwh, dtype=float), 6),
                               return_inverse=True)
    return classes, index


def plot_down_count(solutions: Sequence[Result] | Result, ax=None, labels=None):
    """Number of down BSs over [0, T] (a step curve per solution, overlaid)."""
    if isinstance(solutions, Result):
        solutions = [solutions]
    if not solutions:
        raise ValueError("plot_down_count: no solution to draw")
    if isinstance(labels, str):  # (it would give one letter per curve)
        raise TypeError(f"plot_down_count: labels = {labels!r} must be a list of labels, "
                        f"one per solution (e.g. [{labels!r}])")
    labels = [s.solver for s in solutions] if labels is None else list(labels)
    if len(labels) != len(solutions):  # (zip would drop the curves without a label)
        raise ValueError(f"plot_down_count: {len(labels)} labels for {len(solutions)} "
                         "solutions")
    from matplotlib.ticker import MaxNLocator

    ax = _axes(ax)  # (after the checks: a refused call leaves no figure open)
    for sol, label in zip(solutions, labels):
        t, count = sol.record.down_count()
        if t[-1] >= sol.data.horizon_h:  # the count "after" T is not part of [0, T]
            t, count = t[:-1], count[:-1]
        t = np.append(t, sol.data.horizon_h)
        count = np.append(count, count[-1])
        ax.step(t, count, where="post", label=f"{literal(label)} (down {sol.metrics.down:.3g})")
    starts = {s.data.start_time for s in solutions}
    ax.set_xlabel(time_axis_label(solutions[0].data) if len(starts) == 1 else "time (h)")
    ax.set_ylabel("BSs down")
    ax.set_xlim(0, max(s.data.horizon_h for s in solutions))
    ax.set_ylim(bottom=0, top=max(1.0, ax.get_ylim()[1]))  # (0 to 0.05 with no BS down)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # a count: no 0.5 ticks
    ax.legend(fontsize="small")
    return ax


def time_axis_label(data) -> str:
    """The label of a time axis: hours from the plan's start, and the start on the
    wall clock where the instance has one (the schedules beside the figures give
    wall-clock times)."""
    return (f"time (h from {start_text(data.start_time)})" if data.start_time
            else "time (h)")


def plot_bs_batteries(solution: Result, ax=None, cmap: str = "viridis"):
    """Every BS's battery (kWh) over time, one line per BS, coloured by capacity class."""
    import matplotlib.pyplot as plt

    d = solution.data
    classes, index = capacity_classes(d.bs_capacity_kwh)
    colours = plt.get_cmap(cmap)(np.linspace(0.1, 0.9, max(len(classes), 1)))
    ax = _axes(ax)  # (after the colour map is found: a bad name leaves no figure open)
    first_of_class = {}  # capacity class -> the line that names it in the legend
    for i in range(d.n_bs):
        t, v = solution.record.bs_trajectory(i)
        c = int(index[i])
        line, = ax.plot(t, v, color=colours[c], lw=0.8,
                        label=f"{classes[c]:g} kWh" if c not in first_of_class else None)
        first_of_class.setdefault(c, line)
    ax.set_xlabel(time_axis_label(d))
    ax.set_ylabel("BS battery (kWh)")
    ax.set_xlim(0, d.horizon_h)
    if d.n_bs:  # largest capacity first; only this function's lines (the axes may hold more)
        order = sorted(first_of_class, reverse=True)
        # (placed, not "best": that tests every line, seconds with thousands of BSs)
        ax.legend([first_of_class[c] for c in order], [f"{classes[c]:g} kWh" for c in order],
                  title="capacity", fontsize="small", loc="upper right")
    return ax


def plot_ev_batteries(solution: Result, ax=None):
    """Every EV's battery (kWh) over time, one line per EV."""
    ax = _axes(ax)
    d = solution.data
    names, legend_fonts = Labeller(), []
    for k in range(d.n_ev):
        t, v = solution.record.ev_trajectory(k)
        # (named as on the map: an id here and a name there did not read as one EV)
        text, font = names.label(d.ev_label(k), d.ev_ids[k], f"EV {k}")
        legend_fonts += [f for f in font.get("fontfamily", []) if f not in legend_fonts]
        ax.plot(t, v, lw=1.0, label=text, color=ev_colour(k))
    ax.set_xlabel(time_axis_label(d))
    ax.set_ylabel("EV battery (kWh)")
    ax.set_xlim(0, d.horizon_h)
    if d.n_ev <= 12:
        prop = {"size": "x-small"} | ({"family": legend_fonts} if legend_fonts else {})
        ax.legend(prop=prop, ncol=2)
    names.warn()
    return ax


def ev_colour(k: int):
    import matplotlib.pyplot as plt

    return plt.get_cmap("tab20" if k >= 10 else "tab10")(k % 20 if k >= 10 else k)


def node_xy(data) -> tuple[np.ndarray, str, str]:
    """(n_nodes, 2) map positions and axis labels: planar km, lon/lat degrees, or
    (for a bare distance matrix) a planar layout from the distances."""
    if data.coordinates == "planar":
        return np.vstack([data.bs_pos, data.cs_pos]), "x (km)", "y (km)"
    if data.coordinates == "latlon":
        latlon = np.vstack([data.bs_pos, data.cs_pos])
        return latlon[:, ::-1], "longitude", "latitude"
    return node_positions(data), "layout x", "layout y"


LABEL_NODES_UP_TO = 30
"""plot_routes names the stations by id on maps of at most this many nodes."""


ROUTE_GID = "routes"
"""The ``gid`` of the arrows :func:`plot_routes` draws (one quiver per EV)."""


BS_UP, BS_DOWN = "tab:green", "tab:red"
"""Colours of a base station that is up, and down."""


def plot_routes(solution: Result, ax=None, labels: bool | None = None,
                bs_state: Literal["at T", "now"] = "at T"):
    """The route network: BSs sized by capacity and coloured by their state at the
    horizon (down or up), CSs marked fast or slow, one colour per EV with arrows in
    travel order (waits, which stay put, draw nothing). ``labels`` names every
    station (its name, else its id; default: on maps of at most LABEL_NODES_UP_TO
    stations). ``bs_state="now"`` draws the BSs grey, with legend entries for up
    and down now: for a figure that colours their state as time goes (the animation).
    Latitude/longitude maps keep the local aspect (a degree of longitude is
    cos(latitude) of a degree of latitude)."""
    check_flag("plot_routes", "labels", labels, none=True)
    if bs_state not in ("at T", "now"):
        raise ValueError(f"plot_routes: bs_state = {bs_state!r} must be 'at T' or 'now'")
    ax = _axes(ax)
    d = solution.data
    names, legend_fonts = Labeller(), []
    xy, xlabel, ylabel = node_xy(d)
    bs, cs = xy[: d.n_bs], xy[d.n_bs:]
    if d.n_bs:
        size = 15 + 60 * d.bs_capacity_kwh / d.bs_capacity_kwh.max()
        if bs_state == "now":
            ax.scatter(bs[:, 0], bs[:, 1], s=size, c="0.85", marker="o", zorder=2)
            for colour, label in ((BS_UP, "BS up now"), (BS_DOWN, "BS down now")):
                ax.scatter([], [], s=25, c=colour, marker="o", label=label)
        else:
            down = np.array([solution.record.bs_trajectory(i)[1][-1] <= 0.0
                             for i in range(d.n_bs)])
            for mask, colour, label in ((~down, BS_UP, "BS up at T"),
                                        (down, BS_DOWN, "BS down at T")):
                if mask.any():
                    ax.scatter(bs[mask, 0], bs[mask, 1], s=size[mask], c=colour,
                               marker="o", label=label, zorder=2)
    fast = d.cs_is_fast
    ax.scatter(cs[fast, 0], cs[fast, 1], s=45, c="k", marker="^", label="fast CS", zorder=2)
    if (~fast).any():
        ax.scatter(cs[~fast, 0], cs[~fast, 1], s=45, facecolors="none", edgecolors="k",
                   marker="v", label="slow CS", zorder=2)
    for k in range(d.n_ev):
        moves = np.array([(a.from_node, a.node) for a in solution.record.actions(k)
                          if a.kind == "move" and a.node != a.from_node], dtype=np.int64)
        if len(moves):
            # one artist per EV (an arrow per move: annotate() arrows took most of a
            # report's time on thousands of moves)
            start, end = xy[moves[:, 0]], xy[moves[:, 1]]
            ax.quiver(start[:, 0], start[:, 1], *(end - start).T, angles="xy",
                      scale_units="xy", scale=1, color=ev_colour(k), width=0.004,
                      headwidth=4, headlength=6, headaxislength=5.5, zorder=3,
                      gid=ROUTE_GID)
        text, font = names.label(d.ev_label(k), d.ev_ids[k], f"EV {k}")
        legend_fonts += [f for f in font.get("fontfamily", []) if f not in legend_fonts]
        ax.plot([], [], color=ev_colour(k), label=text)  # legend entry
    if labels or (labels is None and d.n_nodes <= LABEL_NODES_UP_TO):
        for n in range(d.n_nodes):
            text, font = names.label(d.node_label(n), d.node_id(n), _node_index_label(d, n))
            ax.annotate(text, xy[n], xytext=(3, 3), textcoords="offset points",
                        fontsize="x-small", zorder=4, **font)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.locator_params(axis="x", nbins=5)  # (degrees of longitude ran into each other)
    if d.coordinates == "latlon":
        mean_lat = float(np.mean(np.vstack([d.bs_pos, d.cs_pos])[:, 0]))
        ax.set_aspect(1.0 / max(np.cos(np.radians(mean_lat)), 1e-3), adjustable="datalim")
    else:
        ax.set_aspect("equal", adjustable="datalim")
    if d.n_ev <= 12:
        prop = {"size": "x-small"} | ({"family": legend_fonts} if legend_fonts else {})
        # below the map, not on it: inside, it covered stations and their names
        ax.legend(prop=prop, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.12),
                  frameon=False)
    names.warn()
    return ax


def _node_index_label(d, n: int) -> str:
    return f"BS {n}" if n < d.n_bs else f"CS {n - d.n_bs}"


def plot_summary(solutions: Sequence[Result] | Result, fig=None):
    """The composite figure of one or more solutions of the same instance: down
    count over time (all solutions overlaid, top row), then per solution (one
    column each) BS batteries, EV batteries and the route network. Returns the figure."""
    import matplotlib.pyplot as plt

    if isinstance(solutions, Result):
        solutions = [solutions]
    n = len(solutions)
    if not n:
        raise ValueError("plot_summary: no solution to draw")
    others = sorted({s.data.name for s in solutions} - {solutions[0].data.name})
    if others:  # (the figure is titled with one instance, and overlays their down counts)
        raise ValueError(f"plot_summary: the solutions are of several instances "
                         f"({solutions[0].data.name!r} and {others[0]!r}); draw one figure "
                         "per instance")
    if fig is None:
        fig = plt.figure(figsize=(5 * n, 15), layout="constrained")
    grid = fig.add_gridspec(4, n)
    plot_down_count(solutions, ax=fig.add_subplot(grid[0, :]))
    for c, sol in enumerate(solutions):
        plot_bs_batteries(sol, ax=fig.add_subplot(grid[1, c])).set_title(literal(sol.solver))
        plot_ev_batteries(sol, ax=fig.add_subplot(grid[2, c]))
        plot_routes(sol, ax=fig.add_subplot(grid[3, c]))
    name = literal(solutions[0].data.name or "instance")
    fig.suptitle(f"{name}: T = {solutions[0].data.horizon_h:g} h")
    return fig
