"""Plots of recorded plans (the paper's Figure 5): matplotlib, ``ax=None``, no ``show()``."""

from evrp_eps.plotting.plots import (plot_bs_batteries, plot_down_count, plot_ev_batteries,
                                     plot_routes, plot_summary)

from evrp_eps.plotting.animation import animate  # noqa: E402

__all__ = ["animate", "plot_bs_batteries", "plot_down_count", "plot_ev_batteries", "plot_routes",
           "plot_summary"]
