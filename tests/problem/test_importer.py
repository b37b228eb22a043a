"""Instances from CSV files of sites and fleet, and road matrices (CSV, OSRM, Valhalla)."""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pytest
from helpers import rejects

from evrp_eps.cli.main import main
from evrp_eps.data import dispatch_example_dir
from evrp_eps.problem import InvalidInstanceError
from evrp_eps.problem.importer import ImportCheckWarning, import_csv, read_matrix

EX = dispatch_example_dir()


def write(path, text: str):
    path.write_text(text.strip() + "\n")
    return path


@pytest.fixture
def planar(tmp_path):
    """Two BSs, two CSs (one slow), one EV, planar km; optional columns left out."""
    bs = write(tmp_path / "bs.csv", """
id,x,y,capacity_kwh,consumption_kw
a,10,0,11.7,1.5
b,0,10,35.1,3.9""")
    cs = write(tmp_path / "cs.csv", """
id,x,y,rate_kw
hub,0,0,50
slow,5,5,3""")
    evs = write(tmp_path / "evs.csv", """
id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw
van,hub,60,0.161,10""")
    return bs, cs, evs


def test_the_bundled_example_imports_with_its_road_matrix():
    data = import_csv(EX / "base_stations.csv", EX / "charge_stations.csv", EX / "evs.csv",
                      EX / "road_km.csv", name="city")
    assert (data.n_bs, data.n_cs, data.n_ev, data.coordinates) == (8, 3, 3, "latlon")
    assert data.ev_ids == ("van-1", "van-2", "truck-1") and data.cs_chargers.tolist() == [2, 1, 4]
    assert data.distance_km[0, 1] == 6.01  # north-hill -> river-east, from road_km.csv
    assert data.ev_capacity_kwh[2] == 100.0 and data.cs_ids[data.ev_start_cs[2]] == "east-hub"


def test_defaults_and_straight_line_distances(planar):
    data = import_csv(*planar)
    assert data.bs_initial_kwh.tolist() == [0.8 * 11.7, 0.8 * 35.1]  # the fill ceiling
    assert data.ev_initial_kwh.tolist() == [48.0] and data.cs_chargers.tolist() == [1, 1]
    assert data.distance_km[0, 2] == 10.0  # a -> hub


def test_matrices_from_osrm_valhalla_and_hours(planar, tmp_path):
    ids = ["a", "b", "hub", "slow"]
    base = np.array([[0, 14, 10, 7], [14, 0, 10, 7], [10, 10, 0, 7], [7, 7, 7, 0]], float)
    osrm = write(tmp_path / "osrm.json", json.dumps({"code": "Ok",
                                                      "distances": (base * 1000).tolist()}))
    assert np.array_equal(read_matrix(osrm, ids, 41.0), base)
    durations = write(tmp_path / "dur.json", json.dumps({"durations": (base / 41 * 3600).tolist()}))
    assert np.allclose(read_matrix(durations, ids, 41.0), base)
    valhalla = write(tmp_path / "v.json", json.dumps({"sources_to_targets": [
        [{"distance": v, "time": v * 90} for v in row] for row in base.tolist()]}))
    assert np.array_equal(read_matrix(valhalla, ids, 41.0), base)
    shuffled = [2, 0, 3, 1]  # rows and columns in any order; cells in hours
    lines = ["h," + ",".join(ids[c] for c in shuffled)] + [
        ids[r] + "," + ",".join(repr(float(base[r, c]) / 41) for c in shuffled) for r in shuffled]
    hours = write(tmp_path / "h.csv", "\n".join(lines))
    assert np.allclose(import_csv(*planar, hours).distance_km, base)


@pytest.mark.parametrize("file, text, fragments", [
    ("bs", "id,x,y,capacity_kwh\na,1,0,11.7", ("bs.csv: column 'consumption_kw' is missing",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw,initial_kw\na,1,0,11.7,1.5,3",
     ("unknown field 'initial_kw'; did you mean 'initial_kwh'",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw,ID\na,1,0,11.7,1.5,3",
     ("bs.csv: the header names 'id' twice, ignoring case (columns 1 and 6: 'id' and 'ID')",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,1,0,lots,1.5",
     ("bs.csv: row 2, column 'capacity_kwh' = 'lots' is not a number",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,1,0,11.7,1.5\na,2,0,11.7,1.5",
     ("row 3: id 'a' repeats row 2",)),
    ("bs", "id,lat,lon,capacity_kwh,consumption_kw\na,35,135,11.7,1.5",
     ("position columns x, y (km) or lat, lon",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,1,0,11.7,nan",
     ("column 'consumption_kw' = 'nan' must be finite",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,1,0,11.7,1.5,9", ("more cells than",)),
    ("evs", "id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw\nvan,depot,60,0.161,10",
     ("evs.csv: row 2, column 'start' = 'depot' is not an id of cs.csv",)),
    ("cs", "id,x,y,rate_kw,chargers\nhub,0,0,50,1.5\nslow,5,5,3,1",
     ("column 'chargers' = '1.5' must be a whole number in [1, 9007199254740992]",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,900,0,11.7,1.5",
     ("bs.csv: row 2 (id 'a'): out of reach of every fast CS for every EV",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw,x\na,1,0,11.7,1.5,2",
     ("bs.csv: the header names 'x' twice (columns 2 and 6)",)),
    # regression: a comment line or a quote never closed gave a message about cell counts
    ("bs", "# north depot\nid,x,y,capacity_kwh,consumption_kw\na,1,0,11.7,1.5",
     ("bs.csv: line 1 '# north depot' begins with '#': comment lines are not read",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\n# the towers\na,1,0,11.7,1.5",
     ("bs.csv: line 2 '# the towers' begins with '#': comment lines are not read",)),
    # regression: a site "commented out" with '#' was imported as a site named '#harbour'
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,1,0,11.7,1.5\n#harbour,2,0,11.7,1.5",
     ("bs.csv: line 3 '#harbour,2,0,11.7,1.5' begins with '#': comment lines are not read; "
      "remove it (a row is left out by deleting it; an id that starts with '#' is quoted)",)),
    ("bs", 'id,x,y,capacity_kwh,consumption_kw\na,"1,0,11.7,1.5\nb,2,0,11.7,1.5\n',
     ('bs.csv: a quote (") in row 2 opens a cell that is never closed (it runs on to the end '
      'of the file)',)),
    # regression: a closed quote around a line break (Alt+Enter in Excel) was called unclosed
    ("bs", 'id,x,y,capacity_kwh,consumption_kw,name\na,1,0,11.7,1.5,"Old Town\n(rear)"\n',
     ("bs.csv: row 2, column 'name' holds a line break (the row runs on to line 3); keep each "
      "cell on one line",)),
    # regression: the quotes of '"North" Hill' were silently dropped
    ("bs", 'id,x,y,capacity_kwh,consumption_kw,name\na,1,0,11.7,1.5,"North" Hill\n',
     ("bs.csv: row 2: a quoted cell goes on after its closing quote",)),
    # regressions of a hostile-input audit: an Excel "sep=," line got a message about
    # cell counts, an EV file of its header only "instance: no EV" (no file), and mixed
    # position columns named the wrong file
    ("bs", "sep=,\nid,x,y,capacity_kwh,consumption_kw\na,1,0,11.7,1.5",
     ("bs.csv: line 1 'sep=,' is a spreadsheet's separator line, not the header row: "
      "remove it",)),
    ("evs", "id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw",
     ("evs.csv: no EV: the file has no rows under its header",)),
    ("cs", "id,x,y,rate_kw\nhub,0,0,50", ()),  # (one CS is enough: a check of the case)
    ("cs", "id,lat,lon,rate_kw\nhub,0,0,50",
     ("cs.csv: bs.csv has x, y; cs.csv has lat, lon; the site files need position columns",)),
    ("cs", "id,x,y,lat,lon,rate_kw\nhub,0,0,0,0,50",
     ("cs.csv: it has both x, y and lat, lon; the site files need",)),
    ("bs", "id,capacity_kwh,consumption_kw\na,11.7,1.5",
     ("bs.csv: it has neither x, y nor lat, lon; the site files need",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw,name\na,1,0,11.7,1.5,North\aHill",
     ("bs.csv: row 2 (id 'a'), column 'name' = 'North\\x07Hill' holds a control character",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,1,0,1,060,1.5",
     ("row 2 has more cells than the 5 columns of the header (6 cells; a number written "
      "with a comma, as in 1,060 or 35,1, splits its cell",)),
])
def test_bad_files_are_one_line_errors_naming_file_row_and_column(planar, tmp_path, file,
                                                                   text, fragments):
    paths = dict(zip(("bs", "cs", "evs"), planar))
    write(paths[file], text)
    if not fragments:
        import_csv(*planar)
        return
    rejects(lambda: import_csv(*planar), *fragments)


def test_column_names_are_read_ignoring_case(planar, tmp_path):
    bs, cs, evs = planar
    write(bs, "ID,X,Y,Capacity_kWh,Consumption_kW\na,10,0,11.7,1.5")
    data = import_csv(bs, cs, evs)
    assert data.bs_ids == ("a",) and data.bs_capacity_kwh[0] == 11.7


@pytest.mark.parametrize("encoding, fragment", [
    ("shift_jis", "not a UTF-8 text file (line 2 holds byte 0x96, as Shift-JIS or "
                  "Windows-1252 text would); save it again as UTF-8 text"),
    ("utf-16", "UTF-16 text ('Unicode text'), not UTF-8; save it again as UTF-8 text (in "
               "Excel: Save As, 'CSV UTF-8 (Comma delimited)')"),
])
def test_regression_other_encodings_say_how_to_save_the_file(planar, encoding, fragment):
    # regression: Japanese Excel's default CSV got "not a UTF-8 text file", no line, no fix
    bs, cs, evs = planar
    bs.write_bytes("id,x,y,capacity_kwh,consumption_kw,name\na,10,0,11.7,1.5,本社\n"
                   .encode(encoding))
    rejects(lambda: import_csv(bs, cs, evs), fragment)


def test_regression_a_bad_byte_after_a_byte_order_mark_is_placed_right(planar):
    # regression: the mark shifted the offset by 3 bytes (line 2, byte 0x2c reported)
    bs, cs, evs = planar
    bs.write_bytes(b"\xef\xbb\xbfid,x,y,capacity_kwh,consumption_kw\na,10,0,11.7,1.5\n"
                   b"\xe9b,0,10,35.1,3.9\n")
    rejects(lambda: import_csv(bs, cs, evs), "line 3 holds byte 0xe9")


def test_spaces_after_a_closing_quote_and_quoted_ids_starting_with_hash_are_read(planar):
    # regression (of strict quoting): '"Old" ,' was refused; '"#12"' was a comment line
    bs, cs, evs = planar
    write(bs, 'id,x,y,capacity_kwh,consumption_kw,name\n"#12",10,0,11.7,1.5,"Old Town" \n'
              '  "b" , 0,10, 35.1,3.9, "say ""hi"", then, left"')
    data = import_csv(bs, cs, evs)
    assert data.bs_ids == ("#12", "b")
    assert data.bs_names == ("Old Town", 'say "hi", then, left')


def test_a_byte_order_mark_and_windows_line_ends_are_read(planar):
    bs, cs, evs = planar
    bs.write_bytes("id,x,y,capacity_kwh,consumption_kw,name\r\na,10,0,11.7,1.5,本社\r\n"
                   .encode("utf-8-sig"))
    assert import_csv(bs, cs, evs).bs_names == ("本社",)


def test_matrix_cells_are_named_by_their_two_sites(planar, tmp_path):
    lines = ["km,a,b,hub,slow", "a,0,14,10,7", "b,,0,10,7", "hub,10,n/a,0,7", "slow,7,7,7,0"]
    path = write(tmp_path / "m.csv", "\n".join(lines))
    rejects(lambda: import_csv(*planar, path),
            "m.csv: row 3, column 'a' is empty (from 'b' to 'a'); every cell of the square is "
            "needed, both ways (a matrix of one triangle is not read)")
    lines[2] = "b,14,0,10,7"
    write(path, "\n".join(lines))
    rejects(lambda: import_csv(*planar, path),
            "m.csv: row 4, column 'b' = 'n/a' is not a number (from 'hub' to 'b')")
    write(path, "\n".join(["km,A,b,hub,slow", *lines[1:]]))
    rejects(lambda: import_csv(*planar, path), "m.csv: row 1: column id 'A' is not a BS or CS "
            "of the instance (did you mean 'a'? ids are compared exactly)")


def test_bad_matrices_are_refused(planar, tmp_path):
    wrong = write(tmp_path / "m.json", json.dumps({"distances": [[0, 1], [1, 0]]}))
    rejects(lambda: import_csv(*planar, wrong), "distances must be a 4 x 4 matrix")
    missing = write(tmp_path / "m.csv", "km,a,b,hub\na,0,1,1\nb,1,0,1\nhub,1,1,0")
    rejects(lambda: import_csv(*planar, missing), "no row and column for 'slow'")
    negative = write(tmp_path / "n.json", json.dumps({"distances": [[0, -5, 1, 1]] + [[1] * 4] * 3}))
    rejects(lambda: import_csv(*planar, negative),
            "n.json: distances[0][1] (from 'a' to 'b') = -5 must be >= 0")


def test_cli_import_warns_about_an_ev_that_cannot_serve_a_bs(planar, tmp_path, capsys):
    bs, cs, evs = planar
    write(bs, "id,x,y,capacity_kwh,consumption_kw\na,10,0,11.7,1.5\nfar,40,0,11.7,1.5")
    write(evs, "id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw\n"
               "van,hub,60,0.161,10\nbike,hub,10,0.161,10")
    out = tmp_path / "inst.json"
    assert main(["import", "--base-stations", str(bs), "--charge-stations", str(cs),
                 "--evs", str(evs), "-o", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["evrp-eps: warning: EV 'bike' cannot serve base station 'far' (out of its "
                   "range from every fast CS); other EVs can"]
    assert main(["solve", str(out), "--solver", "saving", "--no-progress"]) == 0
    # unnamed, the instance is named after its file: state files are checked against it
    from evrp_eps.problem.io import load_json
    assert load_json(out).name == "inst"
    named = tmp_path / "named.json"
    assert main(["import", "--base-stations", str(bs), "--charge-stations", str(cs),
                 "--evs", str(evs), "-o", str(named), "--name", "city north"]) == 0
    assert load_json(named).name == "city north"


def test_regression_cli_import_refuses_an_npz_output(planar, tmp_path, capsys):
    # it wrote JSON into x.npz, which solve then failed to read as a batch
    bs, cs, evs = planar
    assert main(["import", "--base-stations", str(bs), "--charge-stations", str(cs),
                 "--evs", str(evs), "-o", str(tmp_path / "x.npz")]) == 2
    assert "import writes one instance as JSON" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_regression_cli_import_start_time_error_names_the_flag(planar, tmp_path, capsys):
    # it blamed the instance's field 'start_time', which the user never wrote
    bs, cs, evs = planar
    out = tmp_path / "x.json"
    assert main(["import", "--base-stations", str(bs), "--charge-stations", str(cs),
                 "--evs", str(evs), "-o", str(out), "--start-time", "8am"]) == 2
    err = capsys.readouterr().err
    assert "--start-time '8am' is not an ISO 8601 time" in err and "field" not in err
    assert not out.exists()


def test_names_are_read_kept_in_files_and_shown(tmp_path):
    from evrp_eps.evaluation.schedule import ev_sheet
    from evrp_eps.problem.io import load_json, save_json
    from evrp_eps.solvers import Saving, solve

    data = import_csv(EX / "base_stations.csv", EX / "charge_stations.csv", EX / "evs.csv")
    assert data.node_label(0) == "North Hill tower" and data.node_id(0) == "north-hill"
    assert data.ev_label(2) == "Truck (100 kWh)"
    again = load_json(save_json(data, tmp_path / "city.json"))
    assert (again.bs_names, again.cs_names, again.ev_names) == (
        data.bs_names, data.cs_names, data.ev_names)
    sheet = ev_sheet(solve(data, Saving()), 0)
    assert sheet.startswith("EV van-1 (Van 1 (Leaf))") and "start at Central depot" in sheet


# ------------------------------------------------------------ regression tests
IDS = ["a", "b", "hub", "slow"]
BASE = np.array([[0, 14, 10, 7], [14, 0, 10, 7], [10, 10, 0, 7], [7, 7, 7, 0]], float)


def osrm(tmp_path, cells, key="distances", name="osrm.json"):
    return write(tmp_path / name, json.dumps({"code": "Ok", key: cells}))


def csv_matrix(tmp_path, corner="km", cells=BASE, rows=IDS, columns=IDS, name="m.csv"):
    index = {ident: a for a, ident in enumerate(IDS)}
    lines = [",".join([corner, *columns])] + [
        ",".join([r, *(repr(float(cells[index[r], index[c]])) for c in columns)]) for r in rows]
    return write(tmp_path / name, "\n".join(lines))


def test_a_huge_integer_in_an_osrm_matrix_is_a_clear_error(planar, tmp_path, capsys):
    cells = (BASE * 1000).astype(int).tolist()
    cells[0][1] = 10**400
    path = osrm(tmp_path, cells)
    rejects(lambda: import_csv(*planar, path),
            "osrm.json: distances[0][1] (from 'a' to 'b') = an integer of 401 digits is too large")
    bs, cs, evs = planar
    assert main(["import", "--base-stations", str(bs), "--charge-stations", str(cs), "--evs",
                 str(evs), "--distances", str(path), "-o", str(tmp_path / "i.json")]) == 2
    assert "osrm.json: distances[0][1]" in capsys.readouterr().err
    longer = write(tmp_path / "long.json", '{"distances": [[' + "1" * 5000 + "]]}")
    rejects(lambda: import_csv(*planar, longer), "long.json: holds an integer too long")
    hours = BASE.copy()
    hours[0, 1] = 1e308  # a finite number of hours, too many km
    rejects(lambda: read_matrix(csv_matrix(tmp_path, "h", hours), IDS, 41.0),
            "m.csv: row 2, column 'b' = '1e+308' (from 'a' to 'b') is too large")


@pytest.mark.parametrize("corner, cell, value, fragment", [
    ("km", (1, 2), -3.0, "m.csv: row 3, column 'hub' = '-3.0' (from 'b' to 'hub') must be >= 0"),
    ("km", (2, 2), 4.0, "m.csv: row 4, column 'hub' = '4.0' (from 'hub' to 'hub') must be 0"),
    ("mi", (3, 0), 1.7e308, "m.csv: row 5, column 'a' = '1.7e+308' (from 'slow' to 'a') is "
                            "too large")])
def test_a_csv_matrix_read_row_by_row_still_names_a_wrong_cell(tmp_path, corner, cell, value,
                                                               fragment):
    # rows of plain numbers are read and checked as a whole (a large matrix took
    # seconds cell by cell); one with a wrong cell is read again to name it
    cells = BASE.copy()
    cells[cell] = value
    rejects(lambda: read_matrix(csv_matrix(tmp_path, corner, cells), IDS, 41.0), fragment)
    # regression: a quoted decimal comma joined into two numbers and crashed numpy
    comma = write(tmp_path / "comma.csv", 'km,a,b,hub,slow\na,0,"1,5",1,1\nb,1,0,1,1\n'
                                          'hub,1,1,0,1\nslow,1,1,1,0\n')
    rejects(lambda: read_matrix(comma, IDS, 41.0),
            "comma.csv: row 2, column 'b' = '1,5' is not a number (from 'a' to 'b')")
    np.testing.assert_array_equal(read_matrix(csv_matrix(tmp_path, "mi"), IDS, 41.0),
                                  BASE * 1.609344)


def test_a_duplicated_row_of_the_road_matrix_is_refused(planar, tmp_path):
    path = csv_matrix(tmp_path, rows=[*IDS, "b"])
    rejects(lambda: import_csv(*planar, path), "m.csv: row 6: id 'b' repeats row 3")


def test_a_duplicated_column_of_the_road_matrix_is_refused(planar, tmp_path):
    path = csv_matrix(tmp_path, columns=[*IDS, "hub"])
    rejects(lambda: import_csv(*planar, path), "m.csv: the header names 'hub' twice (columns 4 and 6)")
    missing = csv_matrix(tmp_path, columns=IDS[:3])
    rejects(lambda: import_csv(*planar, missing), "m.csv: no column for 'slow'")


@pytest.mark.parametrize("corner, km_per_unit", [
    ("km", 1.0), ("", 1.0), ("KM", 1.0), ("kilometres", 1.0), ("metres", 1e-3),
    ("Meters", 1e-3), ("mi", 1.609344),
    ("miles", 1.609344), ("h", 41.0), ("hours", 41.0), ("min", 41.0 / 60), ("Minutes", 41.0 / 60)])
def test_the_corner_cell_of_a_csv_matrix_gives_its_unit(planar, tmp_path, corner, km_per_unit):
    km = read_matrix(csv_matrix(tmp_path, corner, BASE), IDS, 41.0)
    assert np.allclose(km, BASE * km_per_unit, rtol=1e-15, atol=0)
    if corner == "mi":  # exactly 1.609344 km a mile
        assert km[0, 1] == 14 * 1.609344
    path = csv_matrix(tmp_path, corner, BASE / km_per_unit)
    assert np.allclose(import_csv(*planar, path).distance_km, BASE, rtol=1e-12, atol=0)


@pytest.mark.parametrize("corner", ["min.", "miles (US survey)", "m", "id", "mtrs"])
def test_an_unknown_unit_in_the_corner_cell_is_refused(planar, tmp_path, corner):
    path = csv_matrix(tmp_path, corner)
    msg = rejects(lambda: import_csv(*planar, path),
                  f"m.csv: row 1, column 1 (the top-left cell, which gives the unit of the "
                  f"cells) = {corner!r} is not a unit", "accepted: empty or km",
                  "mi, mile, miles", "h, hour, hours", "min, minute, minutes", "metres, meters")
    assert ("'m' may mean metres or minutes: write metres or min" in msg) == (corner == "m")


def test_valhalla_miles_are_converted_and_unknown_units_refused(planar, tmp_path):
    def valhalla(units):
        doc = {"sources_to_targets": [[{"distance": v, "time": 1} for v in row]
                                      for row in BASE.tolist()]}
        if units is not None:
            doc["units"] = units
        return write(tmp_path / "v.json", json.dumps(doc))
    for units, factor in ((None, 1.0), ("kilometers", 1.0), ("miles", 1.609344), ("mi", 1.609344)):
        assert np.array_equal(read_matrix(valhalla(units), IDS, 41.0), BASE * factor)
    for units in ("feet", 3, True):
        rejects(lambda units=units: read_matrix(valhalla(units), IDS, 41.0),
                f"v.json: field 'units' = {units!r} is not a unit",
                "accepted: kilometers, km, miles, mi")


def test_an_osrm_unreachable_pair_says_no_route_exists(planar, tmp_path):
    for key in ("distances", "durations"):
        cells = BASE.tolist()
        cells[2][1] = None
        rejects(lambda cells=cells, key=key: import_csv(*planar, osrm(tmp_path, cells, key)),
                f"osrm.json: {key}[2][1] (from 'hub' to 'b') is null: no route exists from "
                "'hub' to 'b'")
    cells = [[{"distance": v} for v in row] for row in BASE.tolist()]
    cells[0][3]["distance"] = None
    path = write(tmp_path / "v.json", json.dumps({"sources_to_targets": cells}))
    rejects(lambda: import_csv(*planar, path), "v.json: sources_to_targets[0][3].distance "
            "(from 'a' to 'slow') is null: no route exists from 'a' to 'slow'")


@pytest.mark.parametrize("value", [True, False, "6010", [1]])
def test_json_booleans_and_number_strings_are_refused_in_matrices(planar, tmp_path, value):
    cells = (BASE * 1000).tolist()
    cells[0][1] = value
    rejects(lambda: import_csv(*planar, osrm(tmp_path, cells)),
            f"osrm.json: distances[0][1] (from 'a' to 'b') = {value!r} must be a JSON number")
    cells = [[{"distance": v} for v in row] for row in BASE.tolist()]
    cells[1][0]["distance"] = value
    path = write(tmp_path / "v.json", json.dumps({"sources_to_targets": cells}))
    rejects(lambda: import_csv(*planar, path), "v.json: sources_to_targets[1][0].distance "
            f"(from 'b' to 'a') = {value!r} must be a JSON number")


def test_a_non_zero_diagonal_is_refused_in_csv_and_json_matrices(planar, tmp_path):
    cells = BASE.copy()
    cells[1, 1] = 3
    rejects(lambda: import_csv(*planar, csv_matrix(tmp_path, cells=cells)),
            "m.csv: row 3, column 'b' = '3.0' (from 'b' to 'b') must be 0")
    rejects(lambda: import_csv(*planar, osrm(tmp_path, (cells * 1000).tolist())),
            "osrm.json: distances[1][1] (from 'b' to 'b') = 3000.0 must be 0")


BS_HEAD = "id,x,y,capacity_kwh,consumption_kw,initial_kwh\n"
EV_HEAD = "id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw,initial_kwh\n"


@pytest.mark.parametrize("file, text, fragment", [
    ("bs", BS_HEAD + "a,10,0,11.7,1.5,\nb,0,10,-35.1,3.9,",
     "bs.csv: row 3 (id 'b'), column 'capacity_kwh' = -35.1 must be > 0"),
    ("bs", BS_HEAD + "a,10,0,11.7,0,",
     "bs.csv: row 2 (id 'a'), column 'consumption_kw' = 0.0 must be > 0"),
    ("bs", BS_HEAD + "a,10,0,11.7,1.5,\nb,0,10,35.1,3.9,30", ("bs.csv: row 3 (id 'b'), column "
     "'initial_kwh' = 30.0 exceeds the fill ceiling gamma*capacity_kwh = 28.08 kWh "
     "(gamma = 0.8)")),
    ("bs", BS_HEAD + "a,10,0,11.7,1.5,-1",
     "bs.csv: row 2 (id 'a'), column 'initial_kwh' = -1.0 must be >= 0"),
    ("cs", "id,x,y,rate_kw\nhub,0,0,50\nslow,5,5,0",
     "cs.csv: row 3 (id 'slow'), column 'rate_kw' = 0.0 must be > 0"),
    ("cs", "id,x,y,rate_kw\nhub,-2e6,0,50", ("cs.csv: row 2 (id 'hub'), column 'x' = -2000000.0 "
     "must lie within +-1e+06 km")),
    ("evs", EV_HEAD + "van,hub,60,0.161,10,70",
     "evs.csv: row 2 (id 'van'), column 'initial_kwh' = 70.0 exceeds the EV's capacity_kwh"),
    ("evs", EV_HEAD + "van,hub,60,0.161,10,-1",
     "evs.csv: row 2 (id 'van'), column 'initial_kwh' = -1.0 must be >= 0"),
    ("evs", EV_HEAD + "van,hub,0,0.161,10,",
     "evs.csv: row 2 (id 'van'), column 'capacity_kwh' = 0.0 must be > 0"),
    ("evs", EV_HEAD + "van,hub,60,-0.161,10,",
     "evs.csv: row 2 (id 'van'), column 'consumption_kwh_per_km' = -0.161 must be >= 0"),
    ("evs", EV_HEAD + "van,hub,60,0.161,10,\nold,hub,60,0.161,3.9,", ("evs.csv: row 3 (id "
     "'old'), column 'discharge_kw' = 3.9 must exceed the consumption_kw 3.9 of bs.csv row 3 "
     "(id 'b')")),
])
def test_range_errors_name_the_csv_file_row_column_and_value(planar, file, text, fragment):
    write(dict(zip(("bs", "cs", "evs"), planar))[file], text)
    rejects(lambda: import_csv(*planar), fragment)


def test_regression_positions_are_range_checked_with_a_road_matrix_too(tmp_path):
    # regression: with a matrix, a lat/lon swapped was stored (lat 135.72) and the map
    # squashed every other site into a corner
    bs = write(tmp_path / "bs.csv", (EX / "base_stations.csv").read_text().replace(
        "river-east,35.031,135.790", "river-east,135.790,35.031"))
    rejects(lambda: import_csv(bs, EX / "charge_stations.csv", EX / "evs.csv",
                               EX / "road_km.csv"),
            "bs.csv: row 3 (id 'river-east'), column 'lat' = 135.79 is out of range "
            "(latitudes lie in [-90, 90] degrees, longitudes in [-180, 180])")


def test_a_road_matrix_at_odds_with_the_positions_is_warned_of(planar, tmp_path):
    cells = BASE.copy()
    cells[0, 1] = 14000  # metres typed into a km matrix
    cells[2, 3] = cells[3, 2] = 0  # two sites 7 km apart, 0 km by road
    with pytest.warns(ImportCheckWarning) as caught:
        import_csv(*planar, csv_matrix(tmp_path, cells=cells))
    assert [str(w.message) for w in caught] == [
        "m.csv: 2 road distances are shorter than the straight line between the sites' "
        "positions (the largest gap: from 'hub' to 'slow', 0 km by road, 7.07 km in a "
        "straight line); check the matrix's units and the sites' positions",
        "m.csv: 1 road distance is more than 5 times the straight line between the sites' "
        "positions (the largest gap: from 'a' to 'b', 14000 km by road, 14.1 km in a "
        "straight line); metres written as km? check the matrix's units and the sites' "
        "positions"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the bundled example's roads: 1.27-1.43 x the line
        import_csv(EX / "base_stations.csv", EX / "charge_stations.csv", EX / "evs.csv",
                   EX / "road_km.csv")


def test_regression_a_matrix_in_metres_that_fails_the_build_is_named(planar, tmp_path):
    """Metres written as km put every BS out of reach: the error blamed bs.csv and the
    warning that says "metres written as km?" never came, the build failing first."""
    rejects(lambda: import_csv(*planar, csv_matrix(tmp_path, cells=BASE * 1000)),
            "bs.csv: row 2 (id 'a'): out of reach of every fast CS",
            "; and m.csv: 12 road distances are more than 5 times the straight line",
            "metres written as km?")


def test_regression_an_ev_that_can_serve_no_bs_is_named_once_with_its_units(planar):
    # regression: Wh/km for kWh/km gave one warning per BS on the command line, none
    # in Python, and the EV waited at its depot all blackout
    bs, cs, evs = planar
    write(evs, "id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw\n"
               "van,hub,60,0.161,10\nwh,hub,60,161,10")
    with pytest.warns(ImportCheckWarning) as caught:
        import_csv(bs, cs, evs)
    assert [str(w.message) for w in caught] == [
        "EV 'wh' (evs.csv row 3) can serve no base station: each is out of its range from "
        "every fast CS (capacity_kwh = 60, consumption_kwh_per_km = 161); check the units"]


def test_params_must_be_params(planar):
    with pytest.raises(TypeError, match="params = None must be a Params"):
        import_csv(*planar, params=None)


def test_a_latitude_out_of_range_names_the_csv_file_row_column_and_value(tmp_path):
    bs = write(tmp_path / "bs.csv", (EX / "base_stations.csv").read_text().replace(
        "river-east,35.031", "river-east,95"))
    rejects(lambda: import_csv(bs, EX / "charge_stations.csv", EX / "evs.csv"),
            "bs.csv: row 3 (id 'river-east'), column 'lat' = 95.0 is out of range (latitudes "
            "lie in [-90, 90] degrees")


def test_the_model_s_reach_errors_name_the_file_and_row(planar):
    _, cs, evs = planar
    write(cs, "id,x,y,rate_kw\nhub,0,0,50\nfar,500,0,3")  # a slow CS, far from the fast one
    write(evs, "id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw,initial_kwh\n"
               "van,hub,60,0.161,10,\nbike,far,60,0.161,10,")
    rejects(lambda: import_csv(*planar), "evs.csv: row 3 (id 'bike'), column 'initial_kwh' "
            "(the default: the cell is empty) = 48.0 cannot reach a fast CS from its start 'far'")


def test_a_bs_and_a_cs_with_the_same_id_are_refused(planar):
    bs = planar[0]
    write(bs, "id,x,y,capacity_kwh,consumption_kw\na,10,0,11.7,1.5\nslow,0,10,35.1,3.9")
    rejects(lambda: import_csv(*planar), "bs.csv: row 3: id 'slow' is also the id of cs.csv row 3")


def test_a_row_with_fewer_cells_than_the_header_is_refused(planar):
    bs = planar[0]
    write(bs, "id,x,y,capacity_kwh,consumption_kw,initial_kwh\na,10,0,11.7,1.5,\nb,0,10,35.1,3.9")
    rejects(lambda: import_csv(*planar), "bs.csv: row 3 has fewer cells than the 6 columns "
            "of the header (5 cells; no cell for column 'initial_kwh'")
    write(bs, "id,x,y,capacity_kwh,consumption_kw,initial_kwh\na,10,0,11.7,1.5,\nb,0,10,35.1,3.9,")
    assert import_csv(*planar).bs_initial_kwh.tolist() == [0.8 * 11.7, 0.8 * 35.1]  # empty: default


def test_regression_trailing_commas_of_a_spreadsheet_are_empty_columns_not_fields(planar):
    # a header ending in ',' (as spreadsheets write it) gave "unknown field ''"
    bs = planar[0]
    write(bs, "id,x,y,capacity_kwh,consumption_kw,\na,10,0,11.7,1.5,\nb,0,10,35.1,3.9,,")
    assert import_csv(*planar).bs_ids == ("a", "b")
    write(bs, "id,x,,capacity_kwh,consumption_kw\na,10,0,11.7,1.5\nb,0,10,35.1,3.9")
    rejects(lambda: import_csv(*planar), "bs.csv: column 3 of the header has no name")
    write(bs, "id,x,y,capacity_kwh,consumption_kw,\na,10,0,11.7,1.5,7")  # (a value there)
    rejects(lambda: import_csv(*planar), "bs.csv: row 2 has more cells than the 5 columns")


def test_underscores_in_numbers_are_refused(planar):
    bs = planar[0]
    write(bs, "id,x,y,capacity_kwh,consumption_kw\na,10,0,1_1.7,1.5\nb,0,10,35.1,3.9")
    rejects(lambda: import_csv(*planar), "bs.csv: row 2, column 'capacity_kwh' = '1_1.7' is not "
            "a number (write digits without '_' separators)")


def test_a_semicolon_separated_file_gets_a_hint(planar):
    cs = planar[1]
    write(cs, "id;x;y;rate_kw\nhub;0;0;50")
    rejects(lambda: import_csv(*planar), "cs.csv: the header 'id;x;y;rate_kw' seems to separate "
            "fields with ';'; fields must be separated by commas (,) and numbers with a decimal "
            "point (2.5, not 2,5)")  # (regression: the decimal commas took a second trip)


def test_row_numbers_are_lines_of_the_file_counting_the_header_and_blank_lines(planar):
    bs = planar[0]
    write(bs, "id,x,y,capacity_kwh,consumption_kw\na,10,0,11.7,1.5\n\n,,,,\nb,0,10,35.1,oops")
    rejects(lambda: import_csv(*planar), "bs.csv: row 5, column 'consumption_kw' = 'oops'")


def test_regression_an_osrm_error_answer_and_a_reordered_valhalla_cell_are_refused(tmp_path):
    """An OSRM answer with code "NoRoute" (and its matrix) was read as a matrix; a
    Valhalla cell whose own from/to index disagreed with its place went to that place."""
    bad = write(tmp_path / "osrm.json", json.dumps({"code": "NoRoute", "message": "Impossible",
                                                     "distances": (BASE * 1000).tolist()}))
    rejects(lambda: read_matrix(bad, IDS, 41.0),
            "osrm.json: the routing service answered code 'NoRoute' ('Impossible'), not 'Ok'")
    cells = [[{"distance": v, "from_index": a, "to_index": b} for b, v in enumerate(row)]
             for a, row in enumerate(BASE.tolist())]
    good = write(tmp_path / "v.json", json.dumps({"sources_to_targets": cells}))
    assert np.array_equal(read_matrix(good, IDS, 41.0), BASE)
    cells[1][0], cells[1][2] = cells[1][2], cells[1][0]
    swapped = write(tmp_path / "v.json", json.dumps({"sources_to_targets": cells}))
    rejects(lambda: read_matrix(swapped, IDS, 41.0),
            "v.json: sources_to_targets[1][0] (from 'b' to 'a'): to_index = 2 is not its "
            "place in the matrix (0)")


def latlon_sites(tmp_path):
    """Two BSs and two CSs a few km apart in lat/lon, one EV."""
    bs = write(tmp_path / "bs.csv", """
id,lat,lon,capacity_kwh,consumption_kw
a,52.50,13.40,11.7,1.5
b,52.55,13.30,35.1,3.9""")
    cs = write(tmp_path / "cs.csv", """
id,lat,lon,rate_kw
hub,52.52,13.38,50
far,52.45,13.50,50""")
    evs = write(tmp_path / "evs.csv", """
id,start,capacity_kwh,consumption_kwh_per_km,discharge_kw
van,hub,60,0.161,10""")
    return bs, cs, evs


def osrm_answer(tmp_path, sites, order):
    """An OSRM table answer (metres) over the sites in ``order``, with its sources and
    destinations placed 30 m from them, as OSRM reports them."""
    from evrp_eps.problem.distances import haversine_km

    ll = np.array([s[1:] for s in sites])[order]
    metres = np.round(1300 * haversine_km(ll)).tolist()
    places = [{"location": [lon, lat + 0.0003], "distance": 33.4, "name": ""}
              for lat, lon in ll.tolist()]
    return write(tmp_path / "osrm.json", json.dumps(
        {"code": "Ok", "distances": metres, "sources": places, "destinations": places}))


def test_regression_an_osrm_answer_in_another_order_than_the_sites_is_refused(tmp_path):
    # a table requested with the charge stations first was taken row for row: the
    # import passed with two vague warnings, and plans ran on the wrong distances
    bs, cs, evs = latlon_sites(tmp_path)
    sites = [("a", 52.50, 13.40), ("b", 52.55, 13.30), ("hub", 52.52, 13.38),
             ("far", 52.45, 13.50)]
    good = import_csv(bs, cs, evs, osrm_answer(tmp_path, sites, [0, 1, 2, 3]))
    assert good.distance_km[0, 2] > 0
    with pytest.raises(InvalidInstanceError, match=(
            r"osrm.json: sources\[0\] lies at lat 52.5203, lon 13.38, .* km from 'a', the site "
            r"in that place of the order \(base stations, then charge stations, as in the CSV "
            r"files\), and 0.0334 km from 'hub': 4 of the 4 sources are not where their sites "
            r"are; request the table with the coordinates in that order")):
        import_csv(bs, cs, evs, osrm_answer(tmp_path, sites, [2, 3, 0, 1]))


def test_a_json_matrix_at_odds_with_the_positions_names_the_order_too(planar, tmp_path):
    # (a JSON matrix has no ids: rows in another order read as wrong distances)
    order = [2, 3, 0, 1]  # the charge stations first
    cells = (1000 * BASE[np.ix_(order, order)]).tolist()
    with pytest.warns(ImportCheckWarning) as caught:
        import_csv(*planar, osrm(tmp_path, cells))
    assert caught and all(str(w.message).endswith(
        "and that its rows and columns follow the sites' order (base stations, then charge "
        "stations)") for w in caught)


def test_regression_a_wrong_matrix_id_is_matched_with_the_ids_the_matrix_lacks(planar,
                                                                                tmp_path):
    # the column of 'slow' headed 'hub2': the hint named 'hub', which the header has
    # already; 'sloww' for 'slow' still gets its hint
    path = csv_matrix(tmp_path)
    text = path.read_text()
    path.write_text(text.replace("km,a,b,hub,slow", "km,a,b,hub,hub2"))
    rejects(lambda: import_csv(*planar, path),
            "m.csv: row 1: column id 'hub2' is not a BS or CS of the instance")
    with pytest.raises(InvalidInstanceError) as caught:
        import_csv(*planar, path)
    assert "did you mean" not in str(caught.value)
    path.write_text(text.replace("km,a,b,hub,slow", "km,a,b,hub,sloww"))
    rejects(lambda: import_csv(*planar, path),
            "column id 'sloww' is not a BS or CS of the instance (did you mean 'slow'?")


def _swap_columns(path):
    """``path`` with its lat and lon values exchanged under the same header."""
    lines = path.read_text().splitlines()
    rows = [line.split(",") for line in lines[1:]]
    path.write_text("\n".join([lines[0]] + [",".join([r[0], r[2], r[1], *r[3:]])
                                            for r in rows]) + "\n")
    return path


@pytest.mark.parametrize("which", ["bs", "cs"])
def test_regression_swapped_lat_and_lon_in_one_file_are_named(tmp_path, which):
    # the only message was that a BS needs 1,700 kWh to be reached
    bs, cs, evs = latlon_sites(tmp_path)
    import_csv(bs, cs, evs)  # (as written, no word on a swap)
    _swap_columns(bs if which == "bs" else cs)
    # (either file's exchange brings the sites together: both are named)
    # (either file's exchange brings the sites together: both are named, the one
    # that brings them nearer first)
    msg = rejects(lambda: import_csv(bs, cs, evs), "out of reach of every fast CS",
                  "; and are the lat and lon columns of ", " swapped? The base stations lie ",
                  " km from their nearest charge station (median); with the two columns of ")
    (far, first, a, second, b), = re.findall(
        r"lie (\S+) km .* columns of (\S+) exchanged, (\S+) km or (\S+) exchanged, (\S+) km",
        msg)
    assert {first, second} == {"bs.csv", "cs.csv"}
    assert f"of {bs} or {cs} swapped" in msg or f"of {cs} or {bs} swapped" in msg
    assert float(far) > 4000 and float(a) <= float(b) < 10  # (Berlin swapped: Somalia)


def test_a_latitude_out_of_range_that_would_be_a_longitude_asks_about_a_swap(tmp_path):
    bs, cs, evs = latlon_sites(tmp_path)
    write(cs, "id,lat,lon,rate_kw\nhub,135.75,35.01,50")
    msg = rejects(lambda: import_csv(bs, cs, evs),
                  "column 'lat' = 135.75 is out of range (latitudes lie in [-90, 90] degrees, "
                  "longitudes in [-180, 180]); are lat and lon swapped? (its lon is 35.01)")
    assert "median" not in msg  # (no second word on it)
    write(cs, "id,lat,lon,rate_kw\nhub,135.75,100.0,50")  # (not a latitude either)
    assert "swapped" not in rejects(lambda: import_csv(bs, cs, evs), "is out of range")
