"""Instances from CSV files of sites and fleet, and road matrices (CSV, OSRM, Valhalla)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import rejects

from evrp_eps.cli.main import main
from evrp_eps.data import dispatch_example_dir
from evrp_eps.problem.importer import import_csv, read_matrix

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
    ("bs", "id,x,y,capacity_kwh,consumption_kw,initial_kWh\na,1,0,11.7,1.5,3",
     ("unknown field 'initial_kWh'; did you mean 'initial_kwh'",)),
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
     ("column 'chargers' = '1.5' must be a whole number in [1, 1000000]",)),
    ("bs", "id,x,y,capacity_kwh,consumption_kw\na,900,0,11.7,1.5",
     ("base_stations[0] (id 'a'): out of reach of every fast CS for every EV",)),
])
def test_bad_files_are_one_line_errors_naming_file_row_and_column(planar, tmp_path, file,
                                                                   text, fragments):
    paths = dict(zip(("bs", "cs", "evs"), planar))
    write(paths[file], text)
    rejects(lambda: import_csv(*planar), *fragments)


def test_bad_matrices_are_refused(planar, tmp_path):
    wrong = write(tmp_path / "m.json", json.dumps({"distances": [[0, 1], [1, 0]]}))
    rejects(lambda: import_csv(*planar, wrong), "distances must be a 4 x 4 matrix")
    missing = write(tmp_path / "m.csv", "km,a,b,hub\na,0,1,1\nb,1,0,1\nhub,1,1,0")
    rejects(lambda: import_csv(*planar, missing), "no row and column for 'slow'")
    negative = write(tmp_path / "n.json", json.dumps({"distances": [[0, -5, 1, 1]] + [[1] * 4] * 3}))
    rejects(lambda: import_csv(*planar, negative), "from 'a' to 'b' is -0.005")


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
