"""ProblemData validation (SPEC §1-§3) and the Builder."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from evrp_eps.problem import Builder, Params
from evrp_eps.problem.io import from_dict, to_dict

from helpers import rejects


# ------------------------------------------------------------- rejected cases
def test_missing_field_via_json(tiny):
    d = to_dict(tiny)
    del d["base_stations"][1]["capacity_kwh"]
    rejects(lambda: from_dict(d), "base_stations[1] (id 'bs1'): field 'capacity_kwh' is missing")


def test_negative_bs_capacity(tiny):
    rejects(lambda: tiny.replace(bs_capacity_kwh=[11.7, -1.0]),
            "base_stations[1] (id 'bs1'): field 'capacity_kwh' = -1.0 must be > 0")


def test_negative_bs_consumption(tiny):
    rejects(lambda: tiny.replace(bs_consumption_kw=[-0.5, 3.0]),
            "base_stations[0] (id 'bs0'): field 'consumption_kw' = -0.5 must be > 0")


def test_negative_bs_initial_battery(tiny):
    rejects(lambda: tiny.replace(bs_initial_kwh=[5.0, -2.0]),
            "base_stations[1] (id 'bs1'): field 'initial_kwh' = -2.0 must be >= 0")


def test_negative_ev_initial_battery(tiny):
    rejects(lambda: tiny.replace(ev_initial_kwh=[48.0, -1.0]),
            "evs[1] (id 'ev1'): field 'initial_kwh' = -1.0 must be >= 0")


def test_negative_cs_rate(tiny):
    rejects(lambda: tiny.replace(cs_rate_kw=[50.0, -3.0]),
            "charge_stations[1] (id 'cs1'): field 'rate_kw' = -3.0 must be > 0")


def test_bs_initial_above_fill_ceiling(tiny):
    # gamma * 11.7 = 9.36 kWh
    rejects(lambda: tiny.replace(bs_initial_kwh=[9.5, 20.0]),
            "base_stations[0] (id 'bs0'): field 'initial_kwh' = 9.5", "gamma")


def test_bs_initial_at_fill_ceiling_is_accepted(tiny):
    assert tiny.replace(bs_initial_kwh=[0.8 * 11.7, 0.0]).bs_initial_kwh[0] == 0.8 * 11.7


def test_ev_initial_above_capacity(tiny):
    rejects(lambda: tiny.replace(ev_initial_kwh=[61.0, 30.0]),
            "evs[0] (id 'ev0'): field 'initial_kwh' = 61.0", "capacity_kwh")


def test_discharge_not_above_bs_consumption(tiny):
    msg = rejects(lambda: tiny.replace(ev_discharge_kw=[10.0, 3.0]),
                  "evs[1] (id 'ev1'): field 'discharge_kw' = 3.0", "base_stations[1] (id 'bs1')")
    assert "3.0" in msg


def test_bs_out_of_reach_of_every_fast_cs(tiny_builder):
    tiny_builder.add_base_station(200, 0, capacity_kwh=11.7, consumption_kw=1.5, id="far")
    rejects(tiny_builder.build, "base_stations[2] (id 'far'): out of reach of every fast CS",
            "evs[0] (id 'ev0')")


def test_a_bs_one_ev_cannot_reach_is_valid_and_never_visitable_for_it(tiny_builder):
    """Regression: one EV short of range for a BS made the instance invalid; now only a
    BS that no EV can serve is. 30 km east and back: 60 km * 0.161 = 9.66 kWh, above
    the 8 kWh ceiling of a 10 kWh EV, within reach of a 60 kWh one."""
    from evrp_eps.simulation.simulator import BatchSimulator

    tiny_builder.add_base_station(30, 0, capacity_kwh=11.7, consumption_kw=1.5, id="east")
    tiny_builder.add_ev(0, capacity_kwh=10.0, initial_kwh=8.0, id="small")
    data = tiny_builder.build()
    assert data.out_of_reach() == [(2, 2)]
    sim = BatchSimulator(data)
    for _ in range(200):  # every decision of the small EV: 'east' is never allowed
        if sim.all_done:
            break
        mask = sim.action_mask()[0]
        if sim.selected_ev[0] == 2:
            assert not mask[2]
        sim.step(np.array([int(np.flatnonzero(mask)[-1])]))


def test_ev_cannot_reach_a_fast_cs_from_its_start(tiny_builder):
    tiny_builder.add_charge_station(500, 0, rate_kw=3, id="remote")
    tiny_builder.add_ev(2, id="stuck")
    rejects(tiny_builder.build, "evs[2] (id 'stuck'): field 'initial_kwh' = 48.0",
            "'remote'")


def test_no_fast_cs(tiny):
    rejects(lambda: tiny.replace(cs_rate_kw=[3.0, 3.0]), "no fast charge station",
            "min_fast_rate_kw")


def test_bad_distance_matrix_shape(tiny):
    rejects(lambda: tiny.replace(distance_km=np.zeros((3, 3))),
            "field 'distance_km' has shape (3, 3), expected (4, 4)")


def test_ragged_distance_matrix(tiny):
    rejects(lambda: tiny.replace(distance_km=[[0, 1], [1]]), "field 'distance_km'")


def test_negative_distance(tiny):
    dist = tiny.distance_km.copy()
    dist[1, 2] = -1.0
    rejects(lambda: tiny.replace(distance_km=dist), "field 'distance_km' [1][2] = -1.0")


def test_nonzero_diagonal(tiny):
    dist = tiny.distance_km.copy()
    dist[2, 2] = 1.0
    rejects(lambda: tiny.replace(distance_km=dist), "field 'distance_km' [2][2] = 1.0 must be 0")


def test_start_cs_index_out_of_range(tiny):
    rejects(lambda: tiny.replace(ev_start_cs=[0, 2]),
            "evs[1] (id 'ev1'): field 'start' = 2 is not a CS index in [0, 2)")
    rejects(lambda: tiny.replace(ev_start_cs=[-1, 0]), "evs[0] (id 'ev0'): field 'start' = -1")


def test_non_integer_start(tiny):
    rejects(lambda: tiny.replace(ev_start_cs=[0.5, 0]), "field 'ev_start_cs'", "integers")
    rejects(lambda: tiny.replace(ev_start_cs=[np.inf, 0]), "field 'ev_start_cs'", "integers")


def test_zero_chargers(tiny):
    rejects(lambda: tiny.replace(cs_chargers=[1, 0]),
            "charge_stations[1] (id 'cs1'): field 'chargers' = 0 must be >= 1")


def test_duplicate_ids(tiny):
    rejects(lambda: tiny.replace(cs_ids=("a", "a")), "field 'cs_ids' repeats id 'a'")


def test_regression_an_id_naming_both_a_bs_and_a_cs_is_refused(tiny):
    # it made the road matrix give the BS the CS's row, and state files name nodes by id
    rejects(lambda: tiny.replace(bs_ids=("depot", "bs1"), cs_ids=("depot", "cs1")),
            "instance: id 'depot' names both a base station and a charge station")


def test_regression_a_wait_shorter_than_a_minute_is_refused():
    # a microsecond wait over 30 days asked for 515 GiB of episode record
    rejects(lambda: Params(t_wait_h=1e-6), "params: field 't_wait_h' = 1e-06 must be at least")
    assert Params(t_wait_h=1 / 60).t_wait_h == 1 / 60


def test_regression_a_visit_of_no_time_is_refused():
    """With no preparation and clean-up at BSs, Greed shuttled between two BSs at one
    place in ever shorter discharges (a step-cap error); at CSs, a full EV's visit of
    0 h put it in a tie the vehicle selector broke against the EV order."""
    rejects(lambda: Params(t_pre_bs_h=0.0, t_cln_bs_h=0.0),
            "params: fields 't_pre_bs_h' + 't_cln_bs_h' = 0.0 h must be at least")
    rejects(lambda: Params(t_pre_cs_h=0.0, t_cln_cs_h=0.0), "'t_pre_cs_h' + 't_cln_cs_h'")
    assert Params(t_pre_bs_h=0.0, t_cln_bs_h=1 / 60).t_cln_bs_h == 1 / 60  # one alone may be 0


def test_bad_params():
    rejects(lambda: Params(mu=0.9), "params: field 'mu' = 0.9")
    rejects(lambda: Params(horizon_h=0), "params: field 'horizon_h' = 0.0 must be > 0")
    rejects(lambda: Params(alpha=True), "params: field 'alpha' = True must be a number")


def test_matrix_coordinates_need_distances(tiny):
    rejects(lambda: tiny.replace(coordinates="matrix", distance_km=None),
            "'distance_km' is missing")


# ---------------------------------------------------------------- happy paths
def test_builder_happy_path_exact_distances(tiny):
    assert (tiny.n_bs, tiny.n_cs, tiny.n_ev, tiny.n_nodes) == (2, 2, 2, 4)
    # nodes: bs0 (3,4), bs1 (0,10), cs0 (0,0), cs1 (10,0)
    assert tiny.distance_km[0, 2] == 5.0
    assert tiny.distance_km[1, 2] == 10.0
    assert tiny.distance_km[2, 3] == 10.0
    assert tiny.distance_km[0, 1] == np.sqrt(45.0)
    assert np.array_equal(tiny.distance_km, tiny.distance_km.T)
    assert np.all(np.diag(tiny.distance_km) == 0)
    assert tiny.bs_ids == ("bs0", "bs1") and tiny.cs_ids == ("cs0", "cs1")
    assert tiny.ev_ids == ("ev0", "ev1") and tiny.name == "tiny"
    assert tiny.cs_is_fast.tolist() == [True, False]
    assert tiny.dist_to_fast_cs_km.tolist() == [5.0, 10.0, 0.0, 10.0]
    assert tiny.cs_chargers.tolist() == [1, 2] and tiny.cs_chargers.dtype == np.int64
    assert tiny.ev_initial_kwh.tolist() == [48.0, 30.0]  # default beta * Q_ev
    assert tiny.ev_start_cs.tolist() == [0, 1]
    assert tiny.node_id(1) == "bs1" and tiny.node_id(3) == "cs1"


def test_builder_defaults_and_road_distances():
    b = Builder(params=Params(gamma=0.5))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(1, 0, capacity_kwh=10, consumption_kw=1)
    b.add_ev(cs)
    b.set_distance_matrix([[0, 2.5], [2.5, 0]])
    data = b.build()
    assert data.bs_initial_kwh.tolist() == [5.0]  # gamma * capacity
    assert data.distance_km.tolist() == [[0, 2.5], [2.5, 0]]


def test_with_horizon_keeps_validation(tiny):
    t24 = tiny.with_horizon(24)
    assert t24.horizon_h == 24.0 and tiny.horizon_h == 12.0
    assert np.array_equal(t24.distance_km, tiny.distance_km)
    rejects(lambda: tiny.with_horizon(-1), "params: field 'horizon_h' = -1.0 must be > 0")


def test_with_chargers_keeps_validation(tiny):
    assert tiny.with_chargers(3).cs_chargers.tolist() == [3, 3]
    assert tiny.with_chargers([2, 1]).cs_chargers.tolist() == [2, 1]
    rejects(lambda: tiny.with_chargers(0), "field 'chargers' = 0 must be >= 1")


def test_replace_keeps_validation_and_recomputes_distances(tiny):
    moved = tiny.replace(bs_pos=[[6, 8], [0, 10]])
    assert moved.distance_km[0, 2] == 10.0
    rejects(lambda: tiny.replace(bs_capacity_kwh=[0.0, 46.8]), "field 'capacity_kwh' = 0.0")
    assert tiny.with_params(alpha=5).params.alpha == 5.0


def test_arrays_are_read_only(tiny):
    for name in ("bs_pos", "bs_capacity_kwh", "cs_rate_kw", "cs_chargers", "ev_start_cs",
                 "ev_initial_kwh", "distance_km"):
        arr = getattr(tiny, name)
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 1


def test_construction_copies_inputs(tiny):
    caps = np.array([11.7, 46.8])
    data = tiny.replace(bs_capacity_kwh=caps)
    caps[0] = -1.0
    assert data.bs_capacity_kwh[0] == 11.7
    with pytest.raises(dataclasses.FrozenInstanceError):
        data.name = "other"  # type: ignore[misc]


def test_tiny_is_deep_copyable(tiny):
    assert copy.deepcopy(tiny).name == tiny.name


# regressions: values the API took that the file reader refuses (written, never read
# back), or silently changed
@pytest.mark.parametrize("change, fragments", [
    (dict(bs_ids=(5, "bs1")), ["'bs_ids' holds id 5", "non-empty strings"]),
    (dict(ev_ids=("",)), ["'ev_ids' holds id ''"]),
    # (regression: control characters reached figures, schedules and HTML raw; an id
    # of spaces could not be named in a CSV or state file, which strip cells)
    (dict(ev_ids=("   ",)), ["'ev_ids' holds id '   '", "not only spaces"]),
    (dict(bs_ids=("bs\n0", "bs1")), ["base_stations[0] (id 'bs\\n0'): the id holds a "
                                      "control character"]),
    (dict(bs_names=("Tower\tB\x00", "")), ["base_stations[0] (id 'bs0'): field 'name' = "
                                             "'Tower\\tB\\x00' holds a control character"]),
    (dict(bs_capacity_kwh=[1.0, [2.0, 3.0]]), ["field 'bs_capacity_kwh' cannot be read as "
                                                "numbers"]),
    (dict(name="city\r"), ["'name' = 'city\\r' holds a control character"]),
    (dict(cs_ids="ab"), ["'cs_ids' = 'ab' must be a sequence of ids"]),
    (dict(name=5), ["field 'name' = 5 must be a string"]),
    (dict(cs_chargers=[1, 2**62]), ["'chargers' = 4611686018427387904 must be <= "
                                    "9007199254740992"]),
])
def test_ids_names_and_chargers_a_file_could_not_hold_are_refused(tiny, change, fragments):
    rejects(lambda: tiny.replace(**change), *fragments)


@pytest.mark.parametrize("add, fragments", [
    (lambda b, cs: b.add_charge_station(1, 1, rate_kw=50, chargers=1.5),
     ["builder: charge station 1: chargers = 1.5 must be a whole number"]),
    (lambda b, cs: b.add_charge_station(1, 1, rate_kw=50, chargers=True),
     ["chargers = True must be a whole number"]),
    (lambda b, cs: b.add_ev(start_cs=True), ["builder: EV 1: start_cs = True must be a whole"]),
    (lambda b, cs: b.add_ev(cs, capacity_kwh=True), ["capacity_kwh = True must be a number"]),
    (lambda b, cs: b.add_base_station(0, "5", capacity_kwh=10, consumption_kw=1),
     ["builder: base station 1: y = '5' must be a number"]),
])
def test_the_builder_refuses_values_it_used_to_truncate_or_take_as_numbers(add, fragments):
    b = Builder()
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(5, 0, capacity_kwh=11.7, consumption_kw=1.5)
    b.add_ev(cs)
    rejects(lambda: add(b, cs), *fragments)


def test_regression_builder_params_of_another_type_are_named():
    # a dict failed later, when building, with "'dict' object has no attribute 'gamma'"
    with pytest.raises(TypeError, match=r"builder: params = \{'horizon_h': 5\} must be a "
                                        r"Params, e.g. Params\(horizon_h=5\)"):
        Builder(params={"horizon_h": 5})


def test_regression_a_matrix_instance_has_no_positions_in_memory_as_in_its_file(tmp_path):
    # the builder kept the x, y it was given, a file read back had NaN: the two differed
    from evrp_eps.problem.io import load_json, save_json
    b = Builder(coordinates="matrix")
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(3, 4, capacity_kwh=11.7, consumption_kw=1.5)
    b.add_ev(cs)
    b.set_distance_matrix([[0, 5], [5, 0]])
    data = b.build()
    assert np.isnan(data.bs_pos).all() and np.isnan(data.cs_pos).all()
    back = load_json(save_json(data, tmp_path / "m.json"))
    np.testing.assert_array_equal(back.bs_pos, data.bs_pos)
    np.testing.assert_array_equal(back.distance_km, data.distance_km)


def test_numpy_numbers_are_numbers_for_params_and_the_builder(tiny):
    assert tiny.with_horizon(np.int64(24)).horizon_h == 24.0
    assert Params(horizon_h=np.float32(5)).horizon_h == 5.0
    b = Builder()
    cs = b.add_charge_station(np.float64(0), 0, rate_kw=np.int64(50), chargers=np.int32(2))
    b.add_base_station(5, 0, capacity_kwh=np.float32(11.7), consumption_kw=1.5)
    b.add_ev(np.int64(cs))
    data = b.build()
    assert data.cs_chargers.tolist() == [2] and data.cs_rate_kw.tolist() == [50.0]


def test_regression_an_instance_s_arrays_cannot_be_made_writeable_again(tiny):
    """Each array owned its buffer, so `a.flags.writeable = True` worked, and a solve
    then scored obj 2.8 instead of 30.9 for the changed, no longer validated, data;
    unpickled and deep-copied instances (worker processes) came back writeable."""
    import pickle

    for data in (tiny, pickle.loads(pickle.dumps(tiny)), copy.deepcopy(tiny)):
        for name in ("bs_initial_kwh", "distance_km", "cs_chargers", "bs_pos"):
            array = getattr(data, name)
            assert not array.flags.writeable, name
            with pytest.raises(ValueError, match="cannot set WRITEABLE flag"):
                array.flags.writeable = True


@pytest.mark.parametrize("change, fragment", [
    (lambda d: dict(bs_capacity_kwh=[str(x) for x in d.bs_capacity_kwh]),
     "'bs_capacity_kwh' must hold numbers, not text"),
    (lambda d: dict(bs_initial_kwh=np.ones(d.n_bs, bool)),
     "'bs_initial_kwh' must hold numbers, not true/false values"),
    (lambda d: dict(cs_chargers=np.full(d.n_cs, 1e300)),
     "'cs_chargers' holds 1e+300, too large for a count or an index"),
])
def test_regression_numbers_numpy_would_convert_are_refused(tiny, change, fragment):
    """'46.8' and True were read as 46.8 and 1.0 kWh; 1e300 chargers wrapped round to
    -9223372036854775808 in the message."""
    rejects(lambda: tiny.replace(**change(tiny)), fragment)
