"""docs/dispatch.md: every '$ evrp-eps ...' line of the walk-through runs as written."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

from evrp_eps.cli.main import main
from evrp_eps.data import dispatch_example_dir

DOC = Path(__file__).resolve().parents[2] / "docs" / "dispatch.md"


def doc_commands() -> list[list[str]]:
    return [shlex.split(line[len("$ evrp-eps "):]) for line in DOC.read_text().splitlines()
            if line.startswith("$ evrp-eps ")]


def test_the_dispatch_walk_through_runs_as_written(tmp_path, monkeypatch, capsys):
    shutil.copytree(dispatch_example_dir(), tmp_path / "dispatch")
    monkeypatch.chdir(tmp_path)
    commands = doc_commands()
    assert [c[0] for c in commands] == ["import", "solve", "report", "state", "solve", "report"]
    for argv in commands:
        assert main(argv) == 0, f"evrp-eps {' '.join(argv)}: {capsys.readouterr().err}"
    out = capsys.readouterr().out
    # the outputs the page quotes
    assert "instance city-centre: 8 BS, 3 CS, 3 EV, T = 12 h, road matrix" in out
    assert "planned from the live state at 07:00" in out
    state = json.loads(Path("state.json").read_text())
    truck = next(e for e in state["evs"] if e["id"] == "truck-1")
    assert truck["activity"] == "ready" and truck["out_of_service"] is True
    harbour = next(b for b in state["base_stations"] if b["id"] == "harbour")
    assert harbour["battery_kwh"] == 3.0 and harbour["consumption_kw"] > 0
    sheet = Path("schedules-3h/ev-truck-1.txt").read_text()
    assert "at 07:00: out of service at" in sheet
    for name in ("plan.html", "replan.html", "schedules/ev-van-1.txt"):
        assert Path(name).is_file(), name
