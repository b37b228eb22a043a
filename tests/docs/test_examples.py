"""The scripts in examples/ run and print what they say."""

from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_build_solve_plot_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(EXAMPLES / "build_solve_plot.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "solver    search:50 (seed 0)" in out and "re-planned without the truck" in out
    assert (tmp_path / "example-plan.png").stat().st_size > 10_000
