"""Where evaluation data come from and where generated data go.

A *dataset spec* is one string, as the command line takes it:

* ``example``: the bundled example instance (:func:`evrp_eps.data.example_path`);
* a ``.json`` instance file, a directory of ``.json`` files (sorted by name) or
  a ``.npz`` batch (:func:`evrp_eps.problem.io.save_batch`);
* ``PRESET:N[:SEED]``: ``N`` instances of a generator preset drawn on the fly
  with generation seed ``SEED`` (default 0), e.g. ``syn-ev12:100:0``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

from tqdm.auto import tqdm

from evrp_eps.data import example_path
from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.generators import MAX_SEED, generate_instance, parse_preset
from evrp_eps.problem.io import load_batch, load_json, save_batch, save_json

PathLike = str | os.PathLike
EXAMPLE = "example"
"""Dataset / instance spec meaning the bundled example instance."""
PROGRESS_MIN = 100
"""Progress bars are shown (when asked for) from this many instances on."""


def parse_generated(spec: str) -> tuple[str, int, int] | None:
    """``'syn-ev12:100:0'`` -> ``('syn-ev12', 100, 0)``; None if ``spec`` has no ``:``.

    Raises ValueError naming the part that is wrong (preset, N or SEED).
    """
    text = str(spec).strip()
    if ":" not in text:
        return None
    parts = text.split(":")
    if len(parts) > 3:
        raise ValueError(f"dataset {spec!r}: expected PRESET:N[:SEED]")
    preset = parse_preset(parts[0]).name  # ValueError for an unknown preset
    if not re.fullmatch(r"\d+", parts[1]) or int(parts[1]) < 1:
        raise ValueError(f"dataset {spec!r}: N = {parts[1]!r} must be an integer >= 1")
    seed = 0
    if len(parts) == 3:
        if not re.fullmatch(r"\d+", parts[2]):
            raise ValueError(f"dataset {spec!r}: SEED = {parts[2]!r} must be an integer >= 0")
        seed = int(parts[2])
        if seed > MAX_SEED:  # (what 'generate --seed' takes, and files store)
            raise ValueError(f"dataset {spec!r}: SEED = {seed} must lie in [0, "
                             f"{MAX_SEED}]")
    return preset, int(parts[1]), seed


def generate_dataset(preset: str, n: int, seed: int = 0, horizon_h: float | None = None,
                     chargers: int | None = None, progress: bool = False,
                     first: int = 0) -> list[ProblemData]:
    """``n`` instances of ``preset`` (as :func:`evrp_eps.problem.generators.generate`),
    with a progress bar when ``progress`` and ``n >= PROGRESS_MIN``."""
    if n < 1:
        raise ValueError(f"n = {n} must be >= 1")
    parse_preset(preset)
    overrides = {} if chargers is None else {"chargers": chargers}
    indices = range(first, first + n)
    bar = tqdm(indices, desc=f"generate {preset}", unit="inst",
               disable=not progress or n < PROGRESS_MIN)
    return [generate_instance(preset, seed, i, horizon_h, **overrides) for i in bar]


def load_instance(spec: PathLike) -> ProblemData:
    """One instance: ``example`` or a ``.json`` file."""
    if str(spec) == EXAMPLE:
        return load_json(example_path())
    path = Path(spec)
    if path.suffix.lower() == ".npz" or path.is_dir():
        kind = "a folder" if path.is_dir() else "a .npz batch"
        raise ValueError(f"{path}: expected one instance (a .json file or {EXAMPLE!r}); "
                         f"this is {kind} of instances, which 'evrp-eps evaluate' runs")
    return load_json(path)  # FileNotFoundError if missing


def load_dataset(spec: PathLike, progress: bool = False) -> list[ProblemData]:
    """The instances of a dataset spec (see the module docstring), in order.

    Raises FileNotFoundError for a missing file or directory (or a directory
    without ``.json`` files), ValueError for a bad ``PRESET:N[:SEED]`` and
    :class:`~evrp_eps.problem.data.InvalidInstanceError` for a bad file.
    """
    text = str(spec)
    if text == EXAMPLE:
        return [load_json(example_path())]
    path = Path(spec)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() == ".json" and p.is_file())
        if not files:
            raise FileNotFoundError(f"no .json instance in directory {path}")
        bar = tqdm(files, desc="load", unit="inst",
                   disable=not progress or len(files) < PROGRESS_MIN)
        return [load_json(p) for p in bar]
    if path.exists():
        if path.suffix.lower() == ".npz":
            return load_batch(path)
        return [load_json(path)]
    if path.suffix.lower() in (".json", ".npz"):
        raise FileNotFoundError(f"no such file: {path}")
    generated = parse_generated(text)
    if generated is not None:
        preset, n, seed = generated
        return generate_dataset(preset, n, seed, progress=progress)
    hint = ""
    try:
        hint = f"; to generate instances write {parse_preset(text).name}:N[:SEED]"
    except ValueError:
        pass
    raise FileNotFoundError(f"no such file or directory: {text}{hint}")


def apply_overrides(instances: Sequence[ProblemData], horizon_h: float | None = None,
                    chargers: int | None = None) -> list[ProblemData]:
    """Copies with the horizon T (h) and/or every CS's charger count replaced
    (validated: a bad value raises InvalidInstanceError naming the field)."""
    out = []
    for data in instances:
        if horizon_h is not None:
            data = data.with_horizon(horizon_h)
        if chargers is not None:
            data = data.with_chargers(chargers)
        out.append(data)
    return out


def output_kind(out: PathLike, n: int, stem: str | None = None) -> str:
    """What :func:`write_dataset` will write for ``n`` instances to ``out``:
    ``'json'``, ``'npz'`` or ``'dir'``; ValueError if it cannot (call it
    before generating, to fail early). With ``stem``, also if a folder ``out``
    holds .json files that writing would not replace: a folder is read back as a
    dataset of all its .json files, so they would join the new instances."""
    folder = str(out).endswith(("/", os.sep))  # ('-o runs.json/' means a folder)
    out = Path(out)
    suffix = "" if folder else out.suffix.lower()
    if folder and out.exists() and not out.is_dir():
        raise ValueError(f"output {str(out)!r} is a file, and the '/' after it names a "
                         "folder; give another name")
    if suffix == ".json":
        if n != 1:
            raise ValueError(f"output {str(out)!r} is one .json file but there are "
                             f"{n} instances; give a directory or a .npz file")
        return "json"
    if suffix == ".npz":
        return "npz"
    if out.exists() and not out.is_dir():
        raise ValueError(f"output {str(out)!r} is a file; give a directory, a .json or a .npz")
    if stem is not None and out.is_dir():
        written = {f"{stem}-{i:04d}.json" for i in range(n)}
        others = sorted(p.name for p in out.iterdir()
                        if p.suffix.lower() == ".json" and p.name not in written)
        if others:
            raise ValueError(
                f"output folder {str(out)!r} holds {len(others)} other .json file"
                f"{'s' if len(others) != 1 else ''} ({others[0]}{', ...' if len(others) > 1 else ''})"
                " that would be read with the new instances as one dataset; give a new or "
                "empty folder, or remove them")
    return "dir"


def write_dataset(instances: Sequence[ProblemData], out: PathLike, stem: str) -> list[Path]:
    """Write instances and return the files written.

    ``out`` ending in ``.json``: exactly one instance to that file; ending in
    ``.npz``: a compact batch (:func:`save_batch`); anything else: a directory
    (created if needed) holding ``<stem>-0000.json``, ``<stem>-0001.json``, ...
    """
    instances = list(instances)
    if not instances:
        raise ValueError("no instance to write")
    kind = output_kind(out, len(instances), stem)
    out = Path(out)
    if kind == "json":
        return [save_json(instances[0], out)]
    if kind == "npz":
        return [save_batch(instances, out)]
    out.mkdir(parents=True, exist_ok=True)
    return [save_json(d, out / f"{stem}-{i:04d}.json") for i, d in enumerate(instances)]


__all__ = [
    "EXAMPLE", "PROGRESS_MIN", "apply_overrides", "generate_dataset", "load_dataset",
    "load_instance", "output_kind", "parse_generated", "write_dataset",
]
