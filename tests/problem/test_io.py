"""JSON and npz batch formats (docs/instance-format.md)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evrp_eps.data import example_path
from evrp_eps.problem import Builder, Params
from evrp_eps.problem.data import InvalidInstanceError
from evrp_eps.problem.generators import generate, generate_instance
from evrp_eps.problem.io import (
    BATCH_FORMAT, SCHEMA, batch_distances_km, dumps, from_dict, load_batch, load_batch_arrays,
    load_json, loads, save_batch, save_json, to_dict,
)

from helpers import rejects


def latlon_instance():
    b = Builder(coordinates="latlon", name="tokyo")
    b.add_charge_station(35.68, 139.76, rate_kw=50, id="tokyo-st")
    b.add_charge_station(35.70, 139.70, rate_kw=3, id="shinjuku")
    b.add_base_station(35.69, 139.75, capacity_kwh=11.7, consumption_kw=1.1, initial_kwh=4.0)
    b.add_ev(1, id="leaf")
    return b.build()


def matrix_instance():
    b = Builder(coordinates="matrix", params=Params(alpha=50, horizon_h=24))
    b.add_base_station(np.nan, np.nan, capacity_kwh=35.1, consumption_kw=2.2, initial_kwh=1 / 3)
    b.add_charge_station(np.nan, np.nan, rate_kw=50)
    b.add_ev(0)
    b.set_distance_matrix([[0.0, 7.25], [7.5, 0.0]])  # asymmetric road distances
    return b.build()


# ------------------------------------------------------------------ JSON
def test_json_round_trip_planar(tmp_path, assert_same):
    data = generate("syn-ev6", 1, seed=3)[0]
    d = to_dict(data)
    assert d["schema"] == SCHEMA and d["version"] == 1 and "distance_km" not in d
    assert d["evs"][0]["start"] == data.cs_ids[data.ev_start_cs[0]]
    assert_same(from_dict(d), data)
    path = save_json(data, tmp_path / "x.json")
    assert_same(load_json(path), data)
    json.loads(path.read_text())  # strict JSON


def test_json_round_trip_latlon(tmp_path, assert_same):
    data = latlon_instance()
    d = to_dict(data)
    assert set(d["base_stations"][0]) == {"id", "lat", "lon", "capacity_kwh", "consumption_kw",
                                           "initial_kwh"}
    assert d["evs"][0]["start"] == "shinjuku" and "distance_km" not in d
    assert_same(load_json(save_json(data, tmp_path / "ll.json")), data)
    assert 0.5 < data.distance_km[0, 1] < 2.0  # haversine km, about 1.4 km


def test_json_round_trip_matrix(tmp_path, assert_same):
    data = matrix_instance()
    d = to_dict(data)
    assert "x" not in d["base_stations"][0] and d["distance_km"] == [[0.0, 7.25], [7.5, 0.0]]
    back = load_json(save_json(data, tmp_path / "m.json"))
    assert_same(back, data)
    assert back.params.alpha == 50 and back.horizon_h == 24


def test_json_planar_with_road_distances(assert_same):
    data = generate("syn-ev6", 1)[0]
    road = data.distance_km * 1.3
    data = data.replace(distance_km=road)
    d = to_dict(data)
    assert "distance_km" in d
    back = from_dict(d)
    assert_same(back, data)
    assert np.array_equal(back.distance_km, road)


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # stateless fixture
@given(preset=st.sampled_from(["syn-ev6", "syn-ev-3", "syn-bs-4", "real-like-ev6"]),
       seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10**6))
def test_json_round_trip_property(preset, seed, index, assert_same):
    data = generate_instance(preset, seed, index)
    assert_same(loads(dumps(data)), data)


def test_json_defaults_minimal_file():
    d = {
        "schema": SCHEMA, "version": 1,
        "base_stations": [{"x": 3, "y": 4, "capacity_kwh": 11.7, "consumption_kw": 1.5,
                           "initial_kwh": 5}],
        "charge_stations": [{"x": 0, "y": 0, "rate_kw": 50}, {"id": "slow", "x": 9, "y": 0,
                                                              "rate_kw": 3, "chargers": 2}],
        "evs": [{"start": "slow", "capacity_kwh": 60, "consumption_kwh_per_km": 0.161,
                 "discharge_kw": 10, "initial_kwh": 48}, {"start": 0, "capacity_kwh": 60,
                 "consumption_kwh_per_km": 0.161, "discharge_kw": 10, "initial_kwh": 48}],
        "params": {"horizon_h": 24},
    }
    data = from_dict(d)
    assert data.bs_ids == ("bs0",) and data.cs_ids == ("cs0", "slow") and data.ev_ids == ("ev0", "ev1")
    assert data.cs_chargers.tolist() == [1, 2] and data.ev_start_cs.tolist() == [1, 0]
    assert data.params == Params(horizon_h=24) and data.coordinates == "planar" and data.name == ""
    assert data.distance_km[0, 1] == 5.0


def test_bundled_example_loads():
    data = load_json(example_path())
    assert data.name == "syn-ev6/seed0/0" and (data.n_ev, data.n_bs, data.n_cs) == (6, 50, 12)
    ref = generate("syn-ev6", 1, seed=0)[0]
    assert np.array_equal(data.bs_initial_kwh, ref.bs_initial_kwh)
    assert np.array_equal(data.distance_km, ref.distance_km)


# --------------------------------------------------------- bad JSON files
@pytest.fixture
def good():
    return to_dict(generate("syn-ev-3", 1)[0])


def test_not_json(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("{not json")
    rejects(lambda: load_json(path), "bad.json", "not valid JSON")
    path.write_bytes(b"\xff\xfe\x00garbage")
    rejects(lambda: load_json(path), "bad.json", "not valid JSON")
    rejects(lambda: loads("[1, 2]"), "expected a JSON object")
    rejects(lambda: loads('{"a": NaN}'), "NaN")


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_json(tmp_path / "nope.json")


def test_wrong_schema_and_version(good):
    rejects(lambda: from_dict({**good, "schema": "other"}), "field 'schema' = 'other'")
    rejects(lambda: from_dict({k: v for k, v in good.items() if k != "schema"}),
            "field 'schema' is missing")
    rejects(lambda: from_dict({**good, "version": 2}), "field 'version' = 2 is not supported")
    rejects(lambda: from_dict({**good, "version": "1"}), "field 'version' = '1'")


def test_unknown_keys(good):
    rejects(lambda: from_dict({**good, "params": {"alpha": 1, "alhpa": 2}}),
            "params: unknown field 'alhpa'")
    rejects(lambda: from_dict({**good, "extra": 1}), "instance: unknown field 'extra'")
    good["charge_stations"][1]["charger"] = 2
    rejects(lambda: from_dict(good), "charge_stations[1] (id 'cs1'): unknown field 'charger'")


def test_a_misspelt_key_is_named_not_reported_missing(good):
    # regression: 'capacity_kWh' was reported only as "field 'capacity_kwh' is missing"
    bs = good["base_stations"][2]
    bs["capacity_kWh"] = bs.pop("capacity_kwh")
    rejects(lambda: from_dict(good), "base_stations[2] (id 'bs2'): unknown field 'capacity_kWh'",
            "did you mean 'capacity_kwh'?")
    rejects(lambda: from_dict({**good, "params": {"alhpa": 2}}), "did you mean 'alpha'?")


def test_positions_follow_coordinates_kind(good):
    rejects(lambda: from_dict({**good, "coordinates": "latlon"}),
            "base_stations[0] (id 'bs0'): unknown field 'x'", "coordinates = 'latlon'")
    rejects(lambda: from_dict({**good, "coordinates": "matrix"}),
            "base_stations[0] (id 'bs0'): unknown field 'x'")
    rejects(lambda: from_dict({**good, "coordinates": "polar"}), "field 'coordinates' = 'polar'")
    # regression: a list or an object gave "unhashable type" tracebacks
    rejects(lambda: from_dict({**good, "coordinates": []}), "field 'coordinates' = []")
    rejects(lambda: from_dict({**good, "coordinates": {}}), "field 'coordinates' = {}")


def test_unknown_start_id(good):
    good["evs"][1]["start"] = "cs99"
    rejects(lambda: from_dict(good), "evs[1] (id 'ev1'): field 'start' = 'cs99' is not a charge station id")


def test_bad_start_type(good):
    good["evs"][0]["start"] = 1.0
    rejects(lambda: from_dict(good), "evs[0] (id 'ev0'): field 'start' = 1.0")


def test_string_for_number(good):
    good["base_stations"][3]["capacity_kwh"] = "35.1"
    rejects(lambda: from_dict(good),
            "base_stations[3] (id 'bs3'): field 'capacity_kwh' = '35.1' must be a number")


def test_bool_for_number(good):
    good["evs"][2]["discharge_kw"] = True
    rejects(lambda: from_dict(good), "evs[2] (id 'ev2'): field 'discharge_kw' = True must be a number")
    good["evs"][2]["discharge_kw"] = 10
    good["params"]["alpha"] = False
    rejects(lambda: from_dict(good), "params: field 'alpha' = False must be a number")


def test_missing_field(good):
    del good["charge_stations"][0]["rate_kw"]
    rejects(lambda: from_dict(good), "charge_stations[0] (id 'cs0'): field 'rate_kw' is missing")
    good["charge_stations"][0]["rate_kw"] = 50
    del good["evs"]
    rejects(lambda: from_dict(good), "instance: field 'evs' is missing")


def test_negative_value_via_json(good):
    good["base_stations"][2]["consumption_kw"] = -1
    rejects(lambda: from_dict(good),
            "base_stations[2] (id 'bs2'): field 'consumption_kw' = -1.0 must be > 0")


def test_bad_chargers_and_ids(good):
    good["charge_stations"][0]["chargers"] = 1.5
    rejects(lambda: from_dict(good), "charge_stations[0] (id 'cs0'): field 'chargers' = 1.5")
    good["charge_stations"][0]["chargers"] = 1
    good["charge_stations"][2]["id"] = "cs0"
    rejects(lambda: from_dict(good), "charge_stations[2] (id 'cs0'): field 'id' = 'cs0' repeats charge_stations[0]")
    good["charge_stations"][2]["id"] = 7
    rejects(lambda: from_dict(good), "charge_stations[2] (id 7): field 'id' = 7 must be a non-empty string")


def test_bad_distance_matrix_json(good):
    n = len(good["base_stations"]) + len(good["charge_stations"])
    rows = [[0.0] * n for _ in range(n)]
    rows[0][1] = "3"
    rejects(lambda: from_dict({**good, "distance_km": rows}), "field 'distance_km' [0][1] = '3'")
    rows[0][1] = 3.0
    rows[2] = rows[2][:-1]
    rejects(lambda: from_dict({**good, "distance_km": rows}), "field 'distance_km' row 2")
    rejects(lambda: from_dict({**good, "distance_km": [[0.0]]}), "has shape (1, 1)")


# ----------------------------------------------------------------- batches
def test_batch_round_trip(tmp_path, assert_same):
    data = generate("syn-ev12s", 5, seed=2, chargers=2)
    path = save_batch(data, tmp_path / "train.bin")  # written to exactly that path
    assert path == tmp_path / "train.bin" and path.exists()
    back = load_batch(path)
    assert len(back) == 5
    for a, b in zip(back, data):
        assert_same(a, b)


def test_batch_arrays_shapes(tmp_path):
    data = generate("syn-ev6", 4, seed=1)
    arrays = load_batch_arrays(save_batch(data, tmp_path / "b.npz"))
    assert str(arrays["format"]) == BATCH_FORMAT and int(arrays["version"]) == 1
    assert arrays["bs_pos"].shape == (4, 50, 2) and arrays["bs_pos"].dtype == np.float64
    assert arrays["bs_capacity_kwh"].shape == (4, 50) and arrays["cs_pos"].shape == (4, 12, 2)
    assert arrays["cs_rate_kw"].shape == (4, 12) and arrays["cs_chargers"].dtype == np.int64
    assert arrays["ev_start_cs"].shape == (4, 6) and arrays["ev_initial_kwh"].dtype == np.float64
    assert arrays["names"].tolist() == [d.name for d in data]
    assert Params(**json.loads(str(arrays["params_json"]))) == data[0].params
    assert "distance_km" not in arrays  # planar: recomputed from positions
    dist = load_batch_arrays(tmp_path / "b.npz", distances=True)["distance_km"]
    assert dist.shape == (4, 62, 62)
    assert np.array_equal(dist, np.stack([d.distance_km for d in data]))
    assert np.array_equal(arrays["bs_initial_kwh"][2], data[2].bs_initial_kwh)


def test_batch_matrix_and_latlon(tmp_path, assert_same):
    m = matrix_instance()
    arrays = load_batch_arrays(save_batch([m, m], tmp_path / "m.npz"))
    assert arrays["distance_km"].shape == (2, 2, 2)
    assert_same(load_batch(tmp_path / "m.npz")[1], m)
    ll = latlon_instance()
    save_batch([ll], tmp_path / "ll.npz")
    assert_same(load_batch(tmp_path / "ll.npz")[0], ll)
    arrays = load_batch_arrays(tmp_path / "ll.npz")
    assert np.array_equal(batch_distances_km(arrays)[0], ll.distance_km)


def test_batch_mismatches(tmp_path):
    a = generate("syn-ev6", 2)
    b = generate("syn-ev12", 1)[0]
    rejects(lambda: save_batch([*a, b], tmp_path / "x.npz"),
            "instances[2] (name 'syn-ev12/seed0/0')", "(50, 12, 12)", "(50, 12, 6)")
    rejects(lambda: save_batch([a[0], a[1].with_horizon(24)], tmp_path / "x.npz"),
            "instances[1] (name 'syn-ev6/seed0/1'): params differ", "horizon_h = 24.0 vs 12.0")
    rejects(lambda: save_batch([], tmp_path / "x.npz"), "no instance")


def test_bad_batch_files(tmp_path):
    text = tmp_path / "t.npz"
    text.write_text("hello")
    # (numpy's own message suggested loading pickles)
    message = rejects(lambda: load_batch(text), "not an evrp-eps batch file",
                      "not an .npz archive")
    assert "pickle" not in message
    npy = tmp_path / "a.npy"
    np.save(npy, np.zeros(3))
    rejects(lambda: load_batch_arrays(npy), "not an evrp-eps batch file")
    other = tmp_path / "o.npz"
    np.savez(other, format=np.array("something"))
    rejects(lambda: load_batch_arrays(other), "field 'format' = 'something'")
    np.savez(other, format=np.array(BATCH_FORMAT), version=np.array(1))
    rejects(lambda: load_batch_arrays(other), "is missing")
    # regressions: "version = array(2)"; extra keys taken; NaN "must be > 0"; a short
    # field left another named
    good = tmp_path / "g.npz"
    save_batch(generate("syn-ev6", 2), good)
    arrays = dict(np.load(good))
    np.savez(other, **{**arrays, "version": np.array(2)})
    rejects(lambda: load_batch_arrays(other), "field 'version' = 2 is not supported")
    np.savez(other, **{**arrays, "bs_capacity": arrays["bs_capacity_kwh"]})
    rejects(lambda: load_batch_arrays(other), "unknown field 'bs_capacity'",
            "did you mean 'bs_capacity_kwh'")
    nan = arrays["bs_capacity_kwh"].copy()
    nan[0, 0] = np.nan
    np.savez(other, **{**arrays, "bs_capacity_kwh": nan})
    rejects(lambda: load_batch(other), "field 'capacity_kwh' = nan must be finite")
    np.savez(other, **{**arrays, "bs_capacity_kwh": arrays["bs_capacity_kwh"][:, :10]})
    rejects(lambda: load_batch(other), "'bs_capacity_kwh' gives 10 entries")
    with pytest.raises(FileNotFoundError):
        load_batch(tmp_path / "none.npz")


def test_documented_example_parses():
    import re
    from pathlib import Path

    doc = Path(__file__).resolve().parents[2] / "docs" / "instance-format.md"
    if not doc.exists():
        pytest.skip("docs not present (installed package)")
    block = re.search(r"```json\n(.*?)```", doc.read_text(), re.S).group(1)
    data = loads(block)
    assert data.name == "two-stations" and data.horizon_h == 24 and data.cs_chargers.tolist() == [1, 2]
    assert data.ev_start_cs.tolist() == [0, 1] and data.distance_km[0, 2] == 5.0


def test_integers_too_large_for_a_float_are_named(good):
    # regression: 'alpha': 1 followed by 400 zeros raised OverflowError in 15 fields,
    # 'chargers': 10**20 "Python int too large to convert to C long"
    rejects(lambda: loads(json.dumps({**good, "params": {"alpha": 10**400}})),
            "params: field 'alpha' = an integer of 401 digits is too large")
    bs = copy.deepcopy(good)
    bs["base_stations"][1]["capacity_kwh"] = 10**400
    rejects(lambda: loads(json.dumps(bs)), "base_stations[1] (id 'bs1'): field 'capacity_kwh'",
            "is too large (an integer of 401 digits)")
    cs = copy.deepcopy(good)
    cs["charge_stations"][0]["chargers"] = 10**20
    rejects(lambda: loads(json.dumps(cs)), "field 'chargers'", "a whole number of at most")
    # regression: 2.0 was "must be an integer", though numbers may be written as decimals
    cs["charge_stations"][0]["chargers"] = 2.0
    assert loads(json.dumps(cs)).cs_chargers[0] == 2
    cs["charge_stations"][0]["chargers"] = 2.5
    rejects(lambda: loads(json.dumps(cs)), "field 'chargers' = 2.5 must be a whole number")
    # regression: no CS at all was "field 'start' = ... is not a charge station id"
    cs["charge_stations"] = []
    rejects(lambda: loads(json.dumps(cs)), "charge_stations: none given")
    ev = copy.deepcopy(good)
    ev["evs"][0]["start"] = 10**30
    rejects(lambda: loads(json.dumps(ev)), "evs[0] (id 'ev0'): field 'start'")


def test_json_nested_too_deeply_is_one_line():
    # regression: 100,000 nested lists raised RecursionError
    rejects(lambda: loads('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}"), "nested too deeply")


def test_regression_an_integer_of_5000_digits_is_one_line_without_python_advice():
    message = rejects(lambda: loads('{"a": ' + "9" * 5000 + "}"),
                      "not valid JSON for an instance: it holds an integer of thousands")
    assert "set_int_max_str_digits" not in message


def test_huge_coordinates_are_refused_before_any_distance(good, recwarn):
    # regression: x = 1e308 printed a numpy overflow warning before the error
    good["base_stations"][0]["x"] = 1e308
    rejects(lambda: from_dict(good), "base_stations[0] (id 'bs0'): field 'x' = 1e+308",
            "within +-1e+06 km")
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_a_horizon_beyond_30_days_is_refused(good):
    # regression: horizon_h = 1e5 ran for 48 s, 1e308 overflowed the step cap
    for horizon in (1e5, 1e308):
        rejects(lambda: from_dict({**good, "params": {"horizon_h": horizon}}),
                "params: field 'horizon_h'", "must be at most 720 h")
    assert from_dict({**good, "params": {"horizon_h": 720}}).params.horizon_h == 720.0


def test_a_downtime_weight_that_makes_obj_infinite_is_refused(good):
    # regression: alpha = 1e308 gave obj inf, and Rand's warm-up a numba typing traceback
    rejects(lambda: from_dict({**good, "params": {"alpha": 1e308}}),
            "params: field 'alpha' = 1e+308 must be at most 1e+09")
    rejects(lambda: from_dict({**good, "params": {"dist_scale_km": 1e-300}}),
            "params: field 'dist_scale_km' = 1e-300 must be at least 0.001 km")
    assert from_dict({**good, "params": {"alpha": 1e9}}).params.alpha == 1e9


def test_the_largest_weight_still_gives_a_finite_obj():
    from evrp_eps.problem import Builder, Params
    from evrp_eps.solvers import Noop, solve

    b = Builder(Params(alpha=1e9, dist_scale_km=1e-3, horizon_h=720.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(100, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=0.0)
    b.add_ev(cs)
    obj = solve(b.build(), Noop()).metrics.obj
    assert obj == pytest.approx(1e9)  # down all the time: alpha * 1


def test_a_name_must_be_a_string(good):
    good["base_stations"][0]["name"] = 5
    rejects(lambda: from_dict(good), "base_stations[0] (id 'bs0'): field 'name' = 5 must be a "
                                     "string")


def test_regression_a_failed_batch_write_leaves_the_old_file(tmp_path, monkeypatch):
    """save_batch wrote straight to the target: a full disk replaced a good batch by a
    cut-off one, which then read as "field 'bs_pos' is missing"."""
    from evrp_eps.problem import io

    path = tmp_path / "b.npz"
    io.save_batch(generate("syn-ev6", 2, seed=0), path)
    before = path.read_bytes()

    def full_disk(fh, **arrays):
        fh.write(b"PK\x03\x04 half a zip")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(io.np, "savez_compressed", full_disk)
    with pytest.raises(OSError, match="cannot write .*b.npz: No space left on device"):
        io.save_batch(generate("syn-ev6", 3, seed=1), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["b.npz"]  # no temporary file left


def test_regression_an_instance_with_a_live_state_is_not_written_without_it(tmp_path):
    """ee.write dropped the live state without a word: the file read back planned
    from t = 0 (a Noop plan scored 11.76 instead of 7.51)."""
    from evrp_eps.problem.state_io import load_state, save_state
    from evrp_eps.solvers import solve, state_at

    data = generate("syn-ev6", 1, seed=2, horizon_h=6.0)[0]
    live = state_at(solve(data, "saving"), 2.0)
    with pytest.raises(InvalidInstanceError, match="starts from a live state, which an "
                       "instance file does not hold: write the state with save_state"):
        save_json(live, tmp_path / "s.json")
    assert not (tmp_path / "s.json").exists()
    with pytest.raises(InvalidInstanceError, match="batch: instance 0 .* starts from a live "
                       "state, which a batch file does not hold"):
        save_batch([live], tmp_path / "s.npz")
    # what the message says to do keeps both
    save_json(live.with_start(None), tmp_path / "i.json")
    save_state(live, tmp_path / "state.json")
    again = load_state(tmp_path / "state.json", load_json(tmp_path / "i.json"))
    assert again.start == live.start


def test_regression_a_key_given_twice_is_refused_not_the_last_taken(tmp_path, good):
    """json kept the last of two values for one field: a hand-edited file with
    "capacity_kwh": 46.8, "capacity_kwh": 40.0 solved with 40 without a word."""
    text = json.dumps(good).replace('"name": ', '"name": "x", "name": ', 1)
    rejects(lambda: loads(text), "not a valid instance: the key 'name' is given twice in one "
                                 "object")
    path = tmp_path / "i.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(good).encode())  # (a BOM is read)
    load_json(path)


def test_regression_bad_params_of_a_batch_name_the_file(tmp_path):
    path = save_batch(generate("syn-ev6", 1, seed=0), tmp_path / "b.npz")
    arrays = dict(np.load(path))
    arrays["params_json"] = np.array(json.dumps({"horizon_h": -3.0}))
    np.savez(path, **arrays)
    rejects(lambda: load_batch(path), "b.npz: params: field 'horizon_h' = -3.0 must be > 0")


def test_regression_writing_under_a_file_names_the_path_given(tmp_path):
    """The error named the temporary file beside the target ('.s.1234.tmp.json'), from
    the clean-up that failed too, not the path the user gave."""
    from evrp_eps.problem.io import write_text_atomic

    (tmp_path / "f.json").write_text("{}")
    with pytest.raises(OSError) as info:
        write_text_atomic(tmp_path / "f.json" / "s.json", "x")
    assert info.value.strerror == f"cannot write {tmp_path / 'f.json' / 's.json'}: Not a directory"


def test_regression_a_batch_is_not_written_under_a_json_name(tmp_path):
    """save_batch(.., 'c.json') wrote a zip that every reader then took for a JSON
    instance ("not valid JSON: not UTF-8 text"); one instance gave "'ProblemData' object
    is not iterable"."""
    data = generate("syn-ev6", 1, seed=0)
    with pytest.raises(ValueError, match="'.*c.json' ends in .json, but a batch is an .npz"):
        save_batch(data, tmp_path / "c.json")
    with pytest.raises(TypeError, match="save_batch takes a list of instances"):
        save_batch(data[0], tmp_path / "c.npz")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("typed, meant", [
    ("bs-4", "bs-04"),  # (difflib's closest spelling is 'bs-14')
    ("BS_04", "bs-04"), ("truck1", "truck-1"), ("bs 15", "bs-15"), ("Bs-14", "bs-14")])
def test_regression_the_id_meant_is_the_one_equal_but_for_zeros_and_separators(typed, meant):
    from evrp_eps.problem.io import closest_id

    assert closest_id(typed, ["bs-01", "bs-04", "bs-14", "bs-15", "truck-1"]) == meant
