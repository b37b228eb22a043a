"""The Python API in one page: build an instance by hand, solve it, look at the plan.

    python examples/build_solve_plot.py        # writes example-plan.png

Units: kWh, kW, h, km.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402

import evrp_eps as ee  # noqa: E402
from evrp_eps.evaluation import format_solution  # noqa: E402
from evrp_eps.plotting import plot_summary  # noqa: E402
from evrp_eps.problem.state_io import edit_state  # noqa: E402
from evrp_eps.solvers import state_at  # noqa: E402


def build() -> ee.ProblemData:
    """Two charge stations, five base stations and two EVs on a 30 km x 30 km map."""
    b = ee.Builder(ee.Params(horizon_h=12.0), name="hand-built")
    depot = b.add_charge_station(0, 0, rate_kw=50, chargers=2, id="depot")
    b.add_charge_station(25, 20, rate_kw=50, id="north-cs")
    for n, (x, y, cap, cons, kwh) in enumerate([(8, 3, 11.7, 1.5, 3.0), (15, 12, 35.1, 3.9, 12.0),
                                               (22, 25, 11.7, 2.0, 5.0), (5, 18, 46.8, 5.2, 20.0),
                                               (28, 8, 11.7, 1.2, 2.0)]):
        b.add_base_station(x, y, capacity_kwh=cap, consumption_kw=cons, initial_kwh=kwh,
                           id=f"site-{n}")
    b.add_ev(depot, id="van-1")
    b.add_ev(depot, capacity_kwh=100, consumption_kwh_per_km=0.25, discharge_kw=20, id="truck")
    return b.build()


def main() -> None:
    data = build()
    plan = ee.solve(data, ee.Search(iterations=50), seed=0)  # same seed, same plan
    print(format_solution(plan))
    print("w/o EVs:", round(ee.solve(data, ee.Noop()).metrics.obj, 3),
          " Saving rule:", round(ee.solve(data, ee.Saving()).metrics.obj, 3))
    # four hours in, the truck breaks down: re-plan from the live state
    at_4h = edit_state(state_at(plan, 4.0), out_of_service=["truck"])
    print("at 4 h:", [(data.ev_ids[k], e.activity, data.node_id(e.node))
                      for k, e in enumerate(at_4h.start.evs)])
    replan = ee.solve(at_4h, ee.Search(iterations=50), seed=0)
    print(f"re-planned without the truck: obj {replan.metrics.obj:.3f} "
          f"(the plan with it: {plan.metrics.obj:.3f})")
    fig = plot_summary(plan)
    fig.savefig("example-plan.png", dpi=100)
    plt.close(fig)
    print("wrote example-plan.png")


if __name__ == "__main__":
    main()
