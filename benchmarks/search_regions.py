"""The search on large instances, region by region against the whole instance at once.

    python benchmarks/search_regions.py [--instances large,syn-bs1000-ev100:24,...]
                                        [--limit 60] [--configs "regions=1;;workers=2"]
                                        [--out search-regions]

For each instance (``large``: the 1,000-BS, 100-EV instance of
``benchmarks/search_large.py``; ``PRESET:T``: that preset's first seed-0 instance
at T hours), solves it with Saving and with ``Search(**config)`` under
``MaxRuntime(limit)`` for each config (``;``-separated, each a ``,``-separated list
of ``option=value``; empty: the defaults, which split instances of 200 BSs or
more into regions of about 6 EVs). Prints obj and wall seconds per instance and
config, and writes results/OUT.json and .md.
"""

from __future__ import annotations

import argparse
import ast
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import preset_name, result_name, hardware, positive_number, write_results  # noqa: E402
from search_large import large_instance  # noqa: E402

from evrp_eps.evaluation import warm_up  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import MaxRuntime, Saving, Search, solve  # noqa: E402

DEFAULT_INSTANCES = "large,syn-bs1000-ev100:24,syn-bs500-ev50:12,syn-bs200-ev24:12"


def instance(spec: str):
    if spec == "large":
        return large_instance(0)
    preset, horizon = spec.split(":")
    return generate(preset, 1, seed=0, horizon_h=float(horizon))[0]


def options(config: str) -> dict:
    out = {}
    for item in filter(None, (x.strip() for x in config.split(","))):
        key, value = item.split("=")
        out[key] = ast.literal_eval(value)
    return out


def config_list(text: str) -> list[str]:
    """argparse type: ';'-separated Search option lists, each checked by Search itself."""
    configs = text.split(";")
    for config in configs:
        try:
            Search(**options(config))
        except (ValueError, TypeError, SyntaxError) as exc:
            raise argparse.ArgumentTypeError(f"config {config!r}: {exc} (each config is "
                                             "OPTION=VALUE,...)") from None
    return configs


def instance_list(text: str) -> list[str]:
    """argparse type: ','-separated instances, 'large' or PRESET:T, checked before the
    first (minutes of) solving."""
    specs = [x.strip() for x in text.split(",") if x.strip()]
    for spec in specs:
        if spec != "large":
            preset, sep, horizon = spec.partition(":")
            if not sep:
                raise argparse.ArgumentTypeError(f"instance {spec!r} must be 'large' or "
                                                 "PRESET:T, e.g. syn-bs200-ev24:12")
            preset_name(preset)
            positive_number(horizon)
    if not specs:
        raise argparse.ArgumentTypeError("give at least one instance")
    return specs


def label(config: str) -> str:
    return f"search({config})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=instance_list, default=DEFAULT_INSTANCES)
    ap.add_argument("--limit", type=positive_number, default=60.0, help="seconds per solve (default 60)")
    ap.add_argument("--configs", type=config_list, default="regions=1;;workers=2",
                    help="';'-separated Search option lists (default 'regions=1;;workers=2')")
    ap.add_argument("--out", type=result_name, default="search-regions")
    args = ap.parse_args(argv)
    configs = args.configs
    hw = hardware()
    print(hw)
    warm_up([Search(**options(c)) for c in configs])
    rows = []
    for spec in args.instances:
        data = instance(spec)
        saving = solve(data, Saving())
        row = {"instance": spec, "n_bs": data.n_bs, "n_ev": data.n_ev,
               "horizon_h": data.horizon_h, "saving": saving.metrics.obj, "search": {}}
        for config in configs:
            tic = time.perf_counter()
            r = solve(data, Search(**options(config)), stop=MaxRuntime(args.limit), seed=0,
                      progress=False)
            wall = time.perf_counter() - tic
            row["search"][label(config)] = {"obj": r.metrics.obj, "wall_s": wall,
                                            "regions": r.stats.regions,
                                            "summary": r.stats.summary()}
            print(f"{spec} {label(config)}: obj {r.metrics.obj:.3f} in {wall:.1f} s; "
                  f"{r.stats.summary()}", flush=True)
        rows.append(row)
    names = list(rows[0]["search"])
    lines = [f"Hardware: {hw}. First seed-0 instance of each set (`large`: the instance of "
             f"`benchmarks/search_large.py`), {args.limit:g} s per search; obj (lower is "
             "better), in brackets the change from Saving and the regions searched.", "",
             "| instance | BSs x EVs, T | Saving | " + " | ".join(names) + " |",
             "|:--|:--|--:|" + "--:|" * len(names)]
    for row in rows:
        cells = []
        for name in names:
            got = row["search"][name]
            cells.append(f"{got['obj']:.3f} ({(got['obj'] / row['saving'] - 1) * 100:+.1f} %, "
                         f"{got['regions']})")
        lines.append(f"| {row['instance']} | {row['n_bs']} x {row['n_ev']}, "
                     f"{row['horizon_h']:g} h | {row['saving']:.3f} | " + " | ".join(cells) + " |")
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hw, "limit_s": args.limit, "configs": configs,
                             "rows": rows}, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
