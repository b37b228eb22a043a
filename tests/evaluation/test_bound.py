"""The lower bound: exact where the relaxation is tight, never above a plan, bad options named."""

from __future__ import annotations

import math

import pytest
from helpers import late_bs, three_bs, two_bs, valid_random_instance
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import evrp_eps as ee
from evrp_eps.evaluation import bound as bound_module
from evrp_eps.evaluation.bound import lower_bound
from evrp_eps.problem import Builder, Params
from evrp_eps.solvers import Exhaustive, Saving, Search, save_result, solve, state_at


def test_the_bound_is_the_optimum_where_only_the_earliest_arrival_binds():
    data = late_bs()
    best = solve(data, Exhaustive()).metrics.obj
    assert best == pytest.approx(0.205 + 25.0, abs=1e-9)
    bound = lower_bound(data, time_limit_s=600)
    assert bound.optimal
    assert bound.obj == pytest.approx(best, abs=1e-6)
    assert bound.relaxed_down == pytest.approx(0.25, abs=1e-9)  # 0.5 h of the 2 h


def test_the_linear_model_counts_visits_fractionally_and_bounds_below_the_integer_one():
    data = late_bs()
    linear = lower_bound(data, integer_visits=False)
    # the same 0.5 h down; a fraction of a visit pays only a fraction of the 20.5 km
    assert 25.0 < linear.obj < 25.205
    assert linear.optimal


def test_a_base_station_that_lasts_the_horizon_gives_a_zero_bound():
    b = Builder(Params(horizon_h=5.0))
    c0 = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=46.8, consumption_kw=1.0, initial_kwh=30.0)
    b.add_ev(c0)
    for integer in (False, True):
        assert lower_bound(b.build(), integer_visits=integer).obj == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("data", [two_bs(), two_bs(6.0), three_bs(3.0, 2)])
def test_it_stays_below_the_optimum_that_exhaustive_search_proves(data):
    best = solve(data, Exhaustive()).metrics.obj
    bound = lower_bound(data, time_limit_s=600)
    assert 0.0 <= bound.obj <= best + 1e-6


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.25, 0.5, 0.7]), st.booleans())
def test_random_instances_never_have_a_plan_below_the_bound(seed, step_h, flow):
    # heterogeneous EVs, slow and fast CSs, 1-2 chargers per CS, horizons of 1-24 h,
    # grids that do or do not divide the preparation time
    data = valid_random_instance(seed)
    assume(data is not None)
    plans = [solve(data, Saving()).metrics.obj,
             solve(data, Search(iterations=10, batch=8), seed=0).metrics.obj]
    linear = lower_bound(data, step_h=step_h, integer_visits=False, travel_flow=flow)
    # (a node limit, not a time limit, stops SCIP: the same bound on any machine)
    integer = lower_bound(data, step_h=step_h, travel_flow=flow, node_limit=5, time_limit_s=600)
    assert 0.0 <= linear.obj <= integer.obj + 1e-6
    assert integer.obj <= min(plans) + 1e-6


@pytest.mark.parametrize("seed", [1, 5, 9])
def test_moves_from_far_nodes_taken_together_only_loosen_the_bound(seed, monkeypatch):
    # (what large instances get: each node's moves come from its nearest nodes one by one)
    data = valid_random_instance(seed)
    full = lower_bound(data, integer_visits=False)
    monkeypatch.setattr(bound_module, "FLOW_SOURCES", 1)
    near = lower_bound(data, integer_visits=False)
    assert near.obj <= full.obj + 1e-6
    assert near.obj <= solve(data, Saving()).metrics.obj + 1e-6
    assert near.obj >= lower_bound(data, integer_visits=False, travel_flow=False).obj - 1e-6


@pytest.mark.parametrize("options, match", [
    ({"step_h": 0}, r"step_h = 0 must be a finite number > 0"),
    ({"step_h": math.nan}, r"step_h = nan"),
    ({"step_h": 3.0}, r"step_h = 3.0 h must be at most the horizon \(2 h\)"),
    ({"time_limit_s": -1}, r"time_limit_s = -1 must be a finite number > 0"),
    ({"node_limit": 0}, r"node_limit = 0 must lie in \[1, 9223372036854775807\]"),
    # regression: an 89 GiB MemoryError traceback
    ({"step_h": 1e-9}, r"makes 2e\+09 grid periods over 2 h, more than 2000"),
])
def test_bad_options_are_named(options, match):
    with pytest.raises(ValueError, match=match):
        lower_bound(late_bs(), **options)


def test_a_flag_given_as_a_number_is_refused():
    with pytest.raises(TypeError, match="step_h = True must be a number"):
        lower_bound(late_bs(), step_h=True)


@pytest.mark.parametrize("node_limit", [True, 2.5, "10"])
def test_a_node_limit_must_be_an_integer(node_limit):
    with pytest.raises(TypeError, match=f"node_limit = {node_limit!r} must be an integer or None"):
        lower_bound(late_bs(), node_limit=node_limit)


def test_a_node_limit_still_gives_the_optimum_where_the_root_proves_it():
    # (one node: SCIP's root, which proves the optimum of this instance)
    bound = lower_bound(late_bs(), node_limit=1, time_limit_s=600)
    assert bound.obj == pytest.approx(0.205 + 25.0, abs=1e-6)


def test_an_unknown_option_is_an_error():
    with pytest.raises(TypeError):
        lower_bound(late_bs(), time_limit=5)  # (time_limit_s is meant)


def test_a_live_start_state_is_refused():
    live = state_at(solve(two_bs(6.0), Saving()), 1.0)
    with pytest.raises(ValueError, match="bounds plans from t = 0 only"):
        lower_bound(live)


def test_regression_an_instance_without_base_stations_has_a_zero_bound():
    # the objective divided by the number of BSs: ZeroDivisionError
    data = late_bs()
    empty = data.replace(bs_pos=[], bs_capacity_kwh=[], bs_consumption_kw=[],
                         bs_initial_kwh=[], bs_ids=(), bs_names=())
    bound = lower_bound(empty)
    assert bound.obj == 0.0 and bound.optimal


PRESS_DURING_SCIP = """
import signal, sys, threading
from ortools.linear_solver import pywraplp
import evrp_eps as ee
real_solve = pywraplp.Solver.Solve
def solve_then_press(self, *args):  # 0.5 s into SCIP's solve (minutes on this one)
    threading.Timer(0.5, signal.raise_signal, (signal.SIGINT,)).start()
    return real_solve(self, *args)
pywraplp.Solver.Solve = solve_then_press
"""


def run_script(script: str):
    """``script`` run by a Python process of its own (where a Ctrl-C is a Ctrl-C: a
    test process handles signals otherwise), the tests' helpers importable."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    tests = str(Path(__file__).resolve().parents[1])
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONPATH": tests})


def test_regression_a_ctrl_c_during_scip_is_a_keyboard_interrupt():
    """SCIP caught the Ctrl-C itself, stopped and returned as if done: a script got
    "the relaxation was not solved" (or the bound of a half-solved model) instead of
    a KeyboardInterrupt. (In a script of its own: a test process handles signals
    otherwise.)"""
    run = run_script(PRESS_DURING_SCIP + """
from evrp_eps.evaluation.bound import lower_bound
try:
    lower_bound(ee.generate("syn-ev6", 1, seed=0)[0], time_limit_s=600)
except KeyboardInterrupt:
    print("KeyboardInterrupt", [t.name for t in threading.enumerate()])
""")
    assert run.returncode == 0, run.stderr[-2000:]
    # the solve's thread ended before the interrupt went on
    assert run.stdout.strip() == "KeyboardInterrupt ['MainThread']"


def test_regression_a_first_ctrl_c_within_stop_on_interrupt_returns_the_bound_so_far():
    # the Ctrl-C raised KeyboardInterrupt whatever the block, and the minutes SCIP had
    # spent were lost; SCIP's proven bound holds wherever it stops
    run = run_script(PRESS_DURING_SCIP + """
from evrp_eps.evaluation.bound import lower_bound
from evrp_eps.solvers.stop import stop_on_interrupt
with stop_on_interrupt():
    b = lower_bound(ee.generate("syn-ev6", 1, seed=0)[0], time_limit_s=600)
print(b.stopped_by, b.optimal, b.linear_solved, b.obj >= 0,
      [t.name for t in threading.enumerate()])
""")
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip() == "interrupt False False True ['MainThread']"


def test_regression_evrp_eps_bound_prints_the_bound_proven_before_a_ctrl_c(tmp_path):
    sol = tmp_path / "sol.json"
    save_result(solve(ee.generate("syn-ev6", 1, seed=0)[0], Saving()), sol)
    run = run_script(PRESS_DURING_SCIP + f"""
from evrp_eps.cli.main import main
sys.exit(main(["bound", {str(sol)!r}, "--time-limit", "600", "--no-progress"]))
""")
    assert run.returncode == 0, run.stderr[-2000:]
    assert "interrupted: stopping with the bound proven so far" in run.stderr
    assert "stopped by Ctrl-C" in run.stdout.splitlines()[1]

def non_metric():
    """A road matrix without the triangle inequality: the start CS to BS 1 is 100 km
    direct, 2 km through BS 0 (full); BS 1 starts empty."""
    import numpy as np

    b = Builder(Params(horizon_h=4.0), coordinates="matrix")
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(0, 0, capacity_kwh=11.7, consumption_kw=1.0, initial_kwh=9.36)
    b.add_base_station(0, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=0.0)
    b.add_ev(cs)
    b.set_distance_matrix(np.array([[0, 1, 1], [1, 0, 1], [1, 100, 0]], dtype=float))
    return b.build()


def test_regression_a_road_matrix_without_the_triangle_inequality_keeps_the_bound_valid():
    # the earliest arrival at a BS was the direct drive: 34.4 "optimal" above the 20.1
    # that exhaustive search reaches by way of the other BS
    data = non_metric()
    best = solve(data, Exhaustive()).metrics.obj
    assert lower_bound(data, time_limit_s=600).obj <= best + 1e-9


def test_regression_a_time_limit_that_scip_ends_without_a_plan_gives_a_bound(monkeypatch):
    # status NOT_SOLVED (no plan of SCIP's own yet) was an error, though the linear
    # model's bound, or 0, is valid at any limit
    from ortools.linear_solver import pywraplp

    real = bound_module._solve_interruptibly

    def scip_finds_nothing(solver, limit_s, desc, progress):
        status = real(solver, limit_s, desc, progress)
        return pywraplp.Solver.NOT_SOLVED if "SCIP" in desc else status

    monkeypatch.setattr(bound_module, "_solve_interruptibly", scip_finds_nothing)
    data = two_bs(6.0)
    linear = lower_bound(data, integer_visits=False, time_limit_s=600).obj
    found = lower_bound(data, time_limit_s=600)
    assert found.obj == pytest.approx(linear) and not found.optimal
    assert found.stopped_by == "time limit" and found.linear_solved
    assert math.isnan(found.relaxed_obj)

    def nothing_solved(solver, limit_s, desc, progress):
        real(solver, limit_s, desc, progress)
        return pywraplp.Solver.NOT_SOLVED

    monkeypatch.setattr(bound_module, "_solve_interruptibly", nothing_solved)
    none = lower_bound(data, time_limit_s=600)
    assert none.obj == 0.0 and not none.linear_solved
    with pytest.raises(RuntimeError, match="not solved within time_limit_s = 600 s"):
        lower_bound(data, integer_visits=False, time_limit_s=600)


def test_regression_a_huge_node_limit_is_named_not_passed_to_scip():
    # SCIP printed warnings and refused its parameters
    with pytest.raises(ValueError, match=r"node_limit = 10{30} must lie in \[1, "):
        lower_bound(late_bs(), node_limit=10**30)


def test_cli_errors_name_the_flags_and_the_grid_is_the_one_used(tmp_path, capsys):
    from evrp_eps.cli.main import main
    from evrp_eps.solvers import save_result

    path = tmp_path / "sol.json"
    save_result(solve(late_bs(), Saving()), path)
    T = late_bs().horizon_h
    assert main(["bound", str(path), "--step", str(2 * T), "--no-progress"]) == 2
    assert f"bound: --step {2 * T!r} h must be at most the horizon" in capsys.readouterr().err
    assert main(["bound", str(path), "--step", str(T / 2.5), "--no-progress"]) == 0
    assert f"({T / 3:.3g} h grid," in capsys.readouterr().out  # 3 periods of T/3
