"""The HTML report: self-contained, the metrics, one schedule row per action."""

from __future__ import annotations

import re

from evrp_eps.cli.main import main
from evrp_eps.solvers import load_result


def test_report_is_self_contained_with_metrics_and_schedules(tmp_path, capsys):
    sol_path, out = tmp_path / "sol.json", tmp_path / "report.html"
    assert main(["solve", "example", "--solver", "greedy", "-o", str(sol_path)]) == 0
    assert main(["report", str(sol_path), "-o", str(out)]) == 0
    text = out.read_text()
    sol = load_result(sol_path)
    assert f"{sol.metrics.obj:.4g}" in re.search(r"<td id=obj>([^<]*)</td>", text).group(1)
    assert text.count("<tr class=action>") == len(sol.record.actions())
    assert text.count("<h3>EV ") == sol.data.n_ev
    assert text.count("data:image/png;base64,") == 4
    # nothing to fetch: no external source, link or script
    assert not re.search(r"(src|href)=['\"]?(https?:|//)", text)
    assert "<script" not in text
