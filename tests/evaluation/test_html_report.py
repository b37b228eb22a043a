"""The HTML report: self-contained, the metrics, one schedule row per action (waits in a
row joined)."""

from __future__ import annotations

import re

from evrp_eps.cli.main import main
from evrp_eps.solvers import load_result


def test_report_is_self_contained_with_metrics_and_schedules(tmp_path, capsys):
    sol_path, out = tmp_path / "sol.json", tmp_path / "report.html"
    assert main(["solve", "example", "--solver", "greedy", "-o", str(sol_path)]) == 0
    assert main(["report", str(sol_path), "-o", str(out)]) == 0
    text = out.read_text()
    sol = load_result(sol_path)
    assert f"{sol.metrics.obj:.4g}" in re.search(r"<td id=obj>([^<]*)</td>", text).group(1)
    # one row per action, waits in a row at one place joined (as in the driver sheets)
    acts = sol.record.actions()
    joined = sum(1 for a, b in zip(acts, acts[1:]) if a.ev == b.ev and a.kind == b.kind
                 == "wait" and a.node == b.node)
    assert text.count("<tr class=action>") == len(acts) - joined
    assert text.count("<h3>EV ") == sol.data.n_ev
    assert text.count("data:image/png;base64,") == 4
    # nothing to fetch: no external source, link or script
    assert not re.search(r"(src|href)=['\"]?(https?:|//)", text)
    assert "<script" not in text
    # the time as the command line writes it (it was "0.00103 s")
    assert re.search(r"<th class=l>time</th><td>[0-9.]+(ms|s)</td>", text)
    # regression: -o r.pdf wrote an HTML page under that name
    assert main(["report", str(sol_path), "-o", str(tmp_path / "r.pdf")]) == 2
    assert "the report is an HTML page" in capsys.readouterr().err
    assert not (tmp_path / "r.pdf").exists()


def test_regression_the_report_names_the_evs_and_says_what_each_is_doing_at_a_re_plan():
    # headings gave ids only, and an EV out of service had an empty table, unexplained
    from evrp_eps.evaluation.html_report import report_html
    from evrp_eps.problem import Builder, Params
    from evrp_eps.problem.state_io import edit_state
    from evrp_eps.solvers import solve, state_at

    b = Builder(Params(horizon_h=6.0))
    cs = b.add_charge_station(0, 0, rate_kw=50, name="Depot")
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=3.0)
    b.add_ev(cs, name="Van <1>")
    b.add_ev(cs, id="truck")
    data = b.build()
    live = edit_state(state_at(solve(data, "saving"), 0.1), ["truck"])
    text = report_html(solve(live, "saving"))
    assert "<h3>EV ev0 (Van &lt;1&gt;)</h3>" in text and "<h3>EV truck</h3>" in text
    assert "<p>at 0:06: out of service at Depot, " in text
    # (no action: a sentence, not a table of one header row)
    truck = text[text.index("<h3>EV truck</h3>"):]
    assert "<p>No action in this plan.</p>" in truck and "<table>" not in truck.split("<h3>")[1]


def test_regression_waits_in_a_row_are_one_row_with_the_range_of_steps():
    # regression: 2-minute waits over 24 h gave 720 rows per EV
    from evrp_eps.evaluation.html_report import report_html
    from evrp_eps.problem import Builder, Params
    from evrp_eps.solvers import solve

    b = Builder(Params(horizon_h=24.0, t_wait_h=2 / 60))
    cs = b.add_charge_station(0, 0, rate_kw=50, name="Depot")
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    text = report_html(solve(b.build(), "noop"))
    assert text.count("<tr class=action>") == 1
    assert "<td>1-720</td><td class=l>wait</td>" in text and "<td>24:00</td>" in text


def test_regression_the_report_lists_the_base_stations_down():
    # the solve summary named them; the report had only the count's figure
    from evrp_eps.evaluation.html_report import report_html
    from evrp_eps.problem import Builder, Params
    from evrp_eps.solvers import replay

    b = Builder(Params(horizon_h=4.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(4.1, 0, capacity_kwh=11.7, consumption_kw=2.0, initial_kwh=1.0,
                       name="Hill <A>")  # down at 0.5 h, served from 0.6 h
    b.add_base_station(0, 4.1, capacity_kwh=11.7, consumption_kw=1.0, initial_kwh=3.0)
    b.add_base_station(0, -4.1, capacity_kwh=11.7, consumption_kw=1.0, initial_kwh=9.0)
    b.add_ev(cs)
    text = report_html(replay(b.build().replace(start_time="2026-12-16T04:00+09:00"), [[0]]))
    rows = re.findall(r"<tr class=down>(.*?)</tr>", text)
    # bs1 is down from 3 h to 4 h, never served; bs0 from 0.5 h until the discharge
    # starts after the drive (0.1 h) and the preparation (0.5 h): 0.1 h
    assert rows == [
        "<td class=l>bs1</td><td>1.00</td><td>07:00</td><td class=l>no</td>",
        "<td class=l>Hill &lt;A&gt;</td><td>0.10</td><td>04:30</td><td class=l>yes</td>"]
    assert "<p>2 of 3 base stations are down at some time, the longest down first.</p>" in text
    b2 = Builder(Params(horizon_h=1.0))
    b2.add_base_station(1, 0, capacity_kwh=11.7, consumption_kw=1.0, initial_kwh=9.0)
    b2.add_ev(b2.add_charge_station(0, 0, rate_kw=50))
    assert "<p>No base station is down at any time.</p>" in report_html(replay(b2.build(), [[]]))
