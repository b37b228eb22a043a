"""The plots draw what the records hold: one line per BS / EV, the down area = down."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from evrp_eps.plotting import (plot_bs_batteries, plot_down_count, plot_ev_batteries,  # noqa: E402
                               plot_routes, plot_summary)
from evrp_eps.plotting.plots import ROUTE_GID, node_xy  # noqa: E402
from evrp_eps.problem import Builder  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import solve  # noqa: E402


@pytest.fixture(scope="module")
def sols():
    data = generate("syn-ev6", 1, seed=4)[0]
    return [solve(data, "noop"), solve(data, "greedy")]


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def test_down_count_area_is_the_simulators_down(sols):
    ax = plot_down_count(sols)
    lines = ax.get_lines()
    assert len(lines) == 2
    for line, sol in zip(lines, sols):
        t, c = line.get_xdata(), line.get_ydata()
        area = float(np.sum(np.diff(t) * c[:-1]))  # steps drawn 'post'
        assert area / sol.data.horizon_h == pytest.approx(sol.metrics.down, rel=1e-9)
        assert t[0] == 0 and t[-1] == sol.data.horizon_h


def test_regression_down_count_needs_one_label_per_solution(sols):
    # labels=["a"] for two solutions drew one curve; [] raised "max() arg is an empty sequence"
    with pytest.raises(ValueError, match="1 labels for 2 solutions"):
        plot_down_count(sols, labels=["a"])
    with pytest.raises(ValueError, match="no solution to draw"):
        plot_down_count([])
    assert len(plot_down_count(sols, labels=["a", "b"]).get_lines()) == 2


def test_bs_batteries_one_line_per_bs_coloured_by_capacity(sols):
    sol = sols[1]
    ax = plot_bs_batteries(sol)
    lines = ax.get_lines()
    assert len(lines) == sol.data.n_bs
    n_classes = len(np.unique(sol.data.bs_capacity_kwh))
    assert len({tuple(l.get_color()) for l in lines}) == n_classes
    assert len(ax.get_legend().get_texts()) == n_classes
    t, v = sol.record.bs_trajectory(3)
    np.testing.assert_array_equal(lines[3].get_xdata(), t)
    np.testing.assert_array_equal(lines[3].get_ydata(), v)


def test_ev_batteries_one_line_per_ev(sols):
    sol = sols[1]
    ax = plot_ev_batteries(sol)
    assert len(ax.get_lines()) == sol.data.n_ev
    t, v = sol.record.ev_trajectory(2)
    np.testing.assert_array_equal(ax.get_lines()[2].get_ydata(), v)



def test_regression_the_battery_legend_names_evs_as_the_map_does(sols):
    # the battery legend used ids ("van-1"), the map names ("Van 1 (Leaf)")
    names = ("Van one",) + ("",) * (sols[1].data.n_ev - 1)
    named = solve(sols[1].data.replace(ev_names=names), "greedy")
    labels = [t.get_text() for t in plot_ev_batteries(named).get_legend().get_texts()]
    assert labels[0] == "Van one" and labels[1] == named.data.ev_ids[1]


def test_regression_the_down_count_has_whole_number_ticks():
    # one BS that goes down: the axis ran 0, 0.2, ... 1 BSs down
    b = Builder()
    b.add_ev(b.add_charge_station(0, 0, rate_kw=50))
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=3.0)
    ax = plot_down_count([solve(b.build(), "noop")])
    ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)


def test_routes_one_arrow_per_move_and_every_node(sols):
    sol = sols[1]
    d = sol.data
    ax = plot_routes(sol)
    moves = [a for a in sol.record.actions() if a.kind == "move" and a.node != a.from_node]
    routes = [c for c in ax.collections if c.get_gid() == ROUTE_GID]  # a quiver per EV
    assert sum(q.N for q in routes) == len(moves) > 0
    ev0 = [(a.from_node, a.node) for a in sol.record.actions(0)
           if a.kind == "move" and a.node != a.from_node]
    xy = node_xy(d)[0]
    np.testing.assert_allclose(routes[0].U, [xy[b, 0] - xy[a, 0] for a, b in ev0])
    points = sum(len(c.get_offsets()) for c in ax.collections if c.get_gid() != ROUTE_GID)
    assert points == d.n_bs + d.n_cs
    w_o_evs = plot_routes(sols[0])  # nobody moves
    assert not [c for c in w_o_evs.collections if c.get_gid() == ROUTE_GID]


def test_regression_the_map_legend_lies_below_the_map(sols):
    """Inside the map, it covered stations and their names (a dispatcher's Harbour BS)."""
    fig, ax = plt.subplots(layout="constrained")
    plot_routes(sols[0], ax=ax)
    fig.canvas.draw()
    legend, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert legend.y1 <= frame.y0 and fig.bbox.y0 <= legend.y0
    plt.close(fig)


def test_routes_on_latlon_use_longitude_as_x():
    b = Builder(coordinates="latlon", name="tokyo")
    b.add_charge_station(35.68, 139.76, rate_kw=50)  # (lat, lon) degrees
    b.add_charge_station(35.70, 139.70, rate_kw=3)
    b.add_base_station(35.69, 139.75, capacity_kwh=11.7, consumption_kw=1.1, initial_kwh=4.0)
    b.add_base_station(35.66, 139.73, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=20.0)
    b.add_ev(0)
    data = b.build()
    assert data.coordinates == "latlon"
    ax = plot_routes(solve(data, "greedy"))
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("longitude", "latitude")
    drawn = np.vstack([c.get_offsets() for c in ax.collections
                       if len(c.get_offsets()) and c.get_gid() != ROUTE_GID])
    lon_lat = np.vstack([data.bs_pos, data.cs_pos])[:, ::-1]
    assert sorted(map(tuple, drawn.tolist())) == sorted(map(tuple, lon_lat.tolist()))
    # the local aspect: a degree of longitude is cos(latitude) of a degree of latitude
    assert ax.get_aspect() == pytest.approx(1 / np.cos(np.radians(35.6825)))
    assert {t.get_text() for t in ax.texts} >= {"bs0", "bs1", "cs0", "cs1"}  # small map: ids


def test_routes_colour_bss_by_their_state_at_the_horizon(sols):
    sol = sols[0]  # w/o EVs: every BS that runs out before T is down at T
    ax = plot_routes(sol)
    d = sol.data
    down_at_t = int(np.sum(d.bs_initial_kwh < d.bs_consumption_kw * d.horizon_h))
    by_label = {c.get_label(): len(c.get_offsets()) for c in ax.collections}
    assert by_label["BS down at T"] == down_at_t and by_label["BS up at T"] == d.n_bs - down_at_t


def test_regression_the_animation_map_does_not_colour_bss_by_their_state_at_t(sols):
    # the animation drew each BS's state at T under its live one, with a legend
    # that said "at T": with bs_state="now" they are grey, the legend says "now"
    ax = plot_routes(sols[0], bs_state="now")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "BS up now" in labels and "BS down now" in labels
    assert not any("at T" in label for label in labels)
    grey = [c for c in ax.collections if len(c.get_offsets()) == sols[0].data.n_bs]
    assert len(grey) == 1 and np.allclose(grey[0].get_facecolor()[:, :3], 0.85)
    with pytest.raises(ValueError, match="bs_state = 'later' must be 'at T' or 'now'"):
        plot_routes(sols[0], bs_state="later")


def test_time_axes_name_the_start_on_the_wall_clock_where_the_plan_has_one(sols):
    assert plot_ev_batteries(sols[0]).get_xlabel() == "time (h)"
    dated = solve(sols[0].data.replace(start_time="2026-12-16T22:00+09:00"), "saving")
    label = "time (h from 2026-12-16 22:00 UTC+09:00)"
    assert plot_ev_batteries(dated).get_xlabel() == label
    assert plot_bs_batteries(dated).get_xlabel() == label
    assert plot_down_count([dated]).get_xlabel() == label
    assert plot_down_count([dated, sols[0]]).get_xlabel() == "time (h)"  # (two starts)


def test_summary_has_four_rows_per_solution(sols):
    fig = plot_summary(sols)
    assert len(fig.axes) == 1 + 3 * len(sols)
    assert fig.axes[1].get_title() == "noop"


def test_given_axes_are_used_and_returned(sols):
    fig, ax = plt.subplots()
    assert plot_ev_batteries(sols[1], ax=ax) is ax


def test_cli_solve_plot_writes_the_summary(tmp_path, capsys):
    from evrp_eps.cli.main import main

    assert main(["solve", "example", "--plot", str(tmp_path / "plots")]) == 0
    png = tmp_path / "plots" / "summary.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote plots to" in capsys.readouterr().out


def test_cli_plot_replays_a_saved_solution(tmp_path, capsys):
    from evrp_eps.cli.main import main
    from evrp_eps.solvers import load_result

    path = tmp_path / "sol.json"
    assert main(["solve", "example", "--solver", "saving", "-o", str(path)]) == 0
    again = load_result(path)
    saved = json.loads(path.read_text())
    assert again.metrics.obj == pytest.approx(saved["metrics"]["obj"], abs=1e-12)
    assert main(["plot", str(path), "-o", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "summary.png").stat().st_size > 10_000
    (tmp_path / "bad.json").write_text("{}")
    assert main(["plot", str(tmp_path / "bad.json")]) == 2
    assert "not an evrp-eps solution file" in capsys.readouterr().err
    # regression: -o fig.png made a folder of that name; an existing file was "File exists"
    assert main(["plot", str(path), "-o", str(tmp_path / "fig.png")]) == 2
    assert "plot writes into a folder" in capsys.readouterr().err
    assert not (tmp_path / "fig.png").exists()
    assert main(["plot", str(path), "-o", str(path)]) == 2
    assert "a file of that name exists; give a folder" in capsys.readouterr().err


def test_regression_a_refused_call_leaves_no_figure_open(sols):
    """The axes were made before the arguments were checked: each refused call left
    a figure behind (and labels='ab' drew curves labelled 'a' and 'b')."""
    before = len(plt.get_fignums())
    for call, kind, match in (
            (lambda: plot_down_count([]), ValueError, "no solution to draw"),
            (lambda: plot_down_count(sols, labels="ab"), TypeError, "labels = 'ab' must be a "
                                                                    "list of labels"),
            (lambda: plot_bs_batteries(sols[1], cmap="no-such-map"), ValueError, "no-such-map"),
            (lambda: plot_summary([]), ValueError, "plot_summary: no solution to draw")):
        with pytest.raises(kind, match=match):
            call()
    assert len(plt.get_fignums()) == before


def test_regression_bs_batteries_on_axes_that_hold_other_labelled_lines(sols):
    """It sorted every legend label of the axes as a number: 'reserve level' crashed."""
    _, ax = plt.subplots()
    ax.axhline(5, label="reserve level")
    plot_bs_batteries(sols[1], ax=ax)
    capacities = sorted(set(sols[1].data.bs_capacity_kwh.tolist()), reverse=True)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [f"{c:g} kWh"
                                                                  for c in capacities]


def test_regression_a_summary_of_two_instances_is_refused(sols):
    other = solve(generate("syn-ev6", 1, seed=5)[0], "greedy")
    with pytest.raises(ValueError, match="plot_summary: the solutions are of several "
                                         "instances"):
        plot_summary([sols[0], other])
