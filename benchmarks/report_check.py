"""Open the HTML report in headless Chromium with no network, check it, save a screenshot.

    apt-get install chromium   # Debian's package
    python benchmarks/report_check.py [--solver saving]

Solves the bundled example, writes benchmarks/results/report-example.html, has
Chromium (``--no-proxy-server`` pointed at a dead proxy, so any fetch fails)
render it to a DOM dump and a screenshot (benchmarks/results/report-example.png),
and checks that the rendered page shows the metrics and one schedule row per
EV action (waits in a row at one place joined, as the report writes them). Exits non-zero when a check fails.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, RESULTS  # noqa: E402

from evrp_eps.data import example_path  # noqa: E402
from evrp_eps.evaluation.html_report import write_report  # noqa: E402
from evrp_eps.evaluation.schedule import ev_rows  # noqa: E402
from evrp_eps.problem.io import load_json  # noqa: E402
from evrp_eps.solvers import parse_solver, solve  # noqa: E402


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    sys.exit("report_check: no chromium on this machine (apt-get install chromium)")


def run_chromium(args: list[str]) -> str:
    with tempfile.TemporaryDirectory() as profile:
        cmd = [chromium(), "--headless", "--no-sandbox", "--disable-gpu",
               "--proxy-server=127.0.0.1:9",  # nothing listens there: no network at all
               f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="saving", help="the solver of the plan (default saving)")
    ap.add_argument("--out", type=result_name, default="report-example",
                    help="results/OUT.html and OUT.png (default report-example)")
    args = ap.parse_args()
    chromium()  # (before the committed report is replaced)
    sol = solve(load_json(example_path()), parse_solver(args.solver))
    RESULTS.mkdir(exist_ok=True)
    html = write_report(sol, RESULTS / f"{args.out}.html")
    url = html.resolve().as_uri()
    dom = run_chromium(["--dump-dom", url])
    png = RESULTS / f"{args.out}.png"
    run_chromium([f"--screenshot={png}", "--window-size=1200,2400", url])
    checks = {
        "obj shown": re.search(r"<td id=\"obj\">([^<]*)</td>", dom) is not None
        and f"{sol.metrics.obj:.4g}" in re.search(r"<td id=\"obj\">([^<]*)</td>", dom).group(1),
        "one schedule row per action (waits in a row joined)": dom.count('<tr class="action">')
        == sum(len(ev_rows(sol, k)) for k in range(sol.data.n_ev)),
        "figures rendered": dom.count("data:image/png;base64,") == 4,
        "screenshot written": png.exists() and png.stat().st_size > 10_000,
    }
    for name, ok in checks.items():
        print(f"{'ok  ' if ok else 'FAIL'} {name}")
    print(f"report {html}, screenshot {png}")
    if not all(checks.values()):
        sys.exit(1)


if __name__ == "__main__":
    main()
