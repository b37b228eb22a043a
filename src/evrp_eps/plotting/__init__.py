"""Plots and animations of recorded plans (BSs down, batteries, routes): matplotlib,
``ax=None``, never ``show()``."""

from evrp_eps.plotting.animation import animate
from evrp_eps.plotting.plots import (plot_bs_batteries, plot_down_count, plot_ev_batteries,
                                     plot_routes, plot_summary)

__all__ = ["animate", "plot_bs_batteries", "plot_down_count", "plot_ev_batteries", "plot_routes",
           "plot_summary"]
