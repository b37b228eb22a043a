"""The evrp-eps command line, run in-process through main(argv)."""

from __future__ import annotations

import io
import json
import signal
import sys
from pathlib import Path

import pytest
from helpers import late_bs, two_bs

from evrp_eps import __version__
import evrp_eps.cli.main as cli
from evrp_eps.cli.main import main
from evrp_eps.data import example_path
from evrp_eps.evaluation import read_csv, read_per_instance_csv
from evrp_eps.problem.generators import generate
from evrp_eps.problem.io import load_batch, load_json, save_json
from evrp_eps.simulation import StepCapError
from evrp_eps.solvers import (CPTSN, Greedy, MaxRuntime, Random, load_result, save_result, solve,
                              state_at)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def fails(capsys, *argv: str, fragments=()) -> str:
    """Assert the command exits 2 with exactly one line 'evrp-eps: error: ...'."""
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("evrp-eps: error: ")
    assert "Traceback" not in err
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
    return lines[0]


# ------------------------------------------------------------------ generate
def test_generate_json_round_trip(capsys, tmp_path, assert_same):
    out = tmp_path / "one.json"
    rc, text, _ = run(capsys, "generate", "syn-ev6", "--seed", "3", "-o", out)
    assert rc == 0 and "wrote 1 instance of syn-ev6" in text
    assert_same(load_json(out), generate("syn-ev6", 1, seed=3)[0])


def test_generate_dir_round_trip(capsys, tmp_path, assert_same):
    out = tmp_path / "insts"
    rc, text, _ = run(capsys, "generate", "syn-ev6", "-n", "3", "--horizon", "24",
                      "--chargers", "2", "-o", out)
    assert rc == 0 and "wrote 3 instances" in text
    files = sorted(p.name for p in out.iterdir())
    assert files == ["syn-ev6-0000.json", "syn-ev6-0001.json", "syn-ev6-0002.json"]
    expected = generate("syn-ev6", 3, seed=0, horizon_h=24, chargers=2)
    for name, data in zip(files, expected):
        assert_same(load_json(out / name), data)


def test_regression_generate_into_a_folder_with_other_instances_is_refused(capsys, tmp_path):
    """Five instances, then two of another seed to the same folder: the folder read
    back was a silent mix of both seeds."""
    out = tmp_path / "insts"
    assert run(capsys, "generate", "syn-ev6", "-n", "5", "-o", out)[0] == 0
    fails(capsys, "generate", "syn-ev6", "-n", "2", "--seed", "9", "-o", out,
          fragments=["holds 3 other .json files (syn-ev6-0002.json, ...)", "new or empty folder"])
    assert len(list(out.iterdir())) == 5
    # the same files again (a regeneration) are replaced
    assert run(capsys, "generate", "syn-ev6", "-n", "5", "--seed", "9", "-o", out)[0] == 0
    assert load_json(out / "syn-ev6-0004.json").name == "syn-ev6/seed9/4"


def test_generate_npz_round_trip(capsys, tmp_path, assert_same):
    out = tmp_path / "b.npz"
    rc, _, _ = run(capsys, "generate", "syn-ev12s", "-n", "4", "--seed", "9", "-o", out)
    assert rc == 0
    for a, b in zip(load_batch(out), generate("syn-ev12s", 4, seed=9), strict=True):
        assert_same(a, b)


def test_generate_errors(capsys, tmp_path):
    fails(capsys, "generate", "syn-ev6", "-n", "3", "-o", tmp_path / "x.json",
          fragments=["x.json", "3 instances"])
    assert not (tmp_path / "x.json").exists()
    fails(capsys, "generate", "nope", "-o", tmp_path / "x.json",
          fragments=["unknown preset 'nope'"])
    fails(capsys, "generate", "syn-ev6", "-n", "0", "-o", tmp_path / "d", fragments=["-n", "0"])
    fails(capsys, "generate", "syn-ev6", "--chargers", "0", "-o", tmp_path / "d",
          fragments=["'chargers' = 0"])


# --------------------------------------------------------------------- solve
def test_solve_example_prints_and_writes_json(capsys, tmp_path):
    out = tmp_path / "sol.json"
    rc, text, _ = run(capsys, "solve", "example", "--solver", "greedy", "-o", out)
    assert rc == 0
    expected = solve(load_json(example_path()), "greedy")
    assert "syn-ev6/seed0/0" in text and "50 BS, 12 CS, 6 EV" in text
    assert f"obj       {expected.metrics.obj:.4g}" in text
    assert sum(line.startswith("  ev") for line in text.splitlines()) == 6
    saved = json.loads(out.read_text())
    assert saved["metrics"] == expected.metrics.to_dict()
    assert saved["plan_nodes"] == [list(s) for s in expected.plan]
    assert saved["solver"] == "greedy"


def test_solve_overrides_and_random(capsys, tmp_path):
    data = generate("syn-ev6", 1, seed=2)[0]
    path = tmp_path / "i.json"
    save_json(data, path)
    rc, text, _ = run(capsys, "solve", path, "--solver", "random:30", "--seed", "4",
                      "--horizon", "24", "--chargers", "2")
    assert rc == 0
    expected = solve(data.with_horizon(24).with_chargers(2), "random:30", seed=4)
    assert f"{expected.metrics.obj:.4g}" in text and "T = 24 h" in text and "random:30" in text


def test_solve_errors(capsys, tmp_path):
    d = json.loads(example_path().read_text())
    d["base_stations"][2]["capacity_kwh"] = -3.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    fails(capsys, "solve", bad,
          fragments=["bad.json", "base_stations[2]", "'capacity_kwh'", "-3.0"])
    fails(capsys, "solve", "example", "--solver", "nope", fragments=["unknown solver 'nope'"])
    fails(capsys, "solve", "example", "--solver", "random:abc",
          fragments=["'random:abc'", "samples"])
    fails(capsys, "solve", tmp_path / "missing.json", fragments=["missing.json"])
    fails(capsys, "solve", "example", "--horizon", "-1", fragments=["'horizon_h' = -1.0"])
    fails(capsys, "solve", "example", "--chargers", "x", fragments=["--chargers", "'x'"])
    fails(capsys, "solve", "example", "--solver", "random:0", fragments=["samples = 0"])
    # regression: --horizon 1e308 overflowed the step cap (a traceback)
    fails(capsys, "solve", "example", "--horizon", "1e308",
          fragments=["'horizon_h' = 1e+308 must be at most 720 h"])
    # regression: the flag's error blamed the instance's field 'start_time'
    line = fails(capsys, "solve", "example", "--start-time", "tonight",
                 fragments=["--start-time 'tonight' is not an ISO 8601 time"])
    assert "field" not in line
    fails(capsys, "solve", "example", "--start-time", "2026-12-16T04:00",
          fragments=["--start-time '2026-12-16T04:00' has no zone"])
    not_json = tmp_path / "t.json"
    not_json.write_text("{")
    fails(capsys, "solve", not_json, fragments=["t.json", "not valid JSON"])


def test_rl_0_is_greedy_decoding_by_design():
    """rl:S samples S episodes; S = 0, the default, decodes greedily (documented in
    'evrp-eps solvers'), so rl:0 and rl are the same solver."""
    from evrp_eps.solvers import parse_solver

    assert parse_solver("rl:0") == parse_solver("rl") and parse_solver("rl").samples == 0


def test_output_paths_are_refused_before_solving(capsys, tmp_path, monkeypatch):
    def must_not_solve(*a, **k):
        raise AssertionError("solved before checking the output paths")

    monkeypatch.setattr(cli, "solve", must_not_solve)
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    fails(capsys, "solve", "example", "--plot", a_file, fragments=["--plot", "taken", "a file"])
    fails(capsys, "solve", "example", "--schedule", a_file, fragments=["--schedule", "a file"])
    fails(capsys, "solve", "example", "-o", tmp_path, fragments=["-o", "is a folder"])
    fails(capsys, "solve", "example", "-o", tmp_path / "nowhere" / "s.json",
          fragments=["nowhere", "does not exist"])
    fails(capsys, "solve", "example", "-o", f"{tmp_path / 'new'}/",
          fragments=["-o", "names a folder"])
    assert not (tmp_path / "new").exists()
    fails(capsys, "solve", "example", "--animate", tmp_path / "a.avi",
          fragments=["--animate", ".gif or .mp4"])
    fails(capsys, "solve", "example", "--animate", tmp_path / "nowhere" / "a.gif",
          fragments=["nowhere", "does not exist"])
    monkeypatch.setattr("matplotlib.animation.writers.is_available", lambda name: False)
    fails(capsys, "solve", "example", "--animate", tmp_path / "a.mp4",
          fragments=["a.mp4", "no ffmpeg"])
    fails(capsys, "solve", "example", "--frames", "10", "--dpi", "40",
          fragments=["--frames, --dpi needs --animate FILE.gif"])
    # regression: --frames 0 asked for >= 1, and --frames 1 then for >= 2
    for frames in ("0", "1"):
        fails(capsys, "solve", "example", "--animate", tmp_path / "a.gif", "--frames", frames,
              fragments=[f"argument --frames: {frames} must be >= 2"])


def test_plot_animates_a_saved_solution_with_the_frames_asked_for(capsys, tmp_path):
    from PIL import Image
    sol, gif = tmp_path / "plan.json", tmp_path / "a.gif"
    assert run(capsys, "solve", "example", "--solver", "saving", "-o", sol,
               "--no-progress")[0] == 0
    rc, out, _ = run(capsys, "plot", sol, "-o", tmp_path / "plots", "--animate", gif,
                     "--frames", "3", "--dpi", "30")
    assert rc == 0 and f"wrote animation to {gif}" in out
    with Image.open(gif) as im:
        assert im.n_frames == 3 and im.size == (300, 150)  # a 10 x 5 inch figure at 30 dpi
    fails(capsys, "plot", sol, "--fps", "2", fragments=["--fps needs --animate"])


def test_step_cap_error_is_one_line(capsys, monkeypatch):
    def broken(*a, **k):
        raise StepCapError("episode 0 reached the step cap of 10 decisions")

    monkeypatch.setattr(cli, "solve", broken)
    fails(capsys, "solve", "example", fragments=["step cap"])


def test_keyboard_interrupt_exits_130(capsys, monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_solvers", interrupted)
    rc, _, err = run(capsys, "solvers")
    assert rc == 130 and err.strip() == "evrp-eps: interrupted"


@pytest.fixture
def ctrl_c_as_the_solve_starts(monkeypatch):
    def pressed_at_once(*args, **kwargs):
        signal.raise_signal(signal.SIGINT)
        return solve(*args, **kwargs)

    monkeypatch.setattr(cli, "solve", pressed_at_once)


def test_a_ctrl_c_during_an_anytime_solve_keeps_the_best_plan(capsys, ctrl_c_as_the_solve_starts,
                                                               tmp_path):
    """The search stops on a first Ctrl-C; its plan is printed and written as usual."""
    out = tmp_path / "sol.json"
    rc, text, err = run(capsys, "solve", "example", "--solver", "search", "--no-progress",
                        "-o", out)
    assert rc == 0 and "stopping with the best plan so far" in err
    assert "interrupted: this is the best plan found before the interruption" in err
    assert "stopped by Ctrl-C" in text and out.exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_ctrl_c_before_a_cp_tsn_solve_returns_the_fallback_plan(capsys,
                                                                   ctrl_c_as_the_solve_starts):
    rc, text, err = run(capsys, "solve", "example", "--solver", "cp-tsn", "--no-progress")
    assert rc == 0 and "interrupted: this is the best plan found before the interruption" in err
    assert "no plan on the 0.5 h grid (a Ctrl-C came first); the saving plan is returned" in text


def test_a_ctrl_c_during_a_one_plan_solve_aborts(capsys, ctrl_c_as_the_solve_starts):
    rc, _, err = run(capsys, "solve", "example", "--solver", "greedy", "--no-progress")
    assert rc == 130 and err.strip() == "evrp-eps: interrupted"


def test_running_out_of_memory_is_a_one_line_error(capsys, monkeypatch):
    def huge(*args, **kwargs):
        raise MemoryError("Unable to allocate 1.46 TiB for an array")

    monkeypatch.setattr(cli, "generate_dataset", huge)
    fails(capsys, "generate", "syn-bs99999999999-ev1", "-o", "z.json",
          fragments=["out of memory (Unable to allocate 1.46 TiB", "too large for this machine"])


class ClosedPipe(io.StringIO):
    """stdout of 'evrp-eps ... | head -1' once head has exited."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_solve_into_a_closed_pipe_still_writes_its_files(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    out, schedules = tmp_path / "s.json", tmp_path / "schedules"
    rc = main(["solve", "example", "--solver", "greedy", "-o", str(out), "--schedule",
               str(schedules)])
    assert rc == 0
    assert load_result(out).metrics == solve(load_json(example_path()), "greedy").metrics
    assert len(list(schedules.iterdir())) > 0


def test_evaluate_into_a_closed_pipe_still_writes_its_tables(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    summary = tmp_path / "t.csv"
    rc = main(["evaluate", "syn-ev6:2", "--solvers", "greedy", "--no-progress", "--csv",
               str(summary)])
    assert rc == 0
    header, row = summary.read_text().splitlines()
    assert row.startswith("greedy,")


# ------------------------------------------------------------------ evaluate
def test_evaluate_generated_prints_table(capsys, tmp_path):
    md, summary, per = tmp_path / "t.md", tmp_path / "t.csv", tmp_path / "p.csv"
    rc, text, _ = run(capsys, "evaluate", "syn-ev6:3", "--solvers", "noop", "greedy", "random:50",
                      "--no-progress", "--markdown", md, "--csv", summary, "--per-instance", per)
    assert rc == 0
    lines = text.splitlines()
    assert lines[0] == "syn-ev6:3: 3 instances, T = 12 h, solver seed 0"
    assert "| solver | dist | down | obj | time |" in lines
    rows = [line for line in lines if line.startswith("| ") and "solver" not in line]
    assert [r.split("|")[1].strip() for r in rows] == ["w/o EVs", "greedy", "random:50"]
    assert md.read_text() == text
    assert len(summary.read_text().splitlines()) == 1 + 3
    assert len(per.read_text().splitlines()) == 1 + 3 * 3


def test_evaluate_files(capsys, tmp_path):
    assert run(capsys, "generate", "syn-ev6", "-n", "2", "-o", tmp_path / "d")[0] == 0
    assert run(capsys, "generate", "syn-ev6", "-n", "2", "-o", tmp_path / "b.npz")[0] == 0
    outs = []
    for spec in (tmp_path / "d", tmp_path / "b.npz"):
        rc, text, _ = run(capsys, "evaluate", spec, "--solvers", "greedy", "--chargers", "2")
        assert rc == 0 and "2 instances" in text and "2 chargers per CS" in text
        outs.append([line for line in text.splitlines() if line.startswith("| greedy")][0])
    assert outs[0].split("|")[2:4] == outs[1].split("|")[2:4]  # same data, same dist/down
    rc, text, _ = run(capsys, "evaluate", "example", "--solvers", "greedy")
    assert rc == 0 and "1 instance," in text


def test_evaluate_errors(capsys, tmp_path):
    fails(capsys, "evaluate", "syn-ev6:2", "--solvers", "greedy", "random:abc",
          fragments=["'random:abc'"])
    fails(capsys, "evaluate", "syn-ev6:2", "--solvers", "bogus", fragments=["'bogus'"])
    fails(capsys, "evaluate", "syn-ev6:abc", fragments=["N = 'abc'"])
    fails(capsys, "evaluate", "nope:3", fragments=["unknown preset 'nope'"])
    fails(capsys, "evaluate", tmp_path / "missing.npz", fragments=["missing.npz"])
    fails(capsys, "evaluate", "syn-ev6", fragments=["syn-ev6:N"])
    fails(capsys, "evaluate", tmp_path, fragments=["no .json instance"])
    fails(capsys, "evaluate", "syn-ev6:2", "--solvers", "greedy", "greed", fragments=["twice"])
    fails(capsys, "evaluate", "syn-ev6:2", "--chargers", "0", fragments=["'chargers' = 0"])
    # regression: two outputs to one file, one of them lost without a word
    fails(capsys, "evaluate", "syn-ev6:2", "--markdown", tmp_path / "m.md", "--csv",
          tmp_path / "m.md", fragments=["--csv", "also given as --markdown"])
    assert not (tmp_path / "m.md").exists()


def test_every_option_reaches_its_solver(capsys, monkeypatch):
    seen = {}

    def spy(self, group, stop, seed, progress):
        seen[self.name] = (self, stop)
        return Greedy().solve_batch(group, stop, seed, progress)  # record only

    monkeypatch.setattr(CPTSN, "solve_batch", spy)
    monkeypatch.setattr(Random, "solve_batch", spy)
    rc, text, _ = run(capsys, "evaluate", "syn-ev6:2:0", "--solvers", "cp-tsn", "random",
                      "--time-limit", "5", "--balance", "load",
                      "-O", "merge=2", "-O", "samples=4", "--no-progress")
    assert rc == 0
    assert seen["cp-tsn"] == (CPTSN(balance="load", merge=2), MaxRuntime(5))
    rc, text, _ = run(capsys, "evaluate", "syn-ev6:2:0", "--solvers", "cp-tsn",
                      "--time-limit", "5", "--no-decompose", "--no-progress")
    assert rc == 0 and seen["cp-tsn"] == (CPTSN(decompose=False), MaxRuntime(5))
    # regression: --balance with --no-decompose was dropped without a word
    fails(capsys, "solve", "example", "--solver", "cp-tsn", "--no-decompose", "--balance",
          "load", fragments=["balance = 'load' shapes the decomposition, and "
                             "decompose=False makes none"])
    assert seen["random"] == (Random(samples=4), MaxRuntime(5))
    run(capsys, "solve", "example", "--solver", "cp-tsn:1", "--balance", "load",
        "--time-limit", "3")
    assert seen["cp-tsn"] == (CPTSN(resolution_h=1.0, balance="load"), MaxRuntime(3))


def test_threads_reach_the_simulator_and_the_rl_solver_unless_an_option_says_otherwise(
        capsys, monkeypatch):
    import numba

    from evrp_eps.learning.solver import RL

    seen = []

    def spy(self, group, stop, seed, progress):
        seen.append((self.threads, numba.get_num_threads()))
        return Greedy().solve_batch(group, stop, seed, progress)

    monkeypatch.setattr(RL, "solve_batch", spy)
    before = numba.get_num_threads()
    runs = []
    try:
        for more in ((), ("-O", "threads=2")):
            seen.clear()
            assert run(capsys, "solve", "example", "--solver", "rl", "--threads", "1",
                       *more)[0] == 0
            runs.append(set(seen))
    finally:
        numba.set_num_threads(before)
    assert runs == [{(1, 1)}, {(2, 1)}]
    fails(capsys, "solve", "example", "--solver", "rl", "--threads", "0",
          fragments=["--threads", "0"])


def test_options_are_never_dropped(capsys):
    fails(capsys, "evaluate", "syn-ev6:2", "--solvers", "greedy", "--balance", "load",
          fragments=["--balance does not apply to greedy", "option of cp-tsn"])
    fails(capsys, "solve", "example", "--solver", "random", "-O", "sampels=3",
          fragments=["-O sampels", "did you mean 'samples'"])
    fails(capsys, "solve", "example", "--solver", "random", "-O", "samples",
          fragments=["KEY=VALUE"])
    fails(capsys, "solve", "example", "--solver", "random", "-O", "samples=many",
          fragments=["samples = 'many' must be an integer"])
    fails(capsys, "solve", "example", "--sampels", "3",
          fragments=["--sampels", "see 'evrp-eps solve --help'"])  # (the command's help)
    fails(capsys, "evaluate", "syn-ev6:2", "--time-limt", "3", fragments=["--time-limt"])
    # regression: the -O value silently won over the flag (or the later -O over the first)
    fails(capsys, "solve", "example", "--solver", "rl", "--policy", "fast", "-O", "policy=expert",
          fragments=["--policy and -O policy both set the option 'policy'; give one"])
    fails(capsys, "solve", "example", "--solver", "search", "-O", "batch=2", "-O", "batch=4",
          fragments=["-O batch and -O batch both set"])
    # regression: -O samples=10 silently replaced the 50 of random:50
    fails(capsys, "evaluate", "syn-ev6:2", "--solvers", "saving", "random:50", "-O", "samples=10",
          fragments=["random:50 and -O samples both set the option 'samples'; give one"])


# --------------------------------------------------------------- listings etc.
def test_solvers_presets_version(capsys):
    rc, text, _ = run(capsys, "solvers")
    assert rc == 0
    assert [line.split()[0] for line in text.splitlines() if not line.startswith(" ")] == [
        "noop", "greedy", "saving", "random[:SAMPLES]", "cp-tsn[:RESOLUTION_H]", "exhaustive",
        "search[:ITERATIONS]", "rl[:SAMPLES]"]
    assert "options: samples=12800" in text and "balance='count'" in text
    rc, text, _ = run(capsys, "presets")
    assert rc == 0 and "syn-ev12" in text and "real-like-ev6" in text and "syn-th-<T>" in text
    rc, text, _ = run(capsys, "--version")
    assert rc == 0 and text.strip() == f"evrp-eps {__version__}"
    rc, text, _ = run(capsys, "--help")
    assert rc == 0 and "evaluate" in text
    fails(capsys, fragments=["COMMAND"])
    fails(capsys, "frobnicate", fragments=["frobnicate"])


def test_python_dash_m(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "evrp_eps", "--version"], capture_output=True,
                       text=True, check=False)
    assert p.returncode == 0 and p.stdout.strip() == f"evrp-eps {__version__}"


# --------------------------------------------------------------------- bound
def test_bound_prints_how_far_a_saved_plan_can_be_from_the_best(capsys, tmp_path):
    path, sol = tmp_path / "i.json", tmp_path / "sol.json"
    save_json(late_bs(), path)
    assert run(capsys, "solve", path, "--solver", "exhaustive", "-o", sol)[0] == 0
    rc, text, _ = run(capsys, "bound", sol, "--time-limit", "600", "--node-limit", "1")
    assert rc == 0
    assert "plan   obj 25.2050 " in text  # 0.205 + 100 * 0.5 / 2: proven optimal by the bound
    assert "bound  obj >= 25.2050 (0.25 h grid, solved to optimality" in text
    assert "the plan is at most 0.0 % above the best plan" in text
    assert "says little" not in text
    # regression: "stopped at its time or node limit", though only a node limit gives
    # the same bound on every machine
    save_result(solve(generate("syn-ev6", 1, seed=0)[0].with_horizon(6.0), "saving"), sol)
    rc, text, _ = run(capsys, "bound", sol, "--step", "0.5", "--time-limit", "600",
                      "--node-limit", "1")
    assert rc == 0 and "bound  obj >= 0.3596 (0.5 h grid, stopped at its node limit" in text
    # regression: a gap of thousands of % was printed as if it measured the plan
    assert "the bound is far below the plan, so it says little here" in text


def test_bound_errors_are_one_line(capsys, tmp_path):
    fails(capsys, "bound", tmp_path / "missing.json", fragments=["missing.json"])
    sol, later = tmp_path / "sol.json", tmp_path / "later.json"
    save_result(solve(two_bs(6.0), "saving"), sol)
    fails(capsys, "bound", sol, "--step", "0", fragments=["--step", "must be > 0"])
    fails(capsys, "bound", sol, "--step", "7", fragments=["bound: --step 7.0 h must be at most"])
    # regression: the plan line came first, then the error
    assert run(capsys, "bound", sol, "--step", "7")[1] == ""
    fails(capsys, "bound", sol, "--node-limit", "0", fragments=["--node-limit"])
    save_result(solve(state_at(load_result(sol), 1.0), "saving"), later)  # planned from 1 h
    fails(capsys, "bound", later, fragments=["bounds plans from t = 0 only"])


def test_warm_up_compiles_the_named_solvers_and_times_each(capsys):
    rc, text, _ = run(capsys, "warm-up", "--solvers", "greedy", "saving")
    assert rc == 0
    lines = text.splitlines()
    assert [line.split()[0] for line in lines[:-1]] == ["simulator", "greedy", "saving"]
    assert lines[-1].startswith("warmed up 2 solvers in ")


def test_warm_up_defaults_to_every_solver_and_checks_names_first(capsys, monkeypatch):
    from evrp_eps.solvers import solver_names

    warmed: list[list[str]] = []
    monkeypatch.setattr(cli, "warm_up", lambda solvers: warmed.append([s.name for s in solvers]))
    rc, text, _ = run(capsys, "warm-up")
    assert rc == 0
    assert warmed == [[]] + [[name] for name in solver_names()]
    assert f"warmed up {len(solver_names())} solvers" in text
    warmed.clear()
    fails(capsys, "warm-up", "--solvers", "greedy", "nope", fragments=["unknown solver 'nope'"])
    assert warmed == []  # nothing compiled before the bad name was found
    # regression: a solver named twice (an alias too) was warmed up twice
    fails(capsys, "warm-up", "--solvers", "greedy", "greed",
          fragments=["--solvers: 'greed' is listed twice (as 'greedy')"])
    assert warmed == []


def test_every_command_and_option_is_in_the_synopsis_of_the_cli_doc():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text()
    usage = text.split("```", 2)[1]  # the first code block: the synopsis of every command
    synopsis: dict[str, str] = {}  # command -> its lines
    for line in usage.splitlines()[2:]:
        if line.startswith("  ") and not line.startswith("   "):
            command = line.split()[0]
            synopsis[command] = line
        elif line.strip():
            synopsis[command] += " " + line
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    assert set(synopsis) == set(sub.choices)
    for command, parser in sub.choices.items():
        for action in parser._actions:
            flags = [f for f in action.option_strings if f not in ("-h", "--help")]
            if flags:
                assert any(re.search(re.escape(f) + r"(?![\w-])", synopsis[command])
                           for f in flags), (command, flags)


def test_a_ctrl_c_during_evaluate_keeps_the_instances_solved(capsys, monkeypatch, tmp_path):
    """The table and files hold what was solved before the interruption; exit 130."""
    real = Random.solve_batch

    def solve_batch(self, group, stop, seed, progress):
        if group[0].name.endswith("/2"):  # the third instance
            raise KeyboardInterrupt
        return real(self, group, stop, seed, progress)

    monkeypatch.setattr(Random, "solve_batch", solve_batch)
    summary, rows = tmp_path / "t.csv", tmp_path / "pi.csv"
    rc, out, err = run(capsys, "evaluate", "syn-ev6:3", "--solvers", "greedy", "random:5",
                       "saving", "--no-progress", "--csv", summary, "--per-instance", rows)
    assert rc == 130
    assert "interrupted: the table and files hold the instances solved" in err
    assert "syn-ev6:3: 3 instances, T = 12 h, solver seed 0, interrupted" in out
    assert "| random:5 (2 of 3 instances) |" in out and "saving" not in out
    assert [(r.solver, r.instances) for r in read_csv(summary)] == [("greedy", 3), ("random:5", 2)]
    assert len(read_per_instance_csv(rows)) == 5
    # interrupted before anything was solved: nothing to show or write
    monkeypatch.setattr(Random, "solve_batch", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    rc, out, err = run(capsys, "evaluate", "syn-ev6:3", "--solvers", "random:5",
                       "--no-progress", "--csv", tmp_path / "none.csv")
    assert rc == 130 and err.strip() == "evrp-eps: interrupted" and out == ""
    assert not (tmp_path / "none.csv").exists()


def test_a_sigterm_is_handled_as_a_ctrl_c(capsys, monkeypatch, tmp_path):
    """A service manager's or batch system's SIGTERM stops an anytime solve with its
    best plan, as a first Ctrl-C does, and the handler is given back afterwards."""
    def terminated_at_once(*args, **kwargs):
        signal.raise_signal(signal.SIGTERM)
        return solve(*args, **kwargs)

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(cli, "solve", terminated_at_once)
    out = tmp_path / "sol.json"
    rc, text, err = run(capsys, "solve", "example", "--solver", "search", "--no-progress",
                        "-o", out)
    assert rc == 0 and "stopping with the best plan so far" in err
    assert "stopped by Ctrl-C" in text and out.exists()
    rc, _, err = run(capsys, "solve", "example", "--solver", "greedy", "--no-progress")
    assert rc == 130 and err.strip() == "evrp-eps: interrupted"
    assert signal.getsignal(signal.SIGTERM) is before


def test_evaluate_jobs(capsys):
    def table_without_times(*extra):
        rc, out, _ = run(capsys, "evaluate", "syn-ev6:2", "--solvers", "greedy", "random:10",
                         "--no-progress", *extra)
        assert rc == 0
        return [line.rsplit("|", 2)[0] for line in out.splitlines()]

    assert table_without_times("--jobs", "2") == table_without_times()
    fails(capsys, "evaluate", "syn-ev6:2", "--jobs", "0", fragments=["--jobs"])


# ------------------------------------------------------ bad values, inputs kept
def test_regression_a_negative_seed_is_named_before_anything_is_loaded(capsys, tmp_path):
    # it failed after loading, as "expected non-negative integer", naming no option
    for command in (["solve", tmp_path / "missing.json", "--solver", "random:5"],
                    ["generate", "syn-ev6", "-o", tmp_path / "x.json"]):
        fails(capsys, *command, "--seed", "-3", fragments=("--seed", "-3 must lie in [0, "))
    fails(capsys, "solve", "example", "--solver", "cp-tsn", "--seed", str(2**32),
          fragments=("--seed", "4294967296 must lie in [0, 4294967295]"))


def test_an_infinite_time_limit_is_named(capsys):
    fails(capsys, "solve", "example", "--solver", "random:5", "--time-limit", "inf",
          fragments=("--time-limit", "inf must be a finite number"))


def test_regression_an_output_that_names_an_input_is_refused_and_the_input_kept(capsys, tmp_path):
    instance = tmp_path / "ex.json"
    save_json(two_bs(), instance)
    before = instance.read_text()
    fails(capsys, "solve", instance, "--solver", "greedy", "-o", instance,
          fragments=(f"-o {instance}: is the input INSTANCE", "give another file name"))
    assert instance.read_text() == before
    solution = tmp_path / "sol.json"
    assert run(capsys, "solve", instance, "--solver", "greedy", "-o", solution)[0] == 0
    for command in (["state", solution, "--at", "1"], ["report", solution]):
        fails(capsys, *command, "-o", solution, fragments=("is the input SOLUTION",))
    assert load_result(solution).solver == "greedy"


def test_regression_a_failed_write_keeps_the_old_file_whole(tmp_path, monkeypatch):
    import evrp_eps.problem.io as io_module

    path = tmp_path / "sol.json"
    save_json(two_bs(), path)
    before = path.read_text()

    class FullDisk:  # a file that takes ten characters, then reports a full disk
        def __init__(self, f):
            self.f = f

        def write(self, text):
            self.f.write(text[:10])
            raise OSError(28, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

    monkeypatch.setattr(io_module, "open", lambda *a, **k: FullDisk(open(*a, **k)),
                        raising=False)
    try:
        save_json(late_bs(), path)
    except OSError as exc:
        assert f"cannot write {path}" in str(exc) and "No space left" in str(exc)
    else:
        raise AssertionError("the write did not fail")
    monkeypatch.undo()
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sol.json"]  # no temporary left


def test_regression_a_folder_given_as_markdown_output_is_refused_before_solving(capsys, tmp_path):
    # it ran every solver, printed the table, then failed with "Is a directory"
    fails(capsys, "evaluate", "syn-ev6:1", "--solvers", "greedy", "--markdown", tmp_path,
          fragments=(f"--markdown {tmp_path}: is a folder",))


def test_regression_a_time_limit_no_listed_solver_takes_is_warned_about(capsys):
    # it was dropped without a word: "--time-limit 5" with greedy took no time at all
    rc, _, err = run(capsys, "solve", "example", "--solver", "greedy", "--time-limit", "5",
                     "--no-progress")
    assert rc == 0 and ("--time-limit has no effect on greedy: it builds one plan and stops"
                        in err)
    rc, _, err = run(capsys, "solve", "example", "--solver", "random:3", "--time-limit", "5",
                     "--no-progress")
    assert rc == 0 and "no effect" not in err


def test_regression_an_output_under_a_file_names_the_path_given(capsys, tmp_path):
    """It named a temporary file the user never typed ('.r.5741.tmp.html'), after
    "[Errno 20]"."""
    sol = tmp_path / "sol.json"
    assert run(capsys, "solve", "example", "--solver", "greedy", "-o", sol)[0] == 0
    err = fails(capsys, "report", sol, "-o", sol / "r.html")
    assert err.strip() == f"evrp-eps: error: cannot write {sol / 'r.html'}: Not a directory"


def test_regression_outputs_that_cannot_be_written_are_refused_before_solving(
        capsys, tmp_path, monkeypatch):
    # they were found only after the solve, some outputs written and others not
    import evrp_eps.cli.main as cli_main

    def no_solve(*args, **kwargs):
        raise AssertionError("solved before checking the outputs")

    monkeypatch.setattr(cli_main, "solve", no_solve)
    a_file = tmp_path / "sol.json"
    a_file.write_text("{}")
    fails(capsys, "solve", "example", "--plot", a_file / "x",
          fragments=["--plot", "is a file, not a folder"])
    fails(capsys, "solve", "example", "-o", a_file / "x.json",
          fragments=["-o", "is a file, not a folder"])
    fails(capsys, "solve", "example", "--animate", tmp_path / "no" / "a.gif",
          fragments=["--animate", "does not exist"])
    fails(capsys, "evaluate", "example", "--markdown", tmp_path / "no" / "t.md",
          fragments=["--markdown", "does not exist"])
    if Path("/proc").is_dir():  # a folder that takes no new files, even for root
        fails(capsys, "solve", "example", "--plot", "/proc/evrp-eps-plots",
              fragments=["--plot", "cannot write in '/proc'"])
    # the solution file would be overwritten by a schedule or a plot
    fails(capsys, "solve", "example", "-o", tmp_path / "s" / "schedule.json", "--schedule",
          tmp_path / "s", fragments=["-o", "--schedule", "writes a file of that name"])
    fails(capsys, "solve", "example", "-o", tmp_path / "s" / "ev-ev0.txt", "--schedule",
          tmp_path / "s", fragments=["writes a file of that name"])
    fails(capsys, "solve", "example", "-o", tmp_path / "p" / "summary.png", "--plot",
          tmp_path / "p", fragments=["--plot", "writes a file of that name"])


def test_a_schedule_folder_with_sheets_of_other_evs_is_warned_of(capsys, tmp_path):
    folder = tmp_path / "sheets"
    folder.mkdir()
    (folder / "ev-van-9.txt").write_text("an older plan")
    rc, out, err = run(capsys, "solve", "example", "--schedule", folder, "-o",
                       folder / "sol.json", "--no-progress")
    assert rc == 0 and (folder / "sol.json").is_file() and (folder / "ev-ev0.txt").is_file()
    assert ("warning: " + str(folder) + " also holds 1 sheet of EVs not in this plan "
            "(ev-van-9.txt), left from an earlier one") in err
    rc, out, err = run(capsys, "solve", "example", "--schedule", folder, "--no-progress")
    assert rc == 0 and "also holds 1 sheet" in err


def test_regression_outputs_are_checked_before_the_work_and_kept_out_of_datasets(
        tmp_path, capsys, monkeypatch):
    # generate -o nodir/x.npz failed after generating everything; evaluate wrote its
    # CSV into a folder dataset as x.json, which then broke the dataset; '' paths
    # were taken as "not given" or as the current folder
    monkeypatch.chdir(tmp_path)
    import evrp_eps.cli.main as cli

    def never(*a, **k):
        raise AssertionError("generated before the output was checked")

    monkeypatch.setattr(cli, "generate_dataset", never)
    fails(capsys, "generate", "syn-ev6", "-n", "4", "-o", "nodir/big.npz",
          fragments=["-o nodir/big.npz: folder", "nodir' does not exist"])
    fails(capsys, "generate", "syn-ev6", "-n", "2", "-o", "", fragments=["-o '': the path is empty"])
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "syn-ev6", "-n", "2", "-o", "dd", "--no-progress"]) == 0
    before = sorted(p.name for p in (tmp_path / "dd").iterdir())
    fails(capsys, "evaluate", "dd", "--solvers", "greedy", "--csv", "dd/x.json",
          fragments=["--csv dd/x.json: is in the folder of instances DATASET dd"])
    fails(capsys, "evaluate", "dd", "--solvers", "greedy", "--csv", "",
          fragments=["--csv '': the path is empty"])
    fails(capsys, "evaluate", "", "--solvers", "greedy", fragments=["DATASET '': the name is empty"])
    assert sorted(p.name for p in (tmp_path / "dd").iterdir()) == before
    assert main(["evaluate", "dd", "--solvers", "greedy", "--csv", "dd/x.csv", "--no-progress"]) == 0


def test_regression_an_animation_too_large_for_memory_is_refused_by_flag(capsys):
    fails(capsys, "solve", "example", "--solver", "saving", "--animate", "a.gif", "--dpi",
          "10000", fragments=["--dpi 10000: dpi = 10000 must be at most 400"])
    fails(capsys, "solve", "example", "--solver", "saving", "--animate", "a.gif", "--dpi",
          "300", fragments=["--frames (default): frames = 120 at dpi = 300", "at most 88 "
                            "frames at that dpi, or write an .mp4"])


def test_regression_solver_option_errors_name_the_flag_and_a_foreign_policy_is_named(capsys):
    # -O samples=abc read "solver 'random': samples = 'abc' ...", naming no flag; and
    # --policy given to greedy said "no such policy checkpoint" instead of not applying
    fails(capsys, "solve", "example", "--solver", "random", "-O", "samples=abc",
          fragments=["-O samples=abc: solver 'random': samples = 'abc' must be an integer"])
    fails(capsys, "solve", "example", "--solver", "search", "-O", "batch=0",
          fragments=["-O batch=0: search: batch = 0 must be >= 1"])
    fails(capsys, "solve", "example", "--solver", "greedy", "--policy", "nosuch.pt",
          fragments=["--policy does not apply to greedy; it is an option of rl"])
    fails(capsys, "solve", "example", "--solver", "rl", "--policy", "nosuch.pt",
          fragments=["no such policy checkpoint: 'nosuch.pt'"])
