"""Instances from a dispatcher's own data: CSV files of sites and fleet, and a road
distance or duration matrix (CSV, or the JSON that OSRM's and Valhalla's table
services return). ``evrp-eps import`` is the command; ``docs/import.md`` lists
the columns.

* ``base_stations.csv``: ``id``, position (``x``, ``y`` km or ``lat``, ``lon``
  degrees), ``capacity_kwh``, ``consumption_kw``, optional ``initial_kwh``
  (default: the fill ceiling);
* ``charge_stations.csv``: ``id``, position, ``rate_kw``, optional ``chargers``
  (default 1);
* ``evs.csv``: ``id``, ``start`` (a CS id), ``capacity_kwh``,
  ``consumption_kwh_per_km``, ``discharge_kw``, optional ``initial_kwh`` (default:
  the charge ceiling).

Every problem is one line naming the file, row, column and value.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from evrp_eps.problem.builder import Builder
from evrp_eps.problem.data import InvalidInstanceError, Params, ProblemData
from evrp_eps.problem.io import short_repr, unknown_field_message

PathLike = str | os.PathLike

MAX_CHARGERS = 10**6
"""Most chargers a CS row may give (far beyond any site; keeps the count an int64)."""

_POSITION = {"planar": ("x", "y"), "latlon": ("lat", "lon")}
_BS = (("capacity_kwh", "consumption_kw"), ("initial_kwh", "name"))
_CS = (("rate_kw",), ("chargers", "name"))
_EV = (("start", "capacity_kwh", "consumption_kwh_per_km", "discharge_kw"),
       ("initial_kwh", "name"))


@dataclass(frozen=True)
class Table:
    """One CSV file: its path and its rows (column -> text)."""

    path: Path
    rows: list[dict[str, str]]
    columns: tuple[str, ...]


def read_table(path: PathLike) -> Table:
    """Read a CSV file with a header row; surrounding spaces are dropped."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            columns = tuple((c or "").strip() for c in (reader.fieldnames or ()))
            rows = []
            for n, row in enumerate(reader):
                if None in row:  # more cells than header columns
                    raise InvalidInstanceError(f"{path}: row {n + 2} has more cells than the "
                                               f"{len(columns)} columns of the header")
                rows.append({(k or "").strip(): (v or "").strip() for k, v in row.items()})
    except UnicodeDecodeError:
        raise InvalidInstanceError(f"{path}: not a UTF-8 text file") from None
    except csv.Error as exc:
        raise InvalidInstanceError(f"{path}: not a CSV file ({exc})") from None
    if not columns or not any(columns):
        raise InvalidInstanceError(f"{path}: no header row")
    return Table(path, rows, columns)


def _coordinates(tables: list[Table]) -> Literal["planar", "latlon"]:
    kinds = set()
    for t in tables:
        for kind, keys in _POSITION.items():
            if set(keys) <= set(t.columns):
                kinds.add(kind)
    if len(kinds) != 1:
        raise InvalidInstanceError(
            f"{tables[0].path}: the site files need position columns x, y (km) or lat, lon "
            f"(degrees), the same in both files (found: {sorted(kinds) or 'none'})")
    return kinds.pop()


def _check_columns(t: Table, required: tuple[str, ...], optional: tuple[str, ...]) -> None:
    allowed = ("id", *required, *optional)
    for c in t.columns:
        if c not in allowed:
            raise InvalidInstanceError(unknown_field_message(str(t.path), c, allowed))
    for c in ("id", *required):
        if c not in t.columns:
            raise InvalidInstanceError(f"{t.path}: column {c!r} is missing")


_REQUIRED = object()


def _number(t: Table, n: int, column: str, default=_REQUIRED):
    """The number in row ``n`` (0-based, after the header), column ``column``;
    ``default`` where the cell is empty or the column absent (required if not given)."""
    text = t.rows[n].get(column, "")
    if text == "":
        if default is _REQUIRED:
            raise InvalidInstanceError(f"{t.path}: row {n + 2}, column {column!r} is empty")
        return default
    try:
        value = float(text)
    except ValueError:
        raise InvalidInstanceError(f"{t.path}: row {n + 2}, column {column!r} = "
                                   f"{short_repr(text)} is not a number") from None
    if not math.isfinite(value):
        raise InvalidInstanceError(f"{t.path}: row {n + 2}, column {column!r} = "
                                   f"{short_repr(text)} must be finite")
    return value


def _ids(t: Table) -> list[str]:
    seen: dict[str, int] = {}
    for n, row in enumerate(t.rows):
        ident = row.get("id", "")
        if not ident:
            raise InvalidInstanceError(f"{t.path}: row {n + 2}, column 'id' is empty")
        if ident in seen:
            raise InvalidInstanceError(f"{t.path}: row {n + 2}: id {ident!r} repeats row "
                                       f"{seen[ident] + 2}")
        seen[ident] = n
    return list(seen)


def import_csv(base_stations: PathLike, charge_stations: PathLike, evs: PathLike,
               distances: PathLike | None = None, params: Params = Params(),
               name: str = "") -> ProblemData:
    """An instance from the three CSV files and, optionally, a road matrix
    (:func:`read_matrix`). Without a matrix, distances are straight lines (planar)
    or great circles (lat/lon)."""
    bs_t, cs_t, ev_t = (read_table(p) for p in (base_stations, charge_stations, evs))
    coords = _coordinates([bs_t, cs_t])
    pos = _POSITION[coords]
    _check_columns(bs_t, (*pos, *_BS[0]), _BS[1])
    _check_columns(cs_t, (*pos, *_CS[0]), _CS[1])
    _check_columns(ev_t, _EV[0], _EV[1])
    b = Builder(params, coordinates=coords, name=name)
    cs_ids = _ids(cs_t)
    for n, ident in enumerate(cs_ids):
        chargers = _number(cs_t, n, "chargers", 1.0)
        if chargers != int(chargers) or not 1 <= chargers <= MAX_CHARGERS:
            raise InvalidInstanceError(f"{cs_t.path}: row {n + 2}, column 'chargers' = "
                                       f"{cs_t.rows[n]['chargers']!r} must be a whole number in "
                                       f"[1, {MAX_CHARGERS}]")
        b.add_charge_station(_number(cs_t, n, pos[0]), _number(cs_t, n, pos[1]),
                             rate_kw=_number(cs_t, n, "rate_kw"), chargers=int(chargers),
                             id=ident, name=cs_t.rows[n].get("name", ""))
    for n, ident in enumerate(_ids(bs_t)):
        b.add_base_station(_number(bs_t, n, pos[0]), _number(bs_t, n, pos[1]),
                           capacity_kwh=_number(bs_t, n, "capacity_kwh"),
                           consumption_kw=_number(bs_t, n, "consumption_kw"),
                           initial_kwh=_number(bs_t, n, "initial_kwh", None), id=ident,
                           name=bs_t.rows[n].get("name", ""))
    for n, ident in enumerate(_ids(ev_t)):
        start = ev_t.rows[n].get("start", "")
        if start not in cs_ids:
            raise InvalidInstanceError(f"{ev_t.path}: row {n + 2}, column 'start' = "
                                       f"{short_repr(start)} is not an id of {cs_t.path.name}")
        b.add_ev(cs_ids.index(start), capacity_kwh=_number(ev_t, n, "capacity_kwh"),
                 consumption_kwh_per_km=_number(ev_t, n, "consumption_kwh_per_km"),
                 discharge_kw=_number(ev_t, n, "discharge_kw"),
                 initial_kwh=_number(ev_t, n, "initial_kwh", None), id=ident,
                 name=ev_t.rows[n].get("name", ""))
    data = b.build()
    if distances is not None:
        km = read_matrix(distances, [*data.bs_ids, *data.cs_ids], params.speed_kmh)
        data = data.replace(distance_km=km)
    return data


def read_matrix(path: PathLike, ids: list[str], speed_kmh: float) -> np.ndarray:
    """A road matrix (km) over the nodes ``ids`` (BSs then CSs) from ``path``:

    * a CSV with a header row of ids and a first column of ids (any order; every id
      of the instance present), cells in km; a header cell ``h`` or ``hours`` in the
      corner reads the cells as driving hours instead (km = hours x speed);
    * OSRM table-service JSON (``{"distances": [[m]]}`` in metres, or only
      ``"durations"`` in seconds), rows and columns in the order of ``ids``;
    * Valhalla matrix JSON (``{"sources_to_targets": [[{"distance": km, "time": s}]]}``),
      in the order of ``ids``.

    Durations become km at ``speed_kmh``, so that the simulator's travel times are
    the routing engine's.
    """
    path = Path(path)
    n = len(ids)
    if path.suffix.lower() == ".json":
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise InvalidInstanceError(f"{path}: not a JSON file ({exc})") from None
        if isinstance(raw, dict) and "distances" in raw and raw["distances"] is not None:
            km = _square(path, raw["distances"], n, "distances") / 1000.0
        elif isinstance(raw, dict) and raw.get("durations") is not None:
            km = _square(path, raw["durations"], n, "durations") / 3600.0 * speed_kmh
        elif isinstance(raw, dict) and "sources_to_targets" in raw:
            rows = raw["sources_to_targets"]
            try:
                cells = [[c.get("distance") for c in row] for row in rows]
            except (TypeError, AttributeError):
                raise InvalidInstanceError(f"{path}: sources_to_targets must be rows of "
                                           "objects with a 'distance'") from None
            km = _square(path, cells, n, "sources_to_targets")
        else:
            raise InvalidInstanceError(f"{path}: expected OSRM ('distances' or 'durations') "
                                       "or Valhalla ('sources_to_targets') table JSON")
    else:
        t = read_table(path)
        corner = t.columns[0].lower()
        factor = speed_kmh if corner in ("h", "hours") else 1.0
        header = list(t.columns[1:])
        index = {ident: a for a, ident in enumerate(ids)}
        for ident in (*header, *(r[t.columns[0]] for r in t.rows)):
            if ident not in index:
                raise InvalidInstanceError(f"{path}: id {ident!r} is not a BS or CS of the "
                                           "instance")
        missing = [i for i in ids if i not in header or
                   i not in {r[t.columns[0]] for r in t.rows}]
        if missing:
            raise InvalidInstanceError(f"{path}: no row and column for {missing[0]!r}")
        km = np.zeros((n, n))
        for r, row in enumerate(t.rows):
            a = index[row[t.columns[0]]]
            for c in header:
                km[a, index[c]] = _number(t, r, c) * factor
    if not np.all(np.isfinite(km)) or np.any(km < 0):
        a, c = np.argwhere(~(np.isfinite(km) & (km >= 0)))[0]
        raise InvalidInstanceError(f"{path}: the entry from {ids[a]!r} to {ids[c]!r} is "
                                   f"{float(km[a, c])!r}; it must be a finite number >= 0")
    np.fill_diagonal(km, 0.0)
    return km


def _square(path: Path, rows, n: int, key: str) -> np.ndarray:
    if not isinstance(rows, list) or len(rows) != n or any(
            not isinstance(r, list) or len(r) != n for r in rows):
        raise InvalidInstanceError(f"{path}: {key} must be a {n} x {n} matrix (the instance's "
                                   "BSs then CSs, in file order)")
    try:
        return np.array([[math.nan if v is None else float(v) for v in r] for r in rows])
    except (TypeError, ValueError):
        raise InvalidInstanceError(f"{path}: {key} holds a value that is not a number") from None


__all__ = ["Table", "import_csv", "read_matrix", "read_table"]
