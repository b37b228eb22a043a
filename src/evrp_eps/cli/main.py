"""The ``evrp-eps`` command line: generate, import, solve, state, evaluate, plot, report, bound,
train, warm-up, solvers, presets.

A thin layer over the library (:mod:`evrp_eps.evaluation`,
:mod:`evrp_eps.problem`, :mod:`evrp_eps.solvers`): it parses options, calls
one library function per step and prints. Problems a user can fix (a bad
instance, option or file) end with one line ``evrp-eps: error: <message>`` on
stderr and exit status 2; an interrupt exits with 130. See ``docs/cli.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import difflib
import inspect
import math
import os
import re
import signal
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

from evrp_eps import __version__
from evrp_eps.evaluation import (EvaluationInterrupted, evaluate, format_duration,
                                  format_solution, lower_bound, warm_up)
from evrp_eps.evaluation.bound import check_options as check_bound_options
from evrp_eps.evaluation.html_report import write_report
from evrp_eps.learning.config import PolicyConfig  # (no torch: the configurations only)
from evrp_eps.evaluation.schedule import live_activity, write_schedules
from evrp_eps.plotting import animate, plot_summary
from evrp_eps.plotting.animation import (AnimationOptionError, check_animation_options,
                                         check_animation_path)
from evrp_eps.problem.clock import clock_text, parse_plan_time, parse_start_time
from evrp_eps.problem.data import InvalidInstanceError, Params, ProblemData
from evrp_eps.problem.datasets import (apply_overrides, generate_dataset, load_dataset,
                                       load_instance, output_kind, write_dataset)
from evrp_eps.problem.generators import PRESET_PATTERNS, PRESETS, parse_preset
from evrp_eps.problem.importer import import_csv
from evrp_eps.problem.io import atomic_file, save_json, write_text_atomic
from evrp_eps.problem.state_io import edit_state, load_state, save_state
from evrp_eps.simulation import StepCapError
from evrp_eps.solvers import (ALIASES, MaxRuntime, NothingLeftToPlan, Solver, load_result,
                              parse_solver,
                              parse_value, save_result, solve, solver_classes, solver_names,
                              state_at)
from evrp_eps.solvers.base import MAX_SEED, StopIgnoredWarning, option_names
from evrp_eps.solvers.cp_tsn import NoSolutionError, TimeLimitWarning
from evrp_eps.solvers.stop import interrupt_requested, stop_on_interrupt

PROG = "evrp-eps"
EXIT_USAGE = 2
EXIT_NO_SOLUTION = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141


class CliError(Exception):
    """A usage problem, reported as one line and exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of usage + message
        raise CliError(f"{message} (see '{self.prog} --help')")


def _solver_help() -> str:
    return ", ".join(solver_names()) + " (NAME:VALUE sets the main option, see 'evrp-eps solvers')"


def _positive_int(text: str, least: int = 1) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid integer value: {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{value} must be >= {least}")
    return value


def _frame_count(text: str) -> int:
    return _positive_int(text, least=2)  # (an animation has a first and a last frame)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid integer value: {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{value} must lie in [0, {MAX_SEED}]")
    return value


def _overrides(p: argparse.ArgumentParser, source: str = "the instance's") -> None:
    """--horizon and --chargers; ``source`` says whose values they replace."""
    p.add_argument("--horizon", type=float, metavar="T", default=None,
                   help=f"planning horizon T in hours (default: {source})")
    p.add_argument("--chargers", type=int, metavar="C", default=None,
                   help=f"give every charge station C chargers (default: {source})")


def _solver_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--time-limit", type=_positive_float, metavar="SECONDS", default=None,
                   help="stop each solver that can go on (random, rl:S, search, cp-tsn) after "
                        "SECONDS per instance (default: random and rl:S draw all their "
                        "samples, search runs 1000 iterations, cp-tsn stops at 1800 s)")
    p.add_argument("-O", "--option", action="append", default=[], metavar="KEY=VALUE",
                   help="set a solver option by name (repeatable), e.g. -O samples=500, "
                        "-O merge=1; 'evrp-eps solvers' lists each solver's options")
    p.add_argument("--threads", type=_positive_int, default=None, metavar="N",
                   help="CPU threads for the simulator's parallel loops and (rl) torch "
                        "(default: every core, except rl greedy decoding, which runs on one)")
    p.add_argument("--policy", metavar="CHECKPOINT.pt", default=None,
                   help="rl: policy checkpoint, or a bundled one by name: expert (the "
                        "default) or fast (the earlier one)")
    p.add_argument("--device", default=None, metavar="DEVICE",
                   help="rl: torch device, cpu, cuda or auto (default cpu)")
    p.add_argument("--no-decompose", dest="decompose", action="store_false", default=None,
                   help="cp-tsn: one model for the whole instance (small instances only)")
    p.add_argument("--balance", choices=("count", "load"), default=None,
                   help="cp-tsn: clusters of equal BS counts (default) or of equal "
                        "estimated workload (EV-hours; better where BSs differ in drain)")


# The dedicated flags and the solver option each one sets.
_FLAG_OPTIONS = {"policy": "--policy", "device": "--device", "decompose": "--no-decompose",
                 "balance": "--balance"}


def configure_solvers(texts: Sequence[str], args) -> list[Solver]:
    """The solvers named on the command line with the options given as flags.

    Each option goes to every listed solver that has it; an option that none of
    them has is an error (never silently dropped)."""
    solvers = [parse_solver(t) for t in texts]
    given: list[tuple[str, str, object]] = []  # (option, flag, value or text)
    for opt, flag in _FLAG_OPTIONS.items():
        value = getattr(args, opt)
        if value is not None:
            given.append((opt, flag, value))
    for item in args.option:
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise CliError(f"-O {item!r}: expected KEY=VALUE")
        given.append((key.strip(), f"-O {key.strip()}", text.strip()))
    flags: dict[str, str] = {}
    for opt, flag, _ in given:
        if opt in flags:  # (one would silently win over the other)
            raise CliError(f"{flags[opt]} and {flag} both set the option {opt!r}; give one")
        flags[opt] = flag
    for opt, flag, value in given:
        takers = [i for i, s in enumerate(solvers) if opt in option_names(type(s))]
        if not takers:
            names = ", ".join(s.name for s in solvers)
            classes = solver_classes()
            owners = [c.name for c in classes if opt in option_names(c)]
            if owners:
                raise CliError(f"{flag} does not apply to {names}; it is an option of "
                               f"{', '.join(owners)}")
            known = sorted({o for c in classes for o in option_names(c)})
            close = difflib.get_close_matches(opt, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CliError(f"{flag}: no solver has an option {opt!r}{hint}")
        for i in takers:
            cls = type(solvers[i])
            if opt == cls.shorthand and ":" in str(texts[i]):  # (random:50 -O samples=10)
                raise CliError(f"{texts[i]} and {flag} both set the option {opt!r}; give one")
            try:
                typed = parse_value(cls, opt, value) if isinstance(value, str) and \
                    flag.startswith("-O") else value
                solvers[i] = dataclasses.replace(solvers[i], **{opt: typed})
            except (ValueError, TypeError) as exc:  # (named by the flag the user wrote)
                shown = f"{flag}={value}" if flag.startswith("-O") else f"{flag} {value}"
                raise CliError(f"{shown}: {_one_line(exc)}") from None
    if args.threads is not None:
        import numba

        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
        set_by_o = {k.strip() for k, _, _ in (o.partition("=") for o in args.option)}
        for i, s in enumerate(solvers):  # rl sets its own threads while it solves
            if "threads" in option_names(type(s)) and "threads" not in set_by_o:
                solvers[i] = dataclasses.replace(s, threads=args.threads)
    if getattr(args, "time_limit", None) is not None and \
            not any(s.takes_stop() for s in solvers):
        names = ", ".join(s.label for s in solvers)
        each = "it builds" if len(solvers) == 1 else "each builds"
        print(f"{PROG}: warning: --time-limit has no effect on {names}: {each} one plan and "
              "stops", file=sys.stderr)
    return solvers


def _stop(args):
    return None if args.time_limit is None else MaxRuntime(args.time_limit)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _add_animation_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--animate", metavar="FILE.gif", default=None,
                   help="also write an animation of the EVs over the map (.gif, or .mp4 with ffmpeg)")
    defaults = inspect.signature(animate).parameters
    for flag, name, what in (("--frames", "frames", "frames of the animation"),
                             ("--fps", "fps", "frames per second of the animation"),
                             ("--dpi", "dpi", "dots per inch of the animation (its size)")):
        p.add_argument(flag, dest=f"animate_{name}", default=None,
                       type=_frame_count if name == "frames" else _positive_int,
                       metavar="N", help=f"{what} (default {defaults[name].default}; "
                                         "needs --animate)")


def _check_animation_args(args) -> None:
    """CliError for an animation option without --animate or a bad --animate path."""
    given = [f"--{n}" for n in ("frames", "fps", "dpi") if getattr(args, f"animate_{n}")]
    if given and not args.animate:
        raise CliError(f"{', '.join(given)} needs --animate FILE.gif")
    if args.animate:
        options = {n: getattr(args, f"animate_{n}") for n in ("frames", "fps", "dpi")}
        try:
            check_animation_options(**{n: v for n, v in options.items() if v is not None},
                                    gif=str(args.animate).lower().endswith(".gif"))
        except AnimationOptionError as exc:  # ("animate: frames = 1 must be >= 2")
            given = options[exc.option]
            raise CliError(f"--{exc.option} {'(default)' if given is None else given}: "
                           f"{str(exc).removeprefix('animate: ')}") from None
        try:
            check_animation_path(args.animate)
        except ValueError as exc:
            raise CliError(f"--animate {args.animate}: {exc}") from None


def _write_animation(result, args, progress: bool) -> None:
    options = {n: getattr(args, f"animate_{n}") for n in ("frames", "fps", "dpi")}
    path = animate(result, args.animate, progress=progress,
                   **{n: v for n, v in options.items() if v is not None})
    _echo(f"wrote animation to {path}")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{value} must be a finite number")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{value} must be > 0")
    return value


def _float_list(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid list of numbers: {text!r}") from None


def _train_parser(sub) -> None:
    from evrp_eps.learning.config import TrainConfig  # no torch: every command builds this

    d = TrainConfig()
    t = sub.add_parser(
        "train", help="train the RL node selector (imitation warm start + REINFORCE)",
        description="Train the node selector: imitation of the Saving rule (or of teacher "
                    "plans), then REINFORCE "
                    "with a baseline. Writes OUT/last.pt (resumable), OUT/best.pt (the policy "
                    "of the best validation epoch) and OUT/log.csv after every epoch. Under "
                    "torchrun it trains with DDP. See docs/rl.md.")
    t.add_argument("-o", "--output", "--out", dest="out", required=True, metavar="DIR",
                   help="run directory")
    t.add_argument("--resume", action="store_true",
                   help="continue the run in DIR from its last.pt, with the options it was started "
                        "with (options given again must match them; --epochs may grow)")
    t.add_argument("--config", default=None, choices=["fast", "paper"],
                   help=f"policy configuration (default {d.policy})")
    t.add_argument("--presets", default=None, metavar="P1,P2",
                   help=f"generator presets cycled over batches (default {','.join(d.presets)}); "
                        "with --dataset, the validation instances'")
    t.add_argument("--horizons", type=_float_list, default=None, metavar="T1,T2",
                   help="horizons in hours cycled over batches (default 12); the first is the "
                        "validation instances'; with --dataset, one: the validation instances'")
    t.add_argument("--dataset", default=None, metavar="DATASET",
                   help="train on these instances (of one size, each with its own horizon) "
                        "instead of generating them")
    t.add_argument("--valid-dataset", default=None, metavar="DATASET",
                   help="validate on these instances (any sizes, each with its own horizon) "
                        "instead of --valid-size instances per preset")
    t.add_argument("--epochs", type=_positive_int, default=None,
                   help=f"epochs in all, imitation included (default {d.epochs})")
    t.add_argument("--batches-per-epoch", type=_positive_int, default=None,
                   help=f"batches per epoch (default {d.batches_per_epoch})")
    t.add_argument("--batch-size", type=_positive_int, default=None,
                   help=f"instances per batch, all ranks together (default {d.batch_size})")
    t.add_argument("--imitation-epochs", type=int, default=None,
                   help=f"first epochs spent imitating the Saving rule (default {d.imitation_epochs})")
    t.add_argument("--baseline", default=None, choices=["rollout", "shared"],
                   help=f"REINFORCE baseline (default {d.baseline})")
    t.add_argument("--samples-per-instance", type=_positive_int, default=None,
                   help=f"sampled episodes per instance in REINFORCE (default {d.samples_per_instance})")
    t.add_argument("--lr", type=float, default=None, help=f"REINFORCE learning rate (default {d.lr})")
    t.add_argument("--imitation-lr", type=float, default=None,
                   help=f"imitation learning rate (default {d.imitation_lr})")
    t.add_argument("--grad-clip", type=float, default=None,
                   help=f"gradient norm clip (default {d.grad_clip})")
    t.add_argument("--seed", type=_seed, default=None, help=f"training seed (default {d.seed})")
    t.add_argument("--valid-size", type=_positive_int, default=None,
                   help=f"validation instances per preset (default {d.valid_size})")
    t.add_argument("--teacher", default=None, metavar="DIR",
                   help="imitate the plans in this folder of teacher chunk files "
                        "(benchmarks/expert_iteration.py writes them) instead of the Saving rule")
    t.add_argument("--teacher-weight", type=float, default=None,
                   help="REINFORCE epochs with --teacher: add this times the imitation loss "
                        f"of a teacher batch (default {d.teacher_weight:g})")
    t.add_argument("--init-policy", default=None, metavar="CHECKPOINT",
                   help="start from these weights instead of random ones: a checkpoint, or a "
                        "bundled policy by name (expert, fast)")
    t.add_argument("--policy-option", action="append", default=[], metavar="NAME=VALUE",
                   help="change a field of the policy configuration (repeatable), e.g. "
                        "--policy-option embed_dim=128 (fields: "
                        + ", ".join(f.name for f in dataclasses.fields(PolicyConfig)) + ")")
    t.add_argument("--device", default=None,
                   help="auto, cpu or cuda (default auto; with --resume, the run's)")
    t.add_argument("--threads", type=_positive_int, default=None,
                   help="torch CPU threads (default: torch's choice; with --resume, the run's)")
    t.add_argument("--no-progress", action="store_true", help="no progress bars")
    t.set_defaults(run=cmd_train)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="EV routing for emergency power supply: "
                     "generate instances, solve, evaluate.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    g = sub.add_parser("generate", help="write synthetic instances of a preset",
                       description="Write N instances of a generator preset.")
    g.add_argument("preset", metavar="PRESET", help="e.g. syn-ev6, syn-ev12, syn-th-24 "
                   "(see 'evrp-eps presets')")
    g.add_argument("-n", type=_positive_int, default=1, metavar="N",
                   help="number of instances (default 1)")
    g.add_argument("--seed", type=_seed, default=0, help="generation seed (default 0)")
    _overrides(g, "the preset's")
    g.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="a .json file (N = 1), a .npz batch, or a directory "
                        "(written as PRESET-0000.json, ...)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.set_defaults(run=cmd_generate)

    s = sub.add_parser("solve", help="solve one instance and print the plan",
                       description="Solve one instance and print its metrics and routes.")
    s.add_argument("instance", metavar="INSTANCE",
                   help="an instance .json file, or 'example' (the bundled example)")
    s.add_argument("--solver", default="greedy", help=f"one of {_solver_help()} (default greedy)")
    s.add_argument("--seed", type=_seed, default=0, help="solver seed (default 0)")
    _overrides(s)
    _solver_options(s)
    s.add_argument("--start-time", default=None, metavar="ISO",
                   help="wall-clock time of the instance's t = 0 (with --state: of the plan "
                        "the state was taken from, not of the state's time), ISO 8601 with a "
                        "zone (e.g. 2026-12-16T04:00+09:00); default: the instance's, if any")
    s.add_argument("--state", metavar="STATE.json", default=None,
                   help="plan from this live state (time, what each EV is doing, measured BS "
                        "batteries) instead of t = 0; see docs/state-format.md")
    s.add_argument("-o", "--output", metavar="SOLUTION.json", default=None,
                   help="also write the solution (metrics, plan, timed actions) as JSON")
    s.add_argument("--schedule", metavar="DIR", default=None,
                   help="also write driver schedules: DIR/schedule.csv, schedule.json, ev-ID.txt")
    _add_animation_args(s)
    s.add_argument("--plot", metavar="DIR", default=None,
                   help="also draw the plan (down count, batteries, routes) into DIR/summary.png")
    s.add_argument("--no-progress", action="store_true",
                   help="no progress bar (the search shows its phase and best obj on stderr)")
    s.set_defaults(run=cmd_solve)

    e = sub.add_parser("evaluate", help="run solvers over a dataset, print a table",
                       description="Run solvers over a dataset and print mean dist, down, obj "
                                   "and total time per solver, one row each.")
    e.add_argument("dataset", metavar="DATASET",
                   help="a .npz batch, a directory of .json, a .json file, 'example', or "
                        "PRESET:N[:SEED] generated on the fly (e.g. syn-ev12:100:0)")
    e.add_argument("--solvers", nargs="+", default=["noop", "greedy"], metavar="SOLVER",
                   help=f"solvers to run, in order; {_solver_help()} (default: noop greedy)")
    e.add_argument("--seed", type=_seed, default=0, help="solver seed (default 0)")
    _overrides(e, "each instance's")
    _solver_options(e)
    e.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                   help="solve N instances at once, each in a process of its own, for the "
                        "solvers that take one instance at a time (random, rl:S, search, "
                        "cp-tsn, exhaustive), sharing --threads among them; at most the "
                        "number of cores, since under --time-limit more jobs leave each less "
                        "time (default 1)")
    e.add_argument("--markdown", metavar="OUT.md", help="also write the table as Markdown")
    e.add_argument("--csv", metavar="OUT.csv", help="also write one row per solver as CSV")
    e.add_argument("--per-instance", metavar="OUT.csv",
                   help="also write one row per instance x solver as CSV")
    e.add_argument("--no-progress", action="store_true", help="no progress bars")
    e.set_defaults(run=cmd_evaluate)

    im = sub.add_parser("import", help="write an instance from CSV files of sites and fleet",
                        description="Build a validated instance from base_stations.csv, "
                                    "charge_stations.csv and evs.csv (columns in "
                                    "docs/import.md), with straight-line or great-circle "
                                    "distances, or a road matrix (CSV, or OSRM / Valhalla "
                                    "table JSON).")
    im.add_argument("--base-stations", required=True, metavar="BS.csv",
                    help="the base stations: id, position, battery capacity and consumption")
    im.add_argument("--charge-stations", required=True, metavar="CS.csv",
                    help="the charge stations: id, position, charge rate, chargers")
    im.add_argument("--evs", required=True, metavar="EVS.csv",
                    help="the fleet: id, start charge station, battery and rates")
    im.add_argument("--distances", default=None, metavar="MATRIX.csv|.json",
                    help="road distances (km) or durations; default: from the positions")
    im.add_argument("--horizon", type=float, default=None, metavar="T",
                    help="planning horizon in hours (default 12)")
    im.add_argument("--name", default=None,
                    help="instance name (default: the output file's name, e.g. city for "
                         "city.json; state files are checked against it)")
    im.add_argument("--start-time", default="", metavar="ISO",
                    help="wall-clock time of the plan's start, ISO 8601 with a zone (e.g. "
                         "2026-12-16T04:00+09:00): schedules and reports then show clock times")
    im.add_argument("-o", "--output", required=True, metavar="INSTANCE.json",
                    help="the instance file to write")
    im.set_defaults(run=cmd_import)

    ls = sub.add_parser("state", help="write the live state a saved solution reaches at a time",
                        description="Replay a solution file written by 'solve -o' up to a "
                                    "time and write the live state there: every EV's activity, "
                                    "the BS batteries. Edit it (a breakdown, a measured battery) "
                                    "and re-plan with 'solve INSTANCE --state STATE.json'.")
    ls.add_argument("solution", metavar="SOLUTION.json")
    ls.add_argument("--at", required=True, metavar="TIME",
                    help="the time on the plan's clock: hours since the start (3.5), or "
                         "h:mm since the start (3:30); for a plan with a start time, HH:MM "
                         "is the wall-clock time as the schedules print it (14:30, "
                         "02:00 +1d)")
    ls.add_argument("--out-of-service", action="append", default=[], metavar="EV",
                    help="this EV is out of service until the horizon (e.g. a breakdown): "
                         "it stays at the BS or CS it is at (at a BS it keeps the BS "
                         "occupied); on the road it stops at the CS it was driving to, or, on "
                         "its way to a BS, at the CS nearest that BS (so that it holds no BS); "
                         "repeatable")
    ls.add_argument("--bs-battery", action="append", default=[], metavar="BS=KWH",
                    help="a measured BS battery (kWh; 0 = down); repeatable")
    ls.add_argument("--horizon", type=_positive_float, metavar="T", default=None,
                    help="the blackout lasts T hours, not the plan's horizon: the state is "
                         "taken on the instance with horizon T, also after the plan's last "
                         "decision; re-plan it with 'solve INSTANCE --state STATE.json "
                         "--horizon T'")
    ls.add_argument("-o", "--output", required=True, metavar="STATE.json")
    ls.set_defaults(run=cmd_state)

    pl = sub.add_parser("plot", help="draw a saved solution (down count, batteries, routes)",
                        description="Replay a solution file written by 'solve -o' and draw it: "
                                    "DIR/summary.png (BSs down over time, BS and EV "
                                    "batteries, the route network).")
    pl.add_argument("solution", metavar="SOLUTION.json")
    pl.add_argument("-o", "--output", metavar="DIR", default="plots",
                    help="directory for the figures (default ./plots)")
    _add_animation_args(pl)
    pl.add_argument("--no-progress", action="store_true",
                    help="no progress bar of the animation's frames")
    pl.set_defaults(run=cmd_plot)

    rp = sub.add_parser("report", help="one self-contained HTML report of a saved solution",
                        description="Replay a solution file written by 'solve -o' and write one "
                                    "HTML file with its metrics, figures, map and driver "
                                    "schedules; it opens offline in any browser.")
    rp.add_argument("solution", metavar="SOLUTION.json")
    rp.add_argument("-o", "--output", metavar="REPORT.html", default="report.html",
                    help="the HTML file to write (default report.html)")
    rp.set_defaults(run=cmd_report)

    bd = sub.add_parser("bound", help="how far a saved plan can at most be from the best plan",
                        description="Replay a solution file written by 'solve -o', compute a "
                                    "proven lower bound on the obj of every plan of its "
                                    "instance (a time-indexed relaxation; see "
                                    "docs/solvers.md) and print how far above it the plan "
                                    "is. The bound is valid at any time limit; a longer one "
                                    "may raise it.")
    bd.add_argument("solution", metavar="SOLUTION.json")
    bd.add_argument("--time-limit", type=_positive_float, default=60.0, metavar="SECONDS",
                    help="wall-clock limit of each solve of the relaxation (default 60); "
                         "building each model comes on top (about 1 s on 50 BSs, 5 s on "
                         "200)")
    bd.add_argument("--step", type=_positive_float, default=0.25, metavar="H",
                    help="time grid of the relaxation in hours (default 0.25)")
    bd.add_argument("--node-limit", type=_positive_int, default=None, metavar="N",
                    help="branch-and-bound nodes of SCIP at most (default: no limit); if it "
                         "stops SCIP before the time limit, the bound is the same on any machine")
    bd.add_argument("--no-progress", action="store_true",
                    help="no progress bar of the seconds each solve has spent")
    bd.set_defaults(run=cmd_bound)

    _train_parser(sub)
    wu = sub.add_parser(
        "warm-up", help="compile the solvers' kernels now, so that later runs start at once",
        description="Compile the simulator's kernels and what each solver needs (or load "
                    "them from the disk cache), on a tiny instance, and print the seconds "
                    "each took. The compiled kernels are cached on disk, so that a later "
                    "'evrp-eps solve' (or a program's first solve) starts in about a second "
                    "instead of compiling for a minute or two: run it once after installing, "
                    "e.g. when preparing the machines a dispatch team will plan on.")
    wu.add_argument("--solvers", nargs="+", default=None, metavar="SOLVER",
                    help=f"solvers to warm up; {_solver_help()} (default: all of them)")
    wu.set_defaults(run=cmd_warm_up)

    sv = sub.add_parser("solvers", help="list the registered solvers")
    sv.set_defaults(run=cmd_solvers)
    pr = sub.add_parser("presets", help="list the instance generator presets")
    pr.set_defaults(run=cmd_presets)
    return parser


# ---------------------------------------------------------------- subcommands
def cmd_generate(args) -> int:
    name = parse_preset(args.preset).name
    kind = output_kind(args.output, args.n, name)  # fail before generating anything
    check_writable("-o", args.output, folder=kind == "dir")
    instances = generate_dataset(name, args.n, args.seed, horizon_h=args.horizon,
                                 chargers=args.chargers, progress=not args.no_progress)
    paths = write_dataset(instances, args.output, name)
    where = str(paths[0])
    if len(paths) > 1:
        where = f"{args.output} ({paths[0].name} .. {paths[-1].name})"
    print(f"wrote {len(instances)} instance{'s' if len(instances) != 1 else ''} of {name} "
          f"(seed {args.seed}, T = {instances[0].horizon_h:g} h) to {where}")
    return 0


def refuse_overwriting_inputs(outputs, inputs) -> None:
    """Refuse an output file path that names one of the command's input files
    (writing it would replace that input) or, ending in a path separator, a
    folder (the file would be written under the folder's name). Both are
    (flag, path) pairs; None paths are skipped."""
    for out_flag, out in outputs:
        if out and str(out).endswith(("/", os.sep)):
            raise CliError(f"{out_flag} {out}: names a folder (it ends in a path "
                           "separator); give a file name")
        for in_flag, source in inputs:
            if out and source and os.path.isfile(out) and os.path.isfile(source) \
                    and os.path.samefile(out, source):
                raise CliError(f"{out_flag} {out}: is the input {in_flag} {source}; writing "
                               "it would replace that file: give another file name")
            # a folder of instances is read as all its .json files: one written there
            # would replace one of them, or be read as one the next time
            if out and source and os.path.isdir(source) and \
                    Path(out).suffix.lower() == ".json" and \
                    Path(out).absolute().parent.is_dir() and \
                    os.path.samefile(Path(out).absolute().parent, source):
                raise CliError(f"{out_flag} {out}: is in the folder of instances {in_flag} "
                               f"{source}, which is read as all its .json files; write it "
                               "elsewhere")


def check_writable(flag: str, path: str, folder: bool = False) -> None:
    """CliError unless the output ``path`` of ``flag`` can be written: a file in an
    existing folder that takes new files, or (``folder``) a folder that exists or can
    be made there. Checked before any work, so that no long solve ends in an error
    about where to put its result."""
    if not str(path).strip():  # ('' would be the current folder, or nothing at all)
        raise CliError(f"{flag} {path!r}: the path is empty")
    target = Path(path).expanduser().absolute()
    if folder:
        if target.exists() and not target.is_dir():
            raise CliError(f"{flag} {path}: a file of that name exists; give a folder")
        where = target  # the first folder up the path that exists must take new ones
        while not where.exists():
            where = where.parent
        if not where.is_dir():
            raise CliError(f"{flag} {path}: {str(where)!r} is a file, not a folder")
    else:
        if target.is_dir():
            raise CliError(f"{flag} {path}: is a folder; give a file name")
        where = target.parent
        if not where.is_dir():
            what = "is a file, not a folder" if where.exists() else "does not exist"
            raise CliError(f"{flag} {path}: folder {str(where)!r} {what}")
    try:
        with tempfile.TemporaryFile(dir=where):
            pass
    except OSError as exc:
        raise CliError(f"{flag} {path}: cannot write in {str(where)!r} "
                       f"({exc.strerror or type(exc).__name__})") from None


SCHEDULE_FILES = ("schedule.csv", "schedule.json", "ev-*.txt")
"""What --schedule writes into its folder (a sheet per EV: ev-<id>.txt)."""
PLOT_FILES = ("summary.png",)
"""What --plot writes into its folder."""


def check_outputs(args) -> None:
    """Refuse, before any solving, output paths that could only fail afterwards,
    and a solution file that the schedules or plots would then overwrite."""
    refuse_overwriting_inputs([("-o", args.output)],
                              [("INSTANCE", args.instance), ("--state", args.state)])
    folders = [(flag, folder, names) for flag, folder, names in (
        ("--schedule", args.schedule, SCHEDULE_FILES), ("--plot", args.plot, PLOT_FILES))
        if folder]
    out = Path(args.output).absolute() if args.output else None
    for flag, folder, names in folders:
        if out is not None and out.parent == Path(folder).absolute() and any(
                out.match(n) for n in names):
            raise CliError(f"-o {args.output}: {flag} {folder} writes a file of that name "
                           "there; give the solution another name or folder")
    if args.output:
        check_writable("-o", args.output)
    for flag, folder, _ in folders:
        check_writable(flag, folder, folder=True)
    _check_animation_args(args)
    if args.animate:
        check_writable("--animate", args.animate)


def _with_start_time(data: ProblemData, text: str) -> ProblemData:
    """``data`` with the start time given on the command line; a CliError naming
    the flag (not the instance's field) where it is not one."""
    if text:  # ('' clears it)
        try:
            parse_start_time(text)
        except ValueError as exc:
            raise CliError(f"--start-time {exc}") from None
    return data.replace(start_time=text)


def cmd_solve(args) -> int:
    solver = configure_solvers([args.solver], args)[0]  # fail before loading anything
    check_outputs(args)
    data = apply_overrides([load_instance(args.instance)], args.horizon, args.chargers)[0]
    replaced = data.start_time
    if args.start_time is not None:
        data = _with_start_time(data, args.start_time)
    if args.state:
        data = load_state(args.state, data)
        if args.start_time is not None and replaced and (
                parse_start_time(replaced) != parse_start_time(data.start_time)):
            # (a dispatcher may take it for the state's time: every sheet would shift)
            t = data.start.time_h
            print(f"{PROG}: warning: --start-time {args.start_time} replaces the instance's "
                  f"start time {replaced} as the time of t = 0, so the state's time "
                  f"({t:g} h) reads {clock_text(data.start_time, t)} instead of "
                  f"{clock_text(replaced, t)}: give --start-time only to change when the "
                  "plan began", file=sys.stderr)
    # an anytime solver stops on a first Ctrl-C with its best plan, which is then
    # printed and written as usual; solvers that build one plan abort at once
    guard = stop_on_interrupt(_notice_interrupt) if solver.stops_on_interrupt() \
        else contextlib.nullcontext()
    with guard:
        warm_up(solvers=[solver])  # time the solver, not the kernels' loading (a tiny instance)
        result = solve(data, solver, _stop(args), args.seed, progress=not args.no_progress)
        interrupted = interrupt_requested()
    if interrupted:
        print(f"{PROG}: warning: interrupted: this is the best plan found before the "
              "interruption", file=sys.stderr)
    _echo(format_solution(result))
    if args.output:
        _echo(f"wrote solution to {save_result(result, args.output)}")
    if args.schedule:
        paths = write_schedules(result, args.schedule)
        _echo(f"wrote {len(paths)} schedule files to {args.schedule}")
        written = {p.name for p in paths}
        stale = sorted(p.name for p in Path(args.schedule).glob("ev-*.txt")
                       if p.name not in written)
        if stale:  # (a dispatcher could hand out a sheet of an older plan)
            shown = ", ".join(stale[:3]) + (", ..." if len(stale) > 3 else "")
            print(f"{PROG}: warning: {args.schedule} also holds {len(stale)} sheet"
                  f"{'s' if len(stale) > 1 else ''} of EVs not in this plan ({shown}), "
                  "left from an earlier one: remove them before handing the sheets out",
                  file=sys.stderr)
    if args.plot:
        _echo(f"wrote plots to {_save_summary_plot(result, args.plot)}")
    if args.animate:
        _write_animation(result, args, progress=not args.no_progress)
    return 0


def _echo(text: str) -> None:
    """Print a line of a command's report. Once stdout is a closed pipe
    ('evrp-eps solve ... | head -1'), the lines are dropped, not the files the
    command goes on to write."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        _silence_stdout()


def _notice_interrupt() -> None:
    print(f"\n{PROG}: interrupted: stopping with the best plan so far (Ctrl-C again to "
          "abort)", file=sys.stderr, flush=True)


def cmd_import(args) -> int:
    if str(args.output).lower().endswith(".npz"):  # (the file would hold JSON)
        raise CliError(f"-o {args.output!r}: import writes one instance as JSON; give a "
                       "name ending in .json")
    refuse_overwriting_inputs([("-o", args.output)], [
        ("--base-stations", args.base_stations), ("--charge-stations", args.charge_stations),
        ("--evs", args.evs), ("--distances", args.distances)])
    params = Params() if args.horizon is None else Params(horizon_h=args.horizon)
    data = import_csv(args.base_stations, args.charge_stations, args.evs, args.distances,
                      params=params,
                      name=Path(args.output).stem if args.name is None else args.name)
    if args.start_time:
        data = _with_start_time(data, args.start_time)
    save_json(data, args.output)
    roads = "road matrix" if args.distances else f"{data.coordinates} distances"
    print(f"instance {data.name or '(unnamed)'}: {data.n_bs} BS, {data.n_cs} CS, "
          f"{data.n_ev} EV, T = {data.horizon_h:g} h, {roads}")
    print(f"wrote instance to {args.output}")
    return 0


def cmd_state(args) -> int:
    refuse_overwriting_inputs([("-o", args.output)], [("SOLUTION", args.solution)])
    measured = {}
    for item in args.bs_battery:
        ident, _, value = item.partition("=")
        try:
            kwh = float(value)
        except ValueError:  # also no '=' at all: the value is then empty
            comma = " (a decimal point, not a comma)" if "," in value else ""
            raise CliError(f"--bs-battery {item!r}: expected BS=KWH, e.g. bs3=2.5"
                           f"{comma}") from None
        if ident.strip() in measured:  # (which of two readings would be meant?)
            raise CliError(f"--bs-battery {item!r}: {ident.strip()!r} is given twice "
                           f"(also = {measured[ident.strip()]:g})")
        measured[ident.strip()] = kwh
    result = load_result(args.solution)
    if args.horizon is not None:  # (the plan's decisions are the same on a longer horizon)
        try:
            result = dataclasses.replace(result, data=result.data.with_horizon(args.horizon))
        except ValueError as exc:
            raise CliError(f"--horizon {args.horizon:g}: {_one_line(exc)}") from None
    try:
        at_h = parse_plan_time(args.at, result.data.start_time)
    except ValueError as exc:
        raise CliError(f"--at {exc}") from None
    plain = _is_number(args.at)
    try:
        live = state_at(result, at_h)
    except ValueError as exc:
        if isinstance(exc, NothingLeftToPlan) and args.horizon is None:
            exc = ValueError(f"{exc}; for a blackout that lasts longer than the plan's "
                             f"{result.data.horizon_h:g} h, give --horizon T")
        if plain:
            raise exc from None
        start_time, d = result.data.start_time, result.data
        last = result.record.last_decision_h()
        if not start_time:
            clock = ""
        elif "must lie in" in str(exc):
            clock = (f" (from {clock_text(start_time, d.start.time_h if d.start else 0.0)} "
                     f"to {clock_text(start_time, d.horizon_h)} on the wall clock)")
        else:  # (after the last decision: the latest time that works, on the wall clock)
            clock = "" if last is None else \
                f" (the last decision: {clock_text(start_time, math.floor(last * 60) / 60)})"
        raise CliError(f"--at {args.at.strip()!r} is {at_h:.6g} h after the plan's start; "
                       f"{exc}{clock}") from None
    data = edit_state(live, args.out_of_service, measured)
    path = save_state(data, args.output)
    counts: dict[str, int] = {}
    for k in range(data.n_ev):
        doing = live_activity(data, k)
        counts[doing] = counts.get(doing, 0) + 1
    doing = ", ".join(f"{n} {a}" for a, n in counts.items())
    down = sum(b <= 0 for b in data.start.bs_battery_kwh)
    when = f"{at_h:g} h" if plain else f"{args.at.strip()} ({at_h:g} h)"
    print(f"state at {when}: EVs {doing}; {down} of {data.n_bs} BS down")
    for note in filter(None, data.start.note.split("; ")):  # (what the edits did)
        print(f"note: {note}")
    print(f"wrote state to {path}")
    return 0


def cmd_plot(args) -> int:
    _check_animation_args(args)
    refuse_overwriting_inputs([("--animate", args.animate)], [("SOLUTION", args.solution)])
    check_writable("-o", args.output, folder=True)
    if Path(args.output).suffix.lower() in (".png", ".pdf", ".svg", ".jpg", ".jpeg") \
            and not Path(args.output).is_dir():  # (it made a folder named fig.png)
        raise CliError(f"-o {args.output}: plot writes into a folder (summary.png there); "
                       "give a folder name")
    if args.animate:
        check_writable("--animate", args.animate)
    result = load_result(args.solution)
    print(f"wrote plots to {_save_summary_plot(result, args.output)}")
    if args.animate:
        _write_animation(result, args, progress=not args.no_progress)
    return 0


def cmd_report(args) -> int:
    refuse_overwriting_inputs([("-o", args.output)], [("SOLUTION", args.solution)])
    if Path(args.output).suffix.lower() not in (".html", ".htm"):
        raise CliError(f"-o {args.output}: the report is an HTML page; give a .html file name")
    print(f"wrote report to {write_report(load_result(args.solution), args.output)}")
    return 0


WEAK_BOUND_GAP = 1.0
"""A gap above this (100 %: a plan twice the bound) is printed with a word on what it
says: little, the relaxation being weak there."""


def cmd_bound(args) -> int:
    solution = load_result(args.solution)
    m = solution.metrics
    try:  # options and instance checked before anything is printed
        check_bound_options(solution.data, args.step, args.time_limit, args.node_limit)
        print(f"plan   obj {m.obj:.4f} (dist {m.dist_km:.0f} km/EV, down {m.down:.3g})",
              flush=True)
        # a first Ctrl-C stops SCIP with the bound it has proven so far
        with stop_on_interrupt(_notice_bound_interrupt):
            bound = lower_bound(solution.data, step_h=args.step, time_limit_s=args.time_limit,
                                node_limit=args.node_limit, progress=not args.no_progress)
    except (ValueError, RuntimeError) as exc:  # (RuntimeError: stopped without a bound)
        text = str(exc).replace("lower_bound: ", "bound: ", 1)
        for name, flag in (("step_h", "--step"), ("time_limit_s", "--time-limit"),
                           ("node_limit", "--node-limit")):  # (the command line's words)
            text = text.replace(f"{name} = ", f"{flag} ")
        raise CliError(text) from None
    how = ("solved to optimality" if bound.optimal else "stopped by Ctrl-C"
           if bound.stopped_by == "interrupt" else f"stopped at its {bound.stopped_by}"
           + ("" if bound.linear_solved else "; the linear model was not solved in time"))
    # the grid the model used: the horizon in whole periods of at most --step
    periods = max(1, math.ceil(solution.data.horizon_h / args.step - 1e-9))
    print(f"bound  obj >= {bound.obj:.4f} ({solution.data.horizon_h / periods:.3g} h grid, "
          f"{how}, {format_duration(bound.time_s)})")
    if bound.obj > m.obj + 1e-6 * max(1.0, abs(m.obj)):  # (a bound above a plan is a bug)
        print(f"{PROG}: warning: the bound is above this plan's obj, which no valid bound "
              "is: please report it with the solution file", file=sys.stderr)
    if bound.obj > 0:
        gap = max(0.0, m.obj / bound.obj - 1)  # (the solvers' tolerances: never below 0)
        print(f"the plan is at most {100 * gap:.1f} % above the best plan")
        if gap > WEAK_BOUND_GAP:
            print("the bound is far below the plan, so it says little here: the model it "
                  "solves lets EVs deliver just the energy each station needs, when it needs "
                  "it, which real discharges (until the station is full or the EV at its "
                  "limit) and routes do not allow")
    elif m.obj > 0:
        print("the bound is 0: it says nothing about this plan"
              + ("" if bound.optimal else "; a longer --time-limit may raise it"))
    else:
        print("the plan is optimal (obj 0)")
    return 0


def _notice_bound_interrupt() -> None:
    print(f"\n{PROG}: interrupted: stopping with the bound proven so far (Ctrl-C again to "
          "abort)", file=sys.stderr, flush=True)


def _save_summary_plot(solution, out_dir: str) -> str:
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "summary.png")
    fig = plot_summary(solution)
    with atomic_file(path, binary=True) as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return path


def cmd_evaluate(args) -> int:
    if not args.dataset.strip():  # (it would evaluate the current folder)
        raise CliError("DATASET '': the name is empty")
    solvers = configure_solvers(args.solvers, args)  # fail before loading or generating
    outputs = [(flag, out) for flag, out in (("--markdown", args.markdown), ("--csv", args.csv),
                                            ("--per-instance", args.per_instance))
               if out is not None]  # ('' is refused by name, not taken as not given)
    for i, (flag, out) in enumerate(outputs):
        check_writable(flag, out)
        for other, earlier in outputs[:i]:
            if os.path.abspath(out) == os.path.abspath(earlier):
                raise CliError(f"{flag} {out}: also given as {other}; each output needs a "
                               "file of its own")
    refuse_overwriting_inputs(outputs, [("DATASET", args.dataset)])
    progress = not args.no_progress
    instances = load_dataset(args.dataset, progress=progress)
    try:
        table = evaluate(instances, solvers, stop=_stop(args), seed=args.seed,
                         progress=progress, chargers=args.chargers, horizon_h=args.horizon,
                         dataset=args.dataset, jobs=args.jobs)
    except EvaluationInterrupted as exc:  # keep what was solved before the Ctrl-C
        table = exc.table
        if not table.rows:
            raise
        print(f"\n{PROG}: interrupted: the table and files hold the instances solved "
              "before the interruption", file=sys.stderr, flush=True)
    text = f"{table.caption()}\n\n{table.to_markdown()}"
    _echo(text.removesuffix("\n"))
    if args.markdown:
        write_text_atomic(args.markdown, text)
    if args.csv:
        table.to_csv(args.csv)
    if args.per_instance:
        table.per_instance_csv(args.per_instance)
    return EXIT_INTERRUPTED if table.interrupted else 0


def cmd_train(args) -> int:
    from evrp_eps import _openmp

    _openmp.prefer_spinning()  # before torch loads OpenMP: training owns the machine
    from evrp_eps.learning.config import TrainConfig
    from evrp_eps.learning.train import stored_run_settings, stored_train_config, train

    if not args.resume:
        check_writable("-o", args.out, folder=True)
    # a resumed run takes the threads and device it ran with (they change the sums)
    settings = stored_run_settings(args.out) if args.resume else {}
    threads = args.threads or settings.get("threads")
    device = args.device or settings.get("device") or "auto"
    if threads:
        import torch
        torch.set_num_threads(threads)
    given = {"presets": args.presets, "horizons_h": args.horizons, "dataset": args.dataset,
             "valid_dataset": args.valid_dataset,
             "epochs": args.epochs, "batches_per_epoch": args.batches_per_epoch,
             "batch_size": args.batch_size, "imitation_epochs": args.imitation_epochs,
             "baseline": args.baseline, "samples_per_instance": args.samples_per_instance,
             "lr": args.lr, "imitation_lr": args.imitation_lr, "grad_clip": args.grad_clip,
             "seed": args.seed, "valid_size": args.valid_size, "policy": args.config,
             "teacher": args.teacher, "teacher_weight": args.teacher_weight,
             "init_policy": args.init_policy}
    given = {k: v for k, v in given.items() if v is not None}
    if args.policy_option:
        given["policy_overrides"] = _policy_overrides(args.policy_option)
    if "presets" in given:
        given["presets"] = tuple(p.strip() for p in given["presets"].split(",") if p.strip())
        for p in given["presets"]:
            parse_preset(p)
    # a resumed run keeps the options it was started with; those given again are
    # checked against them when it resumes
    base = stored_train_config(args.out) if args.resume else TrainConfig()
    try:
        config = dataclasses.replace(base, **given)
    except ValueError as exc:  # (in the config's words: the flags are named beside them)
        raise CliError(f"{_one_line(exc)}{_train_flags(str(exc), given, base)}") from None
    from evrp_eps.learning.device import resolve_device
    try:
        resolve_device(device)
    except ValueError as exc:
        raise CliError(f"--device {device}: {exc}") from None
    result = train(config, args.out, device=device, resume=args.resume,
                   progress=not args.no_progress, verbose=True)
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"best epoch {result.best_epoch}: validation obj {result.best_valid_obj:.4f}; "
              f"policy in {result.best_path}, log in {result.out_dir / 'log.csv'}")
    return 0


_TRAIN_FLAGS = {"horizons_h": "--horizons", "policy": "--config",
                "policy_overrides": "--policy-option"}
"""Training config fields whose flag is not the field's name in dashes."""


def _flag_text(value) -> str:
    """A config value as a flag takes it: '12,24' for (12.0, 24.0), '0.5' for 0.5."""
    if isinstance(value, (tuple, list)):
        return ",".join(_flag_text(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _train_flags(message: str, given: dict, base) -> str:
    """' (on the command line: --epochs 5; --imitation-epochs, not given: 8)' for the
    config fields ``message`` names: a user who gave --epochs 5 never wrote 8."""
    named = []
    for f in dataclasses.fields(base):
        if re.search(rf"\b{f.name}\b", message):
            flag = _TRAIN_FLAGS.get(f.name, "--" + f.name.replace("_", "-"))
            named.append(f"{flag} {_flag_text(given[f.name])}" if f.name in given else
                         f"{flag}, not given: {_flag_text(getattr(base, f.name))}")
    return f" (on the command line: {'; '.join(named)})" if named else ""


def _policy_overrides(items: Sequence[str]) -> tuple[tuple[str, object], ...]:
    """``--policy-option NAME=VALUE`` texts, each value typed by its policy config field
    (read as ``-O`` reads a solver option)."""
    out: dict[str, object] = {}
    for item in items:
        name, eq, text = (part.strip() for part in item.partition("="))
        if not eq or not name:
            raise CliError(f"--policy-option {item!r}: expected NAME=VALUE")
        if name in out:  # (one would silently win over the other)
            raise CliError(f"--policy-option {name} is given twice")
        out[name] = parse_value(PolicyConfig, name, text, "--policy-option")
    return tuple(out.items())


def cmd_warm_up(args) -> int:
    # (by default the package's own solvers: an installed plug-in is warmed up by name)
    names = args.solvers if args.solvers is not None else solver_names(installed=False)
    solvers = [parse_solver(name) for name in names]  # fail before compiling anything
    for n, solver in enumerate(solvers):  # (as evaluate: it would be warmed up twice)
        if solver in solvers[:n]:
            raise CliError(f"--solvers: {names[n]!r} is listed twice (as "
                           f"{names[solvers.index(solver)]!r})")
    start = time.perf_counter()
    for label, todo in [("simulator", [])] + [(s.label, [s]) for s in solvers]:
        tic = time.perf_counter()
        warm_up(solvers=todo)
        print(f"{label:<12} {format_duration(time.perf_counter() - tic):>8}", flush=True)
    print(f"warmed up {len(solvers)} solver{'s' * (len(solvers) != 1)} in "
          f"{format_duration(time.perf_counter() - start)}; later runs load the cached kernels")
    return 0


def cmd_solvers(args) -> int:
    classes = solver_classes()
    heads = [f"{c.name}[:{c.shorthand.upper()}]" if c.shorthand else c.name for c in classes]
    width = max(len(h) for h in heads)
    for head, cls in zip(heads, classes):
        aliases = sorted(a for a, target in ALIASES.items() if target == cls.name)
        extra = f"  (aliases: {', '.join(aliases)})" if aliases else ""
        print(f"{head:<{width}}  {cls.description}{extra}")
        options = [f"{f.name}={f.default!r}" for f in dataclasses.fields(cls)]
        if options:
            print(f"{'':<{width}}    options: {', '.join(options)}")
        if cls.uses_stop:
            print(f"{'':<{width}}    stops at --time-limit{cls.stop_note}")
    return 0


def cmd_presets(args) -> int:
    print(f"{'preset':<16} {'layout':<10} {'n_ev':>4} {'n_bs':>4} {'n_cs':>4} {'T (h)':>5}")
    for name in PRESETS:
        p = parse_preset(name)
        print(f"{p.name:<16} {p.layout:<10} {p.n_ev:>4} {p.n_bs:>4} {p.n_cs:>4} {p.horizon_h:>5g}")
    print(f"patterns (any N, M, T >= 1): {', '.join(PRESET_PATTERNS)}")
    return 0


# ----------------------------------------------------------------------- main
def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        msg = f"{exc.strerror}: {exc.filename}"
    elif isinstance(exc, OSError) and exc.strerror:  # (no "[Errno 20]" in front)
        msg = exc.strerror
    else:
        msg = str(exc) or type(exc).__name__
    return " ".join(msg.split())


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that Python's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no real file descriptor (tests)
        pass


@contextlib.contextmanager
def _terminate_as_interrupt():
    """Within this block a SIGTERM (a service manager stopping the program, a batch
    system's time limit) is handled as a Ctrl-C would be at that moment: an
    anytime solve stops with its best plan, an evaluation keeps what it solved."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_sigterm(signum, frame):
        handler = signal.getsignal(signal.SIGINT)
        if callable(handler):
            handler(signal.SIGINT, frame)
        else:  # SIGINT ignored or left to the system: stop as an interrupt does
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    def show_warning(message, category, *_args, **_kwargs):
        print(f"{PROG}: warning: {message}", file=sys.stderr)

    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # (named with the command's own help, not the program's)
            raise CliError(f"unrecognized arguments: {' '.join(extra)} (see "
                           f"'{PROG} {args.command} --help')")
        with warnings.catch_warnings(), _terminate_as_interrupt():
            warnings.simplefilter("always", TimeLimitWarning)
            # (configure_solvers says so itself, in the command line's words)
            warnings.simplefilter("ignore", StopIgnoredWarning)
            warnings.showwarning = show_warning
            return int(args.run(args) or 0)
    except NoSolutionError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NO_SOLUTION
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BrokenPipeError:  # e.g. 'evrp-eps presets | head': stop quietly
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (CliError, InvalidInstanceError, ValueError, OSError, StepCapError) as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError as exc:  # e.g. a pattern of a hundred billion BSs
        print(f"{PROG}: error: out of memory ({_one_line(exc)}): the instance, or a model "
              "of it, is too large for this machine", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
