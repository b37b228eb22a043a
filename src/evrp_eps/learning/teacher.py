"""Teacher plans: a solver's plans on generated training instances, for imitation.

Expert iteration teaches the node selector the choices of a stronger solver
(the search). :func:`make_teacher_plans` solves instances ``0 .. n-1`` of a
preset and seed and writes their plans in chunk files, one ``.npz`` per
``chunk`` instances, each written atomically once its instances are solved:
an interrupted run loses at most the chunk it was on, and running it again
skips the chunks already on disk. :func:`load_teacher_plans` reads a folder
of chunks back as (instance, plan) pairs; the instances are generated again
from (preset, seed, index, horizon), so a chunk stores only the plans.

This module imports no torch: the teacher solver runs in plain compiled code.
The solver is run without a time limit (its own iteration counts stop it), so
the same solver, seed and instances give the same plans on any machine.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.generators import generate_instance, parse_preset
from evrp_eps.solvers.base import Solver, parse_solver, solve

CHUNK_PATTERN = "teacher-{preset}-T{horizon:g}-seed{seed}-{first:06d}.npz"


@dataclass(frozen=True)
class TeacherChunk:
    """Plans of instances ``first .. first+len(objs)-1`` of (preset, seed, horizon)."""

    preset: str
    seed: int
    horizon_h: float
    first: int
    solver: str
    """The teacher solver with all its parameters (its ``repr``)."""
    plans: list[list[list[int]]]
    """plans[i][k]: EV k's node sequence on instance first + i."""
    objs: np.ndarray
    """obj of each plan, as the solver reported it."""
    cpu_s: float
    """CPU seconds (process time) the chunk took to solve."""
    solver_seed: int = 0
    """The seed the solver was given (chunks written before it was recorded were
    all made with seed 0)."""

    def instances(self) -> list[ProblemData]:
        return [generate_instance(self.preset, self.seed, self.first + i, horizon_h=self.horizon_h)
                for i in range(len(self.plans))]


def _write_chunk(chunk: TeacherChunk, path: Path) -> None:
    lengths = [len(seq) for plan in chunk.plans for seq in plan]
    nodes = [n for plan in chunk.plans for seq in plan for n in seq]
    meta = {"preset": chunk.preset, "seed": chunk.seed, "horizon_h": chunk.horizon_h,
            "first": chunk.first, "solver": chunk.solver, "cpu_s": chunk.cpu_s,
            "solver_seed": chunk.solver_seed,
            "n_ev": len(chunk.plans[0]) if chunk.plans else 0}
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta)), lengths=np.array(lengths, dtype=np.int64),
                 nodes=np.array(nodes, dtype=np.int64), objs=np.asarray(chunk.objs, np.float64))
    os.replace(tmp, path)


def read_chunk(path: str | Path) -> TeacherChunk:
    """One chunk file written by :func:`make_teacher_plans`."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            lengths, nodes, objs = z["lengths"], z["nodes"], z["objs"]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{str(path)!r} is not a teacher chunk file: {err}") from None
    n_ev = int(meta["n_ev"])
    if n_ev * len(objs) != len(lengths) or lengths.sum() != len(nodes):
        raise ValueError(f"{str(path)!r}: teacher chunk is damaged (sizes do not match)")
    ends = np.cumsum(lengths)
    seqs = [nodes[e - n:e].tolist() for e, n in zip(ends, lengths)]
    plans = [seqs[i * n_ev:(i + 1) * n_ev] for i in range(len(objs))]
    return TeacherChunk(meta["preset"], int(meta["seed"]), float(meta["horizon_h"]),
                        int(meta["first"]), meta["solver"], plans, objs, float(meta["cpu_s"]),
                        int(meta.get("solver_seed", 0)))


def make_teacher_plans(out_dir: str | Path, preset: str, n: int, seed: int, horizon_h: float,
                       solver: Solver | str, chunk: int = 25, solver_seed: int = 0,
                       progress: bool = True, start: int = 0) -> list[Path]:
    """Solve instances ``start .. n-1`` of ``preset`` (``seed``, horizon ``horizon_h`` h)
    with ``solver`` and write their plans in chunk files under ``out_dir``;
    chunks already there are kept if the same solver with the same
    ``solver_seed`` made them (a chunk of another solver or seed is an error:
    its plans would pass for this run's). ``start``
    (a multiple of ``chunk``) lets several processes share one job. Returns the
    chunk paths."""
    parse_preset(preset)
    if n < 1 or chunk < 1:
        raise ValueError(f"teacher plans: n = {n} and chunk = {chunk} must be >= 1")
    if start < 0 or start % chunk:
        raise ValueError(f"teacher plans: start = {start} must be a multiple of chunk = {chunk}")
    solver = parse_solver(solver)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    bar = tqdm(total=n - start, desc=f"teacher {preset} T={horizon_h:g}", disable=not progress)
    for first in range(start, n, chunk):
        path = out / CHUNK_PATTERN.format(preset=preset, horizon=horizon_h, seed=seed,
                                          first=first)
        paths.append(path)
        size = min(chunk, n - first)
        if path.exists():
            kept = read_chunk(path)
            if kept.solver != repr(solver):
                raise ValueError(f"{str(path)!r} holds plans of {kept.solver}, not of "
                                 f"{solver!r}; use another folder")
            if kept.solver_seed != solver_seed:
                raise ValueError(f"{str(path)!r} holds plans made with solver seed "
                                 f"{kept.solver_seed}, not {solver_seed}; use another folder")
            if len(kept.plans) != size:  # e.g. the last chunk of a smaller n
                raise ValueError(f"{str(path)!r} holds {len(kept.plans)} plans, not the "
                                 f"{size} of instances {first}..{first + size - 1}; delete it "
                                 "to solve them again")
            bar.update(size)
            continue
        tic = time.process_time()
        plans, objs = [], []
        for i in range(first, first + size):
            data = generate_instance(preset, seed, i, horizon_h=horizon_h)
            result = solve(data, solver, seed=solver_seed)
            plans.append([list(seq) for seq in result.plan])
            objs.append(result.metrics.obj)
            bar.update(1)
            bar.set_postfix(obj=f"{np.mean(objs):.3f}")
        _write_chunk(TeacherChunk(preset, seed, horizon_h, first, repr(solver), plans,
                                  np.array(objs), time.process_time() - tic, solver_seed),
                     path)
    bar.close()
    return paths


def load_teacher_plans(folder: str | Path) -> list[TeacherChunk]:
    """Every chunk file in ``folder`` (sorted by name)."""
    paths = sorted(Path(folder).glob("teacher-*.npz"))
    if not paths:
        raise ValueError(f"no teacher chunk files (teacher-*.npz) in {str(folder)!r}")
    return [read_chunk(p) for p in paths]


__all__ = ["TeacherChunk", "load_teacher_plans", "make_teacher_plans", "read_chunk"]
