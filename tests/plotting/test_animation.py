"""The animation puts EVs where the record says, and writes every frame."""

from __future__ import annotations

import dataclasses

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from evrp_eps.plotting.animation import (animate, bs_batteries, ev_batteries,  # noqa: E402
                                         ev_positions, frame_clock, frame_times)
from evrp_eps.problem import Builder, Params  # noqa: E402
from evrp_eps.solvers import replay, state_at  # noqa: E402


@pytest.fixture(scope="module")
def sol():
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    return replay(b.build(), [[0, 1]])


def test_positions_follow_the_moves(sol):
    # the move to the BS, 41 km away, lasts exactly 1 h from t = 0
    np.testing.assert_allclose(ev_positions(sol, 0.0), [[0, 0]])
    np.testing.assert_allclose(ev_positions(sol, 0.25), [[41 * 0.25, 0]])
    np.testing.assert_allclose(ev_positions(sol, 1.2), [[41, 0]])  # preparing at the BS


def test_regression_a_move_under_way_at_the_horizon_keeps_its_speed():
    # regression: a move cut at T was drawn over its cut span, so the EV reached its
    # destination at T: 41 km in 1 h, T = 0.5 h, at 0.25 h it was drawn at 20.5 km
    b = Builder(Params(horizon_h=0.5))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    short = replay(b.build(), [[0]])
    np.testing.assert_allclose(ev_positions(short, 0.25), [[41 * 0.25, 0]])
    np.testing.assert_allclose(ev_positions(short, 0.5), [[41 * 0.5, 0]])  # there at T


def test_batteries_follow_the_trajectory(sol):
    assert ev_batteries(sol, 0.0)[0] == pytest.approx(48.0)
    assert ev_batteries(sol, 0.5)[0] == pytest.approx(48.0 - 0.161 * 41 / 2)


def test_bs_batteries_drain_then_fill(sol):
    # 5 kWh at 1.5 kW until the EV's discharge starts at 1.5 h (1 h drive, 0.5 h prepare)
    assert bs_batteries(sol, 1.0)[0] == pytest.approx(5.0 - 1.5)
    assert bs_batteries(sol, 1.5)[0] == pytest.approx(5.0 - 1.5 * 1.5)


def test_a_plan_from_a_live_state_is_drawn_from_the_states_time(sol):
    later = replay(state_at(sol, 2.0), [[1]])  # discharging at the BS at 2 h
    assert frame_times(later, 5)[0] == 2.0
    np.testing.assert_allclose(ev_positions(later, 2.0), [[41, 0]])


def test_a_drive_under_way_at_a_live_start_is_drawn_on_its_way(sol):
    # regression: drawn at its destination from the state's time on, the state giving
    # no origin; now the state says it left cs0, 41 km west, at 0 h
    later = replay(state_at(sol, 0.5), [[1]])
    np.testing.assert_allclose(ev_positions(later, 0.5), [[41 * 0.5, 0]])
    np.testing.assert_allclose(ev_positions(later, 0.75), [[41 * 0.75, 0]])
    state = later.data.start
    anon = later.data.with_start(dataclasses.replace(
        state, evs=(dataclasses.replace(state.evs[0], from_node=-1),)))
    np.testing.assert_allclose(ev_positions(replay(anon, [[1]]), 0.75), [[41, 0]])


def test_regression_frames_show_the_wall_clock_of_an_instance_with_a_start_time(sol):
    # regression: frames showed only the plan's clock (t = h:mm), while schedules and
    # reports of the same plan give wall-clock times
    assert frame_clock(sol, 1.5) == "t = 1:30"
    timed = replay(dataclasses.replace(sol.data, start_time="2026-12-16T22:30+09:00"), sol.plan)
    assert frame_clock(timed, 1.5) == "00:00 +1d (t = 1:30)"


def test_gif_has_every_frame(sol, tmp_path):
    path = animate(sol, tmp_path / "plan.gif", frames=6, fps=4, dpi=40)
    with Image.open(path) as im:
        assert im.n_frames == 6


@pytest.mark.parametrize("options, error, match", [
    ({"fps": 0}, ValueError, "fps = 0 must be >= 1"),  # regression: ZeroDivisionError
    ({"fps": -2}, ValueError, "fps = -2 must be >= 1"),  # regression: OverflowError
    ({"frames": 2.5}, TypeError, "frames = 2.5 must be an integer"),  # and a figure left open
    ({"dpi": 0}, ValueError, "dpi = 0 must be >= 1"),
    # regression: --dpi 10000 with 100,000 frames filled 12 GB before anything stopped it
    ({"dpi": 10000}, ValueError, "dpi = 10000 must be at most 400"),
    ({"frames": 100_000}, ValueError, "frames = 100000 at dpi = 80 is 32,000,000,000 pixels, "
                                      "which a GIF holds in memory at once"),
])
def test_regression_bad_animation_options_are_named(sol, tmp_path, options, error, match):
    import matplotlib.pyplot as plt

    open_before = plt.get_fignums()
    with pytest.raises(error, match=match):
        animate(sol, tmp_path / "plan.gif", **options)
    assert plt.get_fignums() == open_before and not (tmp_path / "plan.gif").exists()


def test_bad_output_name(sol, tmp_path):
    with pytest.raises(ValueError, match="must end in .gif or .mp4"):
        animate(sol, tmp_path / "plan.avi")


def test_regression_an_interrupted_animation_leaves_the_old_file(sol, tmp_path, monkeypatch):
    # matplotlib wrote the frames made so far to the target: a cut-off GIF
    import matplotlib.animation

    target = tmp_path / "plan.gif"
    target.write_bytes(b"the old animation")

    def interrupted(self, path, *args, **kwargs):
        self._draw_was_started = True  # (else matplotlib warns that nothing was drawn)
        with open(path, "wb") as f:
            f.write(b"GIF89a cut off")
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.animation.Animation, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        animate(sol, target, frames=3)
    assert target.read_bytes() == b"the old animation"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.gif"]


def test_regression_animating_keeps_the_program_s_backend(sol, tmp_path):
    """animate() (and the HTML report) switched the whole program to Agg, which stops a
    notebook's later figures from showing; their figures are not pyplot's either."""
    import matplotlib.pyplot as plt

    from evrp_eps.evaluation.html_report import report_html

    backend, figures = matplotlib.get_backend(), plt.get_fignums()
    matplotlib.use("svg")  # (a backend of the user's, not the Agg these tests run on)
    try:
        animate(sol, tmp_path / "a.gif", frames=2, dpi=20)
        assert "data:image/png;base64," in report_html(sol)
        assert matplotlib.get_backend() == "svg" and plt.get_fignums() == figures
    finally:
        matplotlib.use(backend)


def test_regression_the_gauges_name_the_evs_as_the_map_s_legend_does(tmp_path, monkeypatch):
    # the gauges gave ids ('ev0'), the map's legend names ('Van 1'): two names per EV
    import evrp_eps.plotting.animation as A

    made = []
    real = A.file_figure
    monkeypatch.setattr(A, "file_figure", lambda **kw: made.append(real(**kw)) or made[-1])
    b = Builder(Params(horizon_h=2.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs, name="Van 1")
    b.add_ev(cs, id="truck")
    A.animate(replay(b.build(), [[0], []]), tmp_path / "a.gif", frames=2, dpi=20)
    ax_map, ax_bat = made[0].axes
    assert [t.get_text() for t in ax_bat.get_yticklabels()] == ["Van 1", "truck"]
    assert {"Van 1", "truck"} <= {t.get_text() for t in ax_map.get_legend().get_texts()}
