"""Driver schedules: every action, energies that add up, files a driver can read."""

from __future__ import annotations

import csv
import dataclasses
import json

import pytest

from evrp_eps.evaluation.schedule import (ev_sheet, ev_situation, schedule_rows, sheet_file_name,
                                          spreadsheet_safe, write_schedules)
from evrp_eps.problem import Builder, Params
from evrp_eps.solvers import replay, solve, state_at


def one_ev_one_bs():
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    return b.build()


def test_rows_follow_the_record_and_energies_add_up():
    sol = replay(one_ev_one_bs(), [[0, 1]])
    rows = schedule_rows(sol)
    assert len(rows) == len(sol.record.actions())
    assert [r["action"] for r in rows[:8]] == ["move", "prepare", "discharge", "clean-up",
                                               "move", "prepare", "charge", "clean-up"]
    tau = (0.8 * 11.7 - 2.75) / (10 - 1.5)
    assert rows[2]["delivered_kwh"] == pytest.approx(10 * tau)
    assert rows[2]["node"] == "bs0" and rows[2]["node_kind"] == "BS"
    assert rows[6]["charged_kwh"] == pytest.approx(48 - rows[6]["battery_start_kwh"])
    assert sum(r["distance_km"] for r in rows) == pytest.approx(sol.metrics.dist_km)
    assert all(r["ev"] == "ev0" for r in rows) and [r["step"] for r in rows][:3] == [1, 2, 3]


def test_files_and_the_phone_sheet(tmp_path):
    sol = replay(one_ev_one_bs(), [[0, 1]])
    paths = write_schedules(sol, tmp_path / "s")
    assert [p.name for p in paths] == ["schedule.csv", "schedule.json", "ev-ev0.txt"]
    with open(paths[0], newline="", encoding="utf-8-sig") as fh:
        assert len(list(csv.DictReader(fh))) == len(schedule_rows(sol))
    assert len(json.loads(paths[1].read_text())["rows"]) == len(schedule_rows(sol))
    sheet = ev_sheet(sol, 0)
    assert "0:00-1:00  drive to bs0 (41.0 km)" in sheet
    # the EV gives D_ev * tau = 10 * 6.61 / 8.5 = 7.78 kWh (the BS keeps 6.61 of it)
    assert "1:30-2:17  give 7.8 kWh to bs0" in sheet
    assert max(len(line) for line in sheet.splitlines()) <= 48


def test_regression_csv_opens_in_spreadsheets_without_garbled_names_or_live_formulas(tmp_path):
    # regression: the CSV had no byte-order mark (Excel read Japanese names as its code
    # page) and an imported id such as '=HYPERLINK(...)' went in raw, a live formula
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50, id="-cs", name="本社")
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0,
                       id="@bs", name="=1+1")
    b.add_ev(cs, id='=HYPERLINK("http://x","y")', name="+81 van")
    sol = replay(b.build(), [[0, 1]])
    paths = write_schedules(sol, tmp_path / "s")
    raw = paths[0].read_bytes()
    assert raw.startswith(b"\xef\xbb\xbf")  # UTF-8 byte-order mark
    with open(paths[0], newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["ev"] == "'=HYPERLINK(\"http://x\",\"y\")"
    assert (rows[0]["node"], rows[0]["node_name"], rows[0]["from_node"]) == ("'@bs", "'=1+1", "'-cs")
    assert rows[6]["node_name"] == "本社"
    assert rows[0]["start_h"] == "0.0"  # numbers are not touched
    # the JSON keeps ids and names as they are
    json_row = json.loads(paths[1].read_text(encoding="utf-8"))["rows"][0]
    assert (json_row["ev"], json_row["node_name"]) == ('=HYPERLINK("http://x","y")', "=1+1")


def test_spreadsheet_safe_leaves_ordinary_text_alone():
    assert [spreadsheet_safe(t) for t in ("bs-1", "", "a=b", "'x", "-", "\tx")] == [
        "bs-1", "", "a=b", "'x", "'-", "'\tx"]


def test_regression_waits_in_a_row_are_one_line_of_the_sheet():
    # regression: the no-EV plan with 2-minute waits gave 720 wait lines per EV at
    # T = 24 h; the CSV keeps one row per wait (the record's), the sheet one line
    b = Builder(Params(horizon_h=24.0, t_wait_h=2 / 60))
    cs = b.add_charge_station(0, 0, rate_kw=50, name="Depot")
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    sol = solve(b.build(), "noop")
    assert sum(r["action"] == "wait" for r in schedule_rows(sol)) == 720
    body = [line for line in ev_sheet(sol, 0).splitlines() if "wait" in line]
    assert body == ["0:00-24:00  wait at Depot"]
    # regression: with a start time, the whole day read "22:00-22:00", no time at all
    late = solve(b.build().replace(start_time="2026-12-16T22:00+09:00"), "noop")
    body = [line for line in ev_sheet(late, 0).splitlines() if "wait" in line]
    assert body == ["22:00-22:00 +1d  wait at Depot"]


def test_cli_solve_schedule(tmp_path, capsys):
    from evrp_eps.cli.main import main

    assert main(["solve", "example", "--schedule", str(tmp_path / "s")]) == 0
    assert "wrote 8 schedule files" in capsys.readouterr().out  # csv, json, 6 EV sheets
    assert (tmp_path / "s" / "ev-ev5.txt").read_text().startswith("EV ev5")


def test_with_a_start_time_sheets_and_tables_show_the_wall_clock():
    """The plan starts at 23:00 (UTC+9): the drive of 0:00-1:00 is 23:00-00:00, the
    discharge from 1:30 is at 00:30 the next day, under a line for the new date."""
    data = one_ev_one_bs().replace(start_time="2026-12-16T23:00+09:00")
    sol = replay(data, [[0, 1]])
    rows = schedule_rows(sol)
    assert (rows[0]["start"], rows[0]["end"]) == ("23:00", "00:00 +1d")
    assert rows[2]["start"] == "00:30 +1d"
    sheet = ev_sheet(sol, 0)
    assert "times: wall clock, the plan starts 2026-12-16 23:00 UTC+09:00" in sheet
    lines = sheet.splitlines()
    assert lines.index("--- 2026-12-17 ---") < lines.index("00:30-01:17  give 7.8 kWh to bs0")
    # regression: an action ending on a later day showed no day ("23:00-00:00")
    assert "23:00-00:00 +1d  drive to bs0 (41.0 km)" in lines
    from evrp_eps.evaluation.html_report import report_html
    page = report_html(sol)
    assert "2026-12-16 23:00 UTC+09:00" in page and "<td>00:30 +1d</td>" in page


def test_regression_ev_ids_with_path_separators_make_safe_distinct_sheet_names(tmp_path):
    """An id such as 'a/b' made solve --schedule fail after solving (no folder
    'ev-a'); ids that differ only by case, or in characters a file name cannot
    hold, must not overwrite each other's sheets."""
    b = Builder(Params(horizon_h=6))
    cs = b.add_charge_station(0, 0, rate_kw=50, id="depot")
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.0, id="bs")
    ids = ["../up", "a/b", "a_b-2", "a_b", "A_B", "van 1", "車1", "..."]
    for ev_id in ids:
        b.add_ev(cs, id=ev_id)
    data = b.build()
    paths = write_schedules(replay(data, [[] for _ in ids]), tmp_path / "out")
    names = [p.name for p in paths[2:]]
    assert names == ["ev-_up.txt", "ev-a_b.txt", "ev-a_b-2.txt", "ev-a_b-3.txt", "ev-A_B-4.txt",
                     "ev-van_1.txt", "ev-車1.txt", "ev-7.txt"]
    assert len({n.lower() for n in names}) == len(ids)
    taken: set[str] = set()
    assert [sheet_file_name(i, k, taken) for k, i in enumerate(["a_b", "a_b-2", "a/b"])] == [
        "ev-a_b.txt", "ev-a_b-2.txt", "ev-a_b-2-2.txt"]  # (the second try taken too)
    assert all(p.parent == tmp_path / "out" for p in paths)
    heads = [p.read_text(encoding="utf-8").splitlines()[0] for p in paths[2:]]
    assert heads == [f"EV {ev_id}  (plan, replay)" for ev_id in ids]


def test_regression_a_long_ev_id_makes_a_sheet_name_a_file_system_takes(tmp_path):
    # regression: a 96-character Japanese id (288 bytes) failed with "File name too long"
    b = Builder(Params(horizon_h=6.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    long_id = "車" * 96
    b.add_ev(cs, id=long_id)
    b.add_ev(cs, id=long_id + "2")  # (the same first 120 bytes)
    paths = write_schedules(replay(b.build(), [[], []]), tmp_path / "out")
    names = [p.name for p in paths[2:]]
    assert names == ["ev-" + "車" * 40 + ".txt", "ev-" + "車" * 40 + "-1.txt"]
    assert paths[2].read_text(encoding="utf-8").startswith(f"EV {long_id}  ")


def test_regression_an_ev_waiting_is_said_to_wait_and_not_to_be_out_of_service():
    # regression: "ready until" a time at or after T read "out of service" (the flag
    # says that), and a wait in progress read "ready", with no time to leave
    from evrp_eps.problem.state import EVStatus, LiveState
    b = Builder(Params(horizon_h=6.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    b.add_ev(cs)
    data = b.build()
    evs = (EVStatus("ready", 1, 48.0, until_h=1.5), EVStatus("ready", 1, 48.0, until_h=6.0))
    sol = replay(data.with_start(LiveState(time_h=1.0, evs=evs, bs_battery_kwh=(3.5,),
                                           cs_busy_until_h=((),))), [[], []])
    assert ev_situation(sol, 0) == "at 1:00: waiting at cs0 until 1:30, 48.0 kWh"
    assert ev_situation(sol, 1) == "at 1:00: waiting at cs0 to the end of the plan, 48.0 kWh"


def test_a_drive_under_way_from_a_state_that_does_not_say_where_it_came_from():
    data = one_ev_one_bs()
    cut = state_at(replay(data, [[0, 1]]), 0.5)
    state = cut.start
    anon = cut.with_start(dataclasses.replace(
        state, evs=(dataclasses.replace(state.evs[0], from_node=-1),)))
    sol = replay(anon, [[1]])
    row = schedule_rows(sol)[0]
    assert (row["action"], row["node"], row["from_node"]) == ("move", "bs0", "")
    assert "at 0:30: driving to bs0 until 1:00" in ev_sheet(sol, 0)


def test_regression_a_full_ev_charges_0_kwh_not_minus_0():
    b = Builder(Params(horizon_h=2.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    sol = replay(b.build(), [[2]])  # a full EV to the other CS, 0 km away
    row = next(r for r in schedule_rows(sol) if r["action"] == "charge")
    assert str(row["charged_kwh"]) == "0.0"  # (it was -0.0)
    assert "charge 0.0 kWh" in ev_sheet(sol, 0)


def test_regression_a_replanned_sheet_lists_the_visit_in_progress():
    """Re-planned at 0:30, while ev0 drives to bs0: the sheet jumped from "driving
    at bs0 until 1:00" to the next decision, with no drive, discharge or clean-up
    between, and the battery fell from 44.1 to 36.0 kWh unexplained."""
    data = one_ev_one_bs()
    cut = state_at(replay(data, [[0, 1]]), 0.5)
    sol = replay(cut, [[1]])
    rows = schedule_rows(sol)
    tau = 6.61 / 8.5  # (as from t = 0: the BS holds 2.75 kWh at 1.5 h)
    assert [(r["action"], r["start_h"], r["end_h"]) for r in rows[:4]] == [
        ("move", 0.5, 1.0), ("prepare", 1.0, 1.5), ("discharge", 1.5, pytest.approx(1.5 + tau)),
        ("clean-up", pytest.approx(1.5 + tau), pytest.approx(2.0 + tau))]
    assert rows[4]["action"] == "move" and rows[4]["step"] == 5
    assert rows[0]["distance_km"] == pytest.approx(20.5)  # the half of the trip left
    # (the state says where the trip under way came from)
    assert (rows[0]["from_node"], rows[4]["from_node"]) == ("cs0", "bs0")
    assert rows[2]["delivered_kwh"] == pytest.approx(10 * tau)
    assert sum(r["distance_km"] for r in rows) == pytest.approx(sol.metrics.dist_km - 20.5)
    sheet = ev_sheet(sol, 0)
    assert "at 0:30: driving from cs0 to bs0 until 1:00" in sheet
    assert "0:30-1:00  drive to bs0 (20.5 km)" in sheet
    assert "1:30-2:17  give 7.8 kWh to bs0" in sheet
