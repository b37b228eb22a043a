"""One self-contained HTML report of a plan: metrics, figures, map and schedules.

Everything is inside the file (figures as base64 PNG, styles inline, no script,
no external link), so it opens offline in any browser.
"""

from __future__ import annotations

import base64
import html
import io
import os
from pathlib import Path

from evrp_eps.evaluation.metrics import format_duration
from evrp_eps.evaluation.report import down_stations
from evrp_eps.evaluation.schedule import (ev_rows, ev_situation, ev_title, rows_by_ev,
                                          schedule_rows)
from evrp_eps.plotting import plot_bs_batteries, plot_down_count, plot_ev_batteries, plot_routes
from evrp_eps.plotting.plots import file_figure
from evrp_eps.problem.clock import clock_text, start_text
from evrp_eps.problem.io import write_text_atomic
from evrp_eps.solvers.base import Result

_STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: right; }
th { background: #eee; } td.l, th.l { text-align: left; }
img { max-width: 100%; }
"""


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _figures(solution: Result) -> dict[str, str]:
    out = {}
    for name, fn, size in (("map", plot_routes, (7, 6)), ("down", plot_down_count, (7, 3)),
                           ("bs", plot_bs_batteries, (7, 3.5)),
                           ("ev", plot_ev_batteries, (7, 3.5))):
        fig = file_figure(figsize=size)
        fn(solution, ax=fig.subplots())
        out[name] = _png(fig)
    return out


def report_html(solution: Result) -> str:
    """The report as one HTML string."""
    d, m = solution.data, solution.metrics
    e = html.escape
    figs = _figures(solution)
    rows = schedule_rows(solution)
    metrics = (f"<table><tr><th class=l>instance</th><td class=l>{e(d.name or '(unnamed)')}</td></tr>"
               f"<tr><th class=l>solver</th><td class=l>{e(solution.solver)} (seed {solution.seed})</td></tr>"
               f"<tr><th class=l>size</th><td class=l>{d.n_bs} BS, {d.n_cs} CS, {d.n_ev} EV, "
               f"T = {d.horizon_h:g} h</td></tr>"
               + (f"<tr><th class=l>start</th><td class=l>{e(start_text(d.start_time))}</td></tr>"
                  if d.start_time else "")
               + (f"<tr><th class=l>planned from</th><td class=l>the live state at "
                  f"{e(clock_text(d.start_time, d.start.time_h))}</td></tr>" if d.start else "")
               + f"<tr><th class=l>dist</th><td id=dist>{m.dist_km:.4g} km per EV</td></tr>"
               f"<tr><th class=l>down</th><td id=down>{m.down:.4g} BS down on average</td></tr>"
               f"<tr><th class=l>obj</th><td id=obj>{m.obj:.4g}</td></tr>"
               f"<tr><th class=l>time</th><td>{format_duration(solution.runtime_s)}</td></tr>"
               + (f"<tr><th class=l>solver says</th><td class=l id=stats>"
                  f"{e(' '.join(solution.stats.summary().split()))}</td></tr>"
                  if solution.stats.summary() else "")
               + "</table>")
    when = "clock" if d.start_time else "h:mm"
    down = down_stations(solution)
    down_table = ("<p>No base station is down at any time.</p>" if not down else
                  f"<p>{len(down)} of {d.n_bs} base stations are down at some time, the "
                  f"longest down first.</p><table id=down-bs><tr><th class=l>base station</th>"
                  f"<th>hours down</th><th>first down ({when})</th><th class=l>served</th>"
                  "</tr>" + "".join(
                      f"<tr class=down><td class=l>{e(d.node_label(s.bs))}</td>"
                      f"<td>{s.down_h:.2f}</td><td>{e(clock_text(d.start_time, s.first_down_h))}"
                      f"</td><td class=l>{'yes' if s.served else 'no'}</td></tr>" for s in down)
                  + "</table>")
    head = ("<tr><th class=l>EV</th><th>step</th><th class=l>action</th><th class=l>node</th>"
            f"<th>start ({when})</th><th>end ({when})</th><th>battery (kWh)</th>"
            "<th>delivered (kWh)</th><th>charged (kWh)</th><th>distance (km)</th></tr>")
    sched = []
    for k, own in enumerate(rows_by_ev(solution, rows)):
        body = "".join(
            f"<tr class=action><td class=l>{e(r['ev'])}</td><td>{r['step']}</td>"
            f"<td class=l>{e(r['action'])}</td><td class=l>{e(r['node_name'])}, "
            f"{e(r['node_kind'])}</td>"  # ("cs10, CS (fast)": it read "cs10 (CS (fast))")
            f"<td>{e(r['start'])}</td><td>{e(r['end'])}</td>"
            f"<td>{r['battery_start_kwh']:.1f} &rarr; {r['battery_end_kwh']:.1f}</td>"
            f"<td>{r['delivered_kwh']:.1f}</td><td>{r['charged_kwh']:.1f}</td>"
            f"<td>{r['distance_km']:.1f}</td></tr>"
            for r in ev_rows(solution, k, own))
        table = f"<table>{head}{body}</table>" if body else \
            "<p>No action in this plan.</p>"  # (an EV out of service: not an empty table)
        sched.append(f"<h3>EV {e(ev_title(d, k))}</h3><p>{e(ev_situation(solution, k))}</p>"
                     f"{table}")
    return ("<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
            f"<title>evrp-eps: {e(d.name or 'plan')} ({e(solution.solver)})</title>"
            f"<style>{_STYLE}</style></head><body>"
            f"<h1>{e(d.name or 'plan')}: {e(solution.solver)}</h1>"
            f"<h2>Summary</h2>{metrics}"
            f"<h2>Map</h2><img alt='route network' src='{figs['map']}'>"
            f"<h2>Base stations down</h2><img alt='down count' src='{figs['down']}'>"
            f"{down_table}"
            f"<h2>Batteries</h2><img alt='BS batteries' src='{figs['bs']}'>"
            f"<img alt='EV batteries' src='{figs['ev']}'>"
            f"<h2>Driver schedules</h2>{''.join(sched)}</body></html>\n")


def write_report(solution: Result, path: str | os.PathLike) -> Path:
    """Write the HTML report of ``solution`` to ``path`` (atomically); returns the path."""
    return write_text_atomic(path, report_html(solution))
