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

Every problem is one line naming the file, row, column and value. Rows are
numbered as a spreadsheet shows them: the line number in the file, the header
being row 1.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from evrp_eps.problem.builder import Builder
from evrp_eps.problem.data import (
    MAX_CS_CHARGERS,
    InvalidInstanceError,
    Params,
    ProblemData,
)
from evrp_eps.problem.distances import distance_matrix_km, haversine_pairs_km
from evrp_eps.problem.io import (DuplicateKeyError, closest_id, json_text, short_repr,
                                 unique_keys, unknown_field_message)

PathLike = str | os.PathLike

MAX_CHARGERS = MAX_CS_CHARGERS
"""Most chargers a CS row may give: what an instance holds, whatever its source."""

KM_PER_MILE = 1.609344
"""The international mile, exactly."""

_POSITION = {"planar": ("x", "y"), "latlon": ("lat", "lon")}
_BS = (("capacity_kwh", "consumption_kw"), ("initial_kwh", "name"))
_CS = (("rate_kw",), ("chargers", "name"))
_EV = (("start", "capacity_kwh", "consumption_kwh_per_km", "discharge_kw"),
       ("initial_kwh", "name"))

_DECIMAL = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
"""A number as a CSV cell may write it: digits, an optional decimal point and exponent."""
_DECIMAL_ROW = re.compile(rf"(?:{_DECIMAL.pattern})(?:,(?:{_DECIMAL.pattern}))*", re.ASCII)
"""A row of such numbers, joined by commas."""

# The top-left cell of a CSV road matrix: its unit (km per unit; None: hours x speed).
_CSV_UNITS: dict[str, tuple[str, float]] = {
    **dict.fromkeys(("", "km", "kilometres", "kilometers"), ("km", 1.0)),
    **dict.fromkeys(("metres", "meters", "metre", "meter"), ("metres", 1e-3)),
    **dict.fromkeys(("mi", "mile", "miles"), ("mi", KM_PER_MILE)),
    **dict.fromkeys(("h", "hour", "hours"), ("h", 1.0)),
    **dict.fromkeys(("min", "minute", "minutes"), ("min", 1.0 / 60.0)),
}
_CSV_UNITS_ACCEPTED = ("empty or km, kilometres, kilometers (km); metres, meters; "
                       "mi, mile, miles; h, hour, hours; min, minute, minutes")
_VALHALLA_UNITS = {"kilometers": 1.0, "km": 1.0, "miles": KM_PER_MILE, "mi": KM_PER_MILE}


@dataclass(frozen=True)
class Table:
    """One CSV file: its path, its rows (column -> text) and, for each row, the row
    number a spreadsheet shows (the line in the file; the header is row 1)."""

    path: Path
    rows: list[dict[str, str]]
    columns: tuple[str, ...]
    lines: tuple[int, ...] = ()

    def line(self, n: int) -> int:
        """The row number (as a spreadsheet shows it) of ``rows[n]``."""
        return self.lines[n] if n < len(self.lines) else n + 2


def read_table(path: PathLike) -> Table:
    """Read a comma-separated file with a header row; surrounding spaces are dropped,
    blank lines skipped. Every row must have as many cells as the header (an empty
    cell is a value: the column's default where it has one)."""
    path = Path(path)
    columns: tuple[str, ...] = ()
    rows: list[dict[str, str]] = []
    lines: list[int] = []
    text = _utf8_text(path)
    raw_lines = _LINE_BREAK.split(text)  # (as the reader counts lines)
    if re.fullmatch(r"\s*sep=.?\s*", raw_lines[0], flags=re.IGNORECASE):
        raise InvalidInstanceError(
            f"{path}: line 1 {short_repr(raw_lines[0].strip())} is a spreadsheet's "
            "separator line, not the header row: remove it (files are comma-separated)")
    # strict: a quote never closed, or text after a closing quote, is an error, not
    # a cell that silently takes in the rest of the file or drops the quotes; spaces
    # around a quoted cell are dropped first, as around any cell
    reader = csv.reader(io.StringIO(_SPACES_AFTER_QUOTE.sub('"', text), newline=""),
                        strict=True, skipinitialspace=True)
    while True:
        start = reader.line_num + 1  # the line this record starts on
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            if "unexpected end of data" in str(exc):
                raise InvalidInstanceError(
                    f"{path}: a quote (\") in row {start} opens a cell that is never "
                    "closed (it runs on to the end of the file): close the quote, or "
                    "remove it") from None
            if "expected after" in str(exc):
                raise InvalidInstanceError(
                    f"{path}: row {start}: a quoted cell goes on after its closing "
                    f"quote (as in '\"North\" Hill'); quote the whole cell and double the "
                    f"quotes inside it ('\"\"\"North\"\" Hill\"'), or remove them") from None
            raise InvalidInstanceError(f"{path}: not a CSV file ({exc})") from None
        cells = [c.strip() for c in cells]
        if not any(cells):  # a blank line, or one of empty cells only
            continue
        broken = None if reader.line_num == start else next(  # (a record of several lines)
            (n for n, c in enumerate(cells) if "\n" in c or "\r" in c), None)
        if broken is not None:  # (a spreadsheet cell with a line break in it)
            column = (f"column {columns[broken]!r}" if broken < len(columns)
                      else f"cell {broken + 1}")
            raise InvalidInstanceError(
                f"{path}: row {start}, {column} holds a line break (the row runs on to line "
                f"{reader.line_num}); keep each cell on one line")
        if raw_lines[start - 1].lstrip().startswith("#"):  # (a quoted "#12" is an id)
            # (a site "commented out" would otherwise be read as one)
            what = "the header row comes first" if not columns else \
                "a row is left out by deleting it; an id that starts with '#' is quoted"
            raise InvalidInstanceError(
                f"{path}: line {start} {short_repr(','.join(cells))} begins with '#': comment "
                f"lines are not read; remove it ({what})")
        if not columns:
            columns = _header(path, cells)
            continue
        if len(cells) > len(columns) and not any(cells[len(columns):]):
            cells = cells[:len(columns)]  # (empty cells past the last column)
        if len(cells) > len(columns):
            raise InvalidInstanceError(
                f"{path}: row {start} has more cells than the {len(columns)} columns "
                f"of the header ({_cells(len(cells))}; a number written with a comma, "
                "as in 1,060 or 35,1, splits its cell: write 1060 or 35.1)")
        if len(cells) < len(columns):
            raise InvalidInstanceError(
                f"{path}: row {start} has fewer cells than the {len(columns)} columns "
                f"of the header ({_cells(len(cells))}; no cell for column "
                f"{columns[len(cells)]!r}; leave a cell empty, as in 'a,,b', to "
                f"take an optional column's default)")
        rows.append(dict(zip(columns, cells)))
        lines.append(start)
    if not columns:
        raise InvalidInstanceError(f"{path}: no header row")
    return Table(path, rows, columns, tuple(lines))


_RESAVE = ("save it again as UTF-8 text (in Excel: Save As, 'CSV UTF-8 (Comma "
           "delimited)')")


_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_SPACES_AFTER_QUOTE = re.compile(r'(?<!")"[ \t]+(?=,|\r|\n|$)')
"""A closing quote, then spaces before the cell's end (not a doubled quote)."""


def _utf8_text(path: Path) -> str:
    """The file's text (UTF-8, with or without a byte-order mark); other encodings are
    refused with the line of the first byte that is not UTF-8."""
    raw = path.read_bytes()
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InvalidInstanceError(f"{path}: UTF-16 text ('Unicode text'), not UTF-8; "
                                   f"{_RESAVE}")
    raw = raw.removeprefix(b"\xef\xbb\xbf")  # (the byte-order mark: offsets count after it)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InvalidInstanceError(
            f"{path}: not a UTF-8 text file (line {line} holds byte 0x{raw[exc.start]:02x}, "
            f"as Shift-JIS or Windows-1252 text would); {_RESAVE}") from None


def _cells(n: int) -> str:
    return f"{n} cell" + "s" * (n != 1)


def _header(path: Path, cells: list[str]) -> tuple[str, ...]:
    for sep, name in ((";", "';'"), ("\t", "tabs")):
        if any(sep in c for c in cells):
            # (a spreadsheet set to a decimal comma writes ';' between fields)
            also = " and numbers with a decimal point (2.5, not 2,5)" if sep == ";" else ""
            raise InvalidInstanceError(
                f"{path}: the header {short_repr(','.join(cells))} seems to separate fields "
                f"with {name}; fields must be separated by commas (,){also}")
    while cells and not cells[-1]:  # a trailing comma, as spreadsheets may write
        cells = cells[:-1]
    seen: dict[str, int] = {}
    for a, c in enumerate(cells):
        if not c and a:  # (a matrix's corner cell may be empty)
            raise InvalidInstanceError(f"{path}: column {a + 1} of the header has no name")
        if c in seen:
            raise InvalidInstanceError(f"{path}: the header names {c!r} twice (columns "
                                       f"{seen[c] + 1} and {a + 1})")
        seen[c] = a
    return tuple(cells)


def _coordinates(tables: list[Table]) -> Literal["planar", "latlon"]:
    need = ("the site files need position columns x, y (km) or lat, lon (degrees), the "
            "same in both files")
    found = []  # per file, the kinds of position columns it has
    for t in tables:
        kinds = {kind for kind, keys in _POSITION.items() if set(keys) <= set(t.columns)}
        if len(kinds) != 1:
            has = "both x, y and lat, lon" if kinds else "neither x, y nor lat, lon"
            raise InvalidInstanceError(f"{t.path}: it has {has}; {need}")
        found.append(kinds.pop())
    if len(set(found)) != 1:
        names = {"planar": "x, y", "latlon": "lat, lon"}
        has = "; ".join(f"{t.path.name} has {names[k]}" for t, k in zip(tables, found))
        raise InvalidInstanceError(f"{tables[1].path}: {has}; {need}")
    return found[0]


def _lower_case_columns(t: Table) -> Table:
    """``t`` with its column names in lower case: a site or EV file's columns are read
    ignoring case (``ID``, ``Lat``: a spreadsheet's capitals change no meaning)."""
    columns = tuple(c.lower() for c in t.columns)
    if columns == t.columns:
        return t
    first: dict[str, int] = {}
    for a, c in enumerate(columns):
        if c in first:
            raise InvalidInstanceError(
                f"{t.path}: the header names {c!r} twice, ignoring case (columns "
                f"{first[c] + 1} and {a + 1}: {t.columns[first[c]]!r} and {t.columns[a]!r})")
        first[c] = a
    rename = dict(zip(t.columns, columns))
    rows = [{rename[k]: v for k, v in row.items()} for row in t.rows]
    return Table(t.path, rows, columns, t.lines)


def _check_columns(t: Table, required: tuple[str, ...], optional: tuple[str, ...]) -> None:
    allowed = ("id", *required, *optional)
    for c in t.columns:
        if c not in allowed:
            raise InvalidInstanceError(unknown_field_message(str(t.path), c, allowed))
    for c in ("id", *required):
        if c not in t.columns:
            raise InvalidInstanceError(f"{t.path}: column {c!r} is missing")


_REQUIRED = object()


def _cell(t: Table, n: int, column: str) -> str:
    return f"{t.path}: row {t.line(n)}, column {column!r} = {short_repr(t.rows[n][column])}"


def _number(t: Table, n: int, column: str, default=_REQUIRED):
    """The number in row ``n`` (0-based, after the header), column ``column``;
    ``default`` where the cell is empty or the column absent (required if not given)."""
    text = t.rows[n].get(column, "")
    if text == "":
        if default is _REQUIRED:
            raise InvalidInstanceError(f"{t.path}: row {t.line(n)}, column {column!r} is empty")
        return default
    if _DECIMAL.fullmatch(text):
        value = float(text)
    elif "_" in text:
        raise InvalidInstanceError(f"{_cell(t, n, column)} is not a number (write digits "
                                   "without '_' separators)")
    else:
        try:
            value = float(text)  # only 'nan', 'inf', ... get past here
        except ValueError:
            value = None
        if value is None or math.isfinite(value):
            raise InvalidInstanceError(f"{_cell(t, n, column)} is not a number")
    if not math.isfinite(value):
        raise InvalidInstanceError(f"{_cell(t, n, column)} must be finite")
    return value


def _require(t: Table, n: int, column: str, ok: bool, what: str) -> None:
    if not ok:
        raise InvalidInstanceError(f"{_cell(t, n, column)} {what}")


def _ids(t: Table) -> list[str]:
    seen: dict[str, int] = {}
    for n, row in enumerate(t.rows):
        ident = row.get("id", "")
        if not ident:
            raise InvalidInstanceError(f"{t.path}: row {t.line(n)}, column 'id' is empty")
        if ident in seen:
            raise InvalidInstanceError(f"{t.path}: row {t.line(n)}: id {ident!r} repeats row "
                                       f"{t.line(seen[ident])}")
        seen[ident] = n
    return list(seen)


def import_csv(base_stations: PathLike, charge_stations: PathLike, evs: PathLike,
               distances: PathLike | None = None, params: Params = Params(),
               name: str = "") -> ProblemData:
    """An instance from the three CSV files and, optionally, a road matrix
    (:func:`read_matrix`). Without a matrix, distances are straight lines (planar)
    or great circles (lat/lon).

    Every problem names the file, the row (as a spreadsheet numbers it), the column
    and the value: the instance's own checks are reported in those terms."""
    if not isinstance(params, Params):
        raise TypeError(f"import_csv: params = {params!r} must be a Params (e.g. Params(), "
                        "or Params(horizon_h=24))")
    bs_t, cs_t, ev_t = (_lower_case_columns(read_table(p))
                        for p in (base_stations, charge_stations, evs))
    coords = _coordinates([bs_t, cs_t])
    pos = _POSITION[coords]
    _check_columns(bs_t, (*pos, *_BS[0]), _BS[1])
    _check_columns(cs_t, (*pos, *_CS[0]), _CS[1])
    _check_columns(ev_t, _EV[0], _EV[1])
    for t, what in ((cs_t, "charge station"), (ev_t, "EV")):
        if not t.rows:  # (the model's "instance: no EV" named no file)
            raise InvalidInstanceError(f"{t.path}: no {what}: the file has no rows under its "
                                       "header (an instance needs at least one)")
    b = Builder(params, coordinates=coords, name=name)
    sites_pos: list[tuple[float, float]] = []  # (CSs, then BSs: in the order read)
    cs_ids = _ids(cs_t)
    for n, ident in enumerate(cs_ids):
        chargers = _number(cs_t, n, "chargers", 1.0)
        _require(cs_t, n, "chargers", chargers == int(chargers) and 1 <= chargers <= MAX_CHARGERS,
                 f"must be a whole number in [1, {MAX_CHARGERS}]")
        sites_pos.append((_number(cs_t, n, pos[0]), _number(cs_t, n, pos[1])))
        b.add_charge_station(*sites_pos[-1],
                             rate_kw=_number(cs_t, n, "rate_kw"), chargers=int(chargers),
                             id=ident, name=cs_t.rows[n].get("name", ""))
    bs_ids = _ids(bs_t)
    for n, ident in enumerate(bs_ids):  # routes, matrices and state files name nodes by id
        if ident in cs_ids:
            raise InvalidInstanceError(
                f"{bs_t.path}: row {bs_t.line(n)}: id {ident!r} is also the id of "
                f"{cs_t.path.name} row {cs_t.line(cs_ids.index(ident))}; ids must be unique "
                "across the base and charge stations")
        sites_pos.append((_number(bs_t, n, pos[0]), _number(bs_t, n, pos[1])))
        b.add_base_station(*sites_pos[-1],
                           capacity_kwh=_number(bs_t, n, "capacity_kwh"),
                           consumption_kw=_number(bs_t, n, "consumption_kw"),
                           initial_kwh=_number(bs_t, n, "initial_kwh", None), id=ident,
                           name=bs_t.rows[n].get("name", ""))
    ev_ids = _ids(ev_t)
    for n, ident in enumerate(ev_ids):
        start = ev_t.rows[n].get("start", "")
        _require(ev_t, n, "start", start in cs_ids, f"is not an id of {cs_t.path.name}")
        b.add_ev(cs_ids.index(start), capacity_kwh=_number(ev_t, n, "capacity_kwh"),
                 consumption_kwh_per_km=_number(ev_t, n, "consumption_kwh_per_km"),
                 discharge_kw=_number(ev_t, n, "discharge_kw"),
                 initial_kwh=_number(ev_t, n, "initial_kwh", None), id=ident,
                 name=ev_t.rows[n].get("name", ""))
    road = None
    if distances is not None:
        latlon = None
        if coords == "latlon":  # (the sites in the matrix's order, BSs first, to check OSRM's by)
            latlon = np.array(sites_pos[len(cs_ids):] + sites_pos[:len(cs_ids)], dtype=np.float64)
        road = read_matrix(distances, [*bs_ids, *cs_ids], params.speed_kmh, latlon)
        b.set_distance_matrix(road)
    swapped = _swapped_hint(np.array(sites_pos[len(cs_ids):]), np.array(sites_pos[:len(cs_ids)]),
                            bs_t, cs_t) if coords == "latlon" else ""
    try:
        data = b.build()
    except InvalidInstanceError as exc:
        tables = {"base_stations": bs_t, "charge_stations": cs_t, "evs": ev_t}
        message = _in_files(str(exc), tables) + (f"; and {swapped}" if swapped else "")
        # a matrix in the wrong units puts BSs out of reach: the build fails before
        # the matrix's own warnings would say so
        if road is not None and "out of reach" in message:
            sites = np.array([[_number(t, n, pos[0]), _number(t, n, pos[1])]
                              for t in (bs_t, cs_t) for n in range(len(t.rows))])
            hints = _road_checks(road, distance_matrix_km(sites, coords),
                                 (*bs_ids, *cs_ids), Path(distances))
            message += "".join(f"; and {hint}" for hint in hints)
        raise InvalidInstanceError(message) from None
    for message in [swapped] * bool(swapped) + reach_warnings(data, ev_t) + (
            [] if distances is None else matrix_warnings(data, Path(distances))):
        warnings.warn(message, ImportCheckWarning, stacklevel=2)
    return data


SWAP_FAR_KM = 200.0
"""Base stations whose nearest charge station lies farther than this (median, km)
are far from the fleet: the lat and lon columns of one file may be swapped."""
SWAP_SAMPLE = 500
"""Base stations (evenly spread over the file) that the swap check looks at."""


def _swapped_hint(bs_deg: np.ndarray, cs_deg: np.ndarray, bs_t: Table, cs_t: Table) -> str:
    """A word on a file whose lat and lon columns look swapped: the base stations lie
    far (median ``SWAP_FAR_KM``) from their nearest charge station, and exchanging the
    two columns of one file brings them ten times nearer; '' otherwise."""
    if not len(bs_deg) or not len(cs_deg):
        return ""
    bs_deg = bs_deg[np.linspace(0, len(bs_deg) - 1, min(len(bs_deg), SWAP_SAMPLE)).astype(int)]

    def nearest_km(bs, cs):  # median over the BSs of the km to their nearest CS
        if (np.abs(bs[:, 0]) > 90).any() or (np.abs(cs[:, 0]) > 90).any():
            return math.inf  # (not a position: that exchange is not the answer)
        return float(np.median([haversine_pairs_km(cs, b).min() for b in bs]))

    now = nearest_km(bs_deg, cs_deg)
    if not SWAP_FAR_KM < now < math.inf:  # (a latitude out of range is named on its own)
        return ""
    # (exchanging either file's columns mirrors one set of sites onto the other, so
    # both may bring them near: the distances cannot tell which file is wrong)
    near = [(t, km) for t, km in ((bs_t, nearest_km(bs_deg[:, ::-1], cs_deg)),
                                  (cs_t, nearest_km(bs_deg, cs_deg[:, ::-1])))
            if km <= now / 10]
    near.sort(key=lambda pair: pair[1])  # (the nearer the likelier)
    if not near:
        return ""
    which = " or ".join(str(t.path) for t, _ in near)
    return (f"are the lat and lon columns of {which} swapped? The base stations lie "
            f"{now:.4g} km from their nearest charge station (median); with the two columns "
            f"of " + " or ".join(f"{t.path.name} exchanged, {km:.3g} km" for t, km in near))


class ImportCheckWarning(UserWarning):
    """An imported instance that is valid, but probably not what its files meant
    (units, positions): the message says what to check."""


def _listed(names: list[str], most: int = 5) -> str:
    shown = ", ".join(repr(n) for n in names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


def reach_warnings(data: ProblemData, evs: Table | None = None) -> list[str]:
    """One message per EV that cannot serve some base stations (out of its range from
    every fast CS; other EVs serve them, or the instance would be refused). An EV that
    can serve none is named as such, with its figures: its units are the likely
    mistake (Wh/km for kWh/km)."""
    missed: dict[int, list[str]] = {}
    for i, k in data.out_of_reach():
        missed.setdefault(k, []).append(data.bs_ids[i])
    out = []
    for k, names in sorted(missed.items()):
        where = f" ({evs.path.name} row {evs.line(k)})" if evs is not None else ""
        if len(names) == data.n_bs:
            out.append(f"EV {data.ev_ids[k]!r}{where} can serve no base station: each is out "
                       "of its range from every fast CS (capacity_kwh = "
                       f"{data.ev_capacity_kwh[k]:g}, consumption_kwh_per_km = "
                       f"{data.ev_consumption_kwh_per_km[k]:g}); check the units")
        else:
            what = "base station" + "s" * (len(names) > 1)
            out.append(f"EV {data.ev_ids[k]!r} cannot serve {what} {_listed(names)} (out of "
                       "its range from every fast CS); other EVs can")
    return out


ROAD_SHORTER_SHARE = 0.8
"""A road distance below this share of the straight line (less ``ROAD_SLACK_KM``)
between two sites' positions is warned of: no road is shorter than the straight line,
so the matrix or a position is likely wrong."""
ROAD_LONGER_FACTOR = 5.0
"""A road distance above this many straight lines (plus ``ROAD_SLACK_KM``) is warned of
(metres written into a km matrix, a wrong position)."""
ROAD_SLACK_KM = 1.0
"""km of leeway for positions given to about a few hundred metres."""


def matrix_warnings(data: ProblemData, path: Path) -> list[str]:
    """Messages about a road matrix that disagrees with the sites' positions: roads
    shorter than the straight line, or many times longer."""
    if data.coordinates == "matrix":
        return []
    straight = distance_matrix_km(np.vstack([data.bs_pos, data.cs_pos]), data.coordinates)
    return _road_checks(np.asarray(data.distance_km), straight, (*data.bs_ids, *data.cs_ids),
                        path)


def _road_checks(road: np.ndarray, straight: np.ndarray, ids: Sequence[str],
                 path: Path) -> list[str]:
    """:func:`matrix_warnings` of a road matrix and the straight lines between the sites
    (km, BSs then CSs, named by ``ids``)."""
    n = len(road)
    checks = (("shorter than the straight line between",
               lambda r, s: r < ROAD_SHORTER_SHARE * s - ROAD_SLACK_KM,
               "check the matrix's units and the sites' positions"),
              (f"more than {ROAD_LONGER_FACTOR:g} times the straight line between",
               lambda r, s: r > ROAD_LONGER_FACTOR * s + ROAD_SLACK_KM,
               "metres written as km? check the matrix's units and the sites' positions"))
    counts = [0] * len(checks)
    worst = [(-1.0, 0, 0)] * len(checks)  # (gap km, from, to) of each check's largest gap
    step = max(1, 1_000_000 // max(n, 1))  # rows at a time: no n x n temporaries
    for a in range(0, n, step):
        r, s = road[a:a + step], straight[a:a + step]
        rows = np.arange(a, a + len(r))
        for c, (_, test, _) in enumerate(checks):
            bad = test(r, s)
            bad[rows - a, rows] = False  # (a site's distance to itself)
            if not bad.any():
                continue
            counts[c] += int(bad.sum())
            gap = np.where(bad, np.abs(r - s), -1.0)
            i, j = np.unravel_index(int(np.argmax(gap)), gap.shape)
            if gap[i, j] > worst[c][0]:
                worst[c] = (float(gap[i, j]), a + int(i), int(j))
    out = []
    # (a JSON answer holds no ids: its rows must come in the sites' order)
    order = (" and that its rows and columns follow the sites' order (base stations, then "
             "charge stations)" if path.suffix.lower() == ".json" else "")
    for (name, _, how), count, (_, a, b) in zip(checks, counts, worst):
        if count:
            out.append(f"{path.name}: {count} road distance{'s' * (count > 1)} "
                       f"{'are' if count > 1 else 'is'} {name} the sites' positions (the "
                       f"largest gap: from {ids[a]!r} to {ids[b]!r}, {road[a, b]:g} km by road, "
                       f"{straight[a, b]:.3g} km in a straight line); {how}{order}")
    return out


_ENTITY = re.compile(r"(base_stations|charge_stations|evs)\[(\d+)\] \(id ('(?:[^'\\]|\\.)*'|"
                     r"\"(?:[^\"\\]|\\.)*\")\)(?:: field '(\w+)' = )?")


def _in_files(message: str, tables: dict[str, Table]) -> str:
    """The model's message about an entity (``evs[2] (id 'x'): field 'f' = v ...``,
    0-based indices) with the file and row of each entity instead, and the file
    first. A message of another form is returned as it is."""
    first = _ENTITY.match(message)
    if first is None or int(first[2]) >= len(tables[first[1]].rows):
        return message

    def where(m: re.Match, lead: bool) -> str:
        t, n = tables[m[1]], int(m[2])
        if int(m[2]) >= len(t.rows):
            return m[0]
        text = f"{t.path if lead else t.path.name}{':' if lead else ''} row {t.line(n)} (id {m[3]})"
        if m[4]:
            default = " (the default: the cell is empty)" if t.rows[n].get(m[4], "") == "" else ""
            text += f", column {m[4]!r}{default} = "
        return text

    rest = _ENTITY.sub(lambda m: where(m, False), message[first.end():])
    return where(first, True) + rest


def read_matrix(path: PathLike, ids: list[str], speed_kmh: float,
                latlon_deg: np.ndarray | None = None) -> np.ndarray:
    """A road matrix (km) over the nodes ``ids`` (BSs then CSs) from ``path``:

    * a CSV with a header row of ids and a first column of ids (any order; every id
      of the instance present once); the top-left cell gives the unit of the cells:
      empty or ``km`` (kilometres), ``metres``, ``mi`` (international miles), ``h``
      (hours) or ``min`` (minutes), see ``_CSV_UNITS`` for the spellings;
    * OSRM table-service JSON (``{"distances": [[m]]}`` in metres, or only
      ``"durations"`` in seconds), rows and columns in the order of ``ids``;
    * Valhalla matrix JSON (``{"sources_to_targets": [[{"distance": d, "time": s}]]}``,
      ``d`` in the response's ``"units"``: kilometers, the default, or miles), in the
      order of ``ids``.

    Durations become km at ``speed_kmh``, so that the simulator's travel times are
    the routing engine's. Every entry must be a number >= 0 (in JSON a number, not a
    string or boolean), and 0 from a site to itself. ``latlon_deg``: the sites'
    (lat, lon) in the order of ``ids``, where known; an OSRM answer whose sources or
    destinations lie elsewhere (requested in another order) is refused.
    """
    path = Path(path)
    n = len(ids)
    if path.suffix.lower() == ".json":
        return _json_matrix(path, ids, speed_kmh, latlon_deg)
    t = read_table(path)
    corner = t.columns[0]
    if corner.lower() not in _CSV_UNITS:
        # ('m' is read as metres by some and as minutes by others: a matrix read the
        # wrong way is wrong by a factor of a thousand or sixty, yet may still build)
        which = ("; 'm' may mean metres or minutes: write metres or min"
                 if corner.strip().lower() == "m" else "")
        raise InvalidInstanceError(
            f"{path}: row 1, column 1 (the top-left cell, which gives the unit of the cells) "
            f"= {short_repr(corner)} is not a unit this importer reads{which} (accepted: "
            f"{_CSV_UNITS_ACCEPTED})")
    unit, factor = _CSV_UNITS[corner.lower()]
    if unit in ("h", "min"):
        factor *= speed_kmh
    header = list(t.columns[1:])
    index = {ident: a for a, ident in enumerate(ids)}
    # (a wrong id most likely stands for one the header or the rows lack)
    unused = [i for i in ids if i not in set(header)] or ids
    for c in header:
        if c not in index:
            raise InvalidInstanceError(f"{path}: row 1: column id {c!r} is not a BS or CS of "
                                       f"the instance{_did_you_mean(c, unused)}")
    row_ids = {row[corner] for row in t.rows}
    unused = [i for i in ids if i not in row_ids] or ids
    row_of: dict[str, int] = {}
    for r, row in enumerate(t.rows):
        ident = row[corner]
        if ident not in index:
            raise InvalidInstanceError(f"{path}: row {t.line(r)}: id {ident!r} is not a BS or "
                                       f"CS of the instance{_did_you_mean(ident, unused)}")
        if ident in row_of:
            raise InvalidInstanceError(f"{path}: row {t.line(r)}: id {ident!r} repeats row "
                                       f"{t.line(row_of[ident])}")
        row_of[ident] = r
    for i in ids:
        lacks = [w for w, there in (("row", i in row_of), ("column", i in header)) if not there]
        if lacks:
            raise InvalidInstanceError(f"{path}: no {' and '.join(lacks)} for {i!r}")
    km = np.zeros((n, n))
    columns = np.array([index[c] for c in header])
    for r, row in enumerate(t.rows):
        a = index[row[corner]]
        texts = [row[c] for c in header]
        joined = ",".join(texts)
        # the usual row, checked as a whole: as many numbers as cells (a quoted "1,5"
        # joins into two numbers and is read cell by cell below, to be named)
        if joined.count(",") == len(texts) - 1 and _DECIMAL_ROW.fullmatch(joined):
            raw = np.array(texts, dtype=float)
            values = raw * factor
            if (raw >= 0).all() and np.isfinite(values).all() and not raw[columns == a].any():
                km[a, columns] = values
                continue
        for c in header:  # a row with a wrong cell: cell by cell, to name it
            try:
                v = _number(t, r, c)
            except InvalidInstanceError as exc:  # (name the two sites, as below)
                square = ("; every cell of the square is needed, both ways (a matrix of one "
                          "triangle is not read)" if not row[c] else "")
                raise InvalidInstanceError(f"{exc} (from {row[corner]!r} to {c!r})"
                                           f"{square}") from None
            # (the message only if the entry is wrong: made for each of millions of
            # entries, it took most of a large matrix's import)
            km[a, index[c]] = _entry(lambda r=r, c=c: f"{_cell(t, r, c)} (from "
                                     f"{t.rows[r][corner]!r} to {c!r})",
                                     v, factor, a == index[c])
    return km


def _did_you_mean(ident: str, ids: list[str]) -> str:
    """' (did you mean 'north-hill'?)' for an id close to one of ``ids`` (ids are
    compared exactly: case counts), else ''."""
    close = closest_id(ident, ids)
    return f" (did you mean {close!r}? ids are compared exactly)" if close else ""


def _entry(where: Callable[[], str], value: float, factor: float, diagonal: bool) -> float:
    """One matrix entry in km (``value`` x ``factor``), checked; ``where()`` names it."""
    if value < 0:
        raise InvalidInstanceError(f"{where()} must be >= 0")
    if diagonal and value != 0:
        raise InvalidInstanceError(f"{where()} must be 0: it is the distance from a site to "
                                   "itself")
    km = value * factor
    if not math.isfinite(km):
        raise InvalidInstanceError(f"{where()} is too large")
    return km


def _json_matrix(path: Path, ids: list[str], speed_kmh: float,
                 latlon_deg: np.ndarray | None = None) -> np.ndarray:
    try:
        raw = json.loads(json_text(path.read_bytes()), object_pairs_hook=unique_keys)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError,
            DuplicateKeyError) as exc:
        raise InvalidInstanceError(f"{path}: not a JSON file ({exc})") from None
    except ValueError:  # an integer too long for Python to read
        raise InvalidInstanceError(f"{path}: holds an integer too long to read as a "
                                   "number") from None
    code = raw.get("code") if isinstance(raw, dict) else None
    if code is not None and code != "Ok":  # (OSRM's status of the request)
        message = raw.get("message")
        raise InvalidInstanceError(
            f"{path}: the routing service answered code {short_repr(code)}"
            + (f" ({short_repr(message)})" if message else "") + ", not 'Ok': no matrix")
    if isinstance(raw, dict) and latlon_deg is not None and (
            raw.get("distances") is not None or raw.get("durations") is not None):
        _check_osrm_order(path, raw, ids, latlon_deg)
    if isinstance(raw, dict) and "distances" in raw and raw["distances"] is not None:
        return _square(path, raw["distances"], ids, "distances", 1 / 1000)
    if isinstance(raw, dict) and raw.get("durations") is not None:
        return _square(path, raw["durations"], ids, "durations", speed_kmh / 3600)
    if isinstance(raw, dict) and "sources_to_targets" in raw:
        units = raw.get("units", "kilometers")
        if not isinstance(units, str) or units.lower() not in _VALHALLA_UNITS:
            raise InvalidInstanceError(
                f"{path}: field 'units' = {short_repr(units)} is not a unit this importer reads "
                f"(accepted: {', '.join(_VALHALLA_UNITS)}; absent: kilometers)")
        rows = raw["sources_to_targets"]
        cells = rows
        if isinstance(rows, list) and all(isinstance(r, list) for r in rows):
            cells = [[_valhalla_distance(path, c, a, b, ids) for b, c in enumerate(r)]
                     for a, r in enumerate(rows)]
        return _square(path, cells, ids, "sources_to_targets", _VALHALLA_UNITS[units.lower()],
                       suffix=".distance")
    raise InvalidInstanceError(f"{path}: expected OSRM ('distances' or 'durations') "
                               "or Valhalla ('sources_to_targets') table JSON")


OSRM_ORDER_SLACK_KM = 2.0
"""km between a site and where OSRM placed it (beyond the snapping distance it
reports) from which the answer is taken to be in another order than the sites."""


def _check_osrm_order(path: Path, raw: dict, ids: list[str], latlon_deg: np.ndarray) -> None:
    """OSRM names where it placed each source and destination (``location``, [lon,
    lat], ``distance``: metres it moved the point to the road); a place far from the
    site in that row means the table was requested with the coordinates in another
    order, and its rows would go to the wrong sites."""
    for key in ("sources", "destinations"):
        places = raw.get(key)
        if not isinstance(places, list) or len(places) != len(ids):
            continue
        locations, moved_km = [], []
        for place in places:
            loc = place.get("location") if isinstance(place, dict) else None
            if not (isinstance(loc, list) and len(loc) == 2 and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in loc)):
                break  # (no usable locations: nothing to check against)
            locations.append((float(loc[1]), float(loc[0])))
            snapped = place.get("distance")
            moved_km.append(snapped / 1000 if isinstance(snapped, (int, float))
                            and not isinstance(snapped, bool) and snapped >= 0 else 0.0)
        else:
            where = np.array(locations)
            off_km = haversine_pairs_km(where, latlon_deg)
            bad = np.flatnonzero(off_km > OSRM_ORDER_SLACK_KM + np.array(moved_km))
            if not len(bad):
                continue
            i = int(bad[0])
            near = haversine_pairs_km(where[i], latlon_deg)
            j = int(np.argmin(near))
            other = "" if j == i else f", and {near[j]:.3g} km from {ids[j]!r}"
            raise InvalidInstanceError(
                f"{path}: {key}[{i}] lies at lat {where[i, 0]:.6g}, lon {where[i, 1]:.6g}, "
                f"{off_km[i]:.3g} km from {ids[i]!r}, the site in that place of the order "
                f"(base stations, then charge stations, as in the CSV files){other}: "
                f"{len(bad)} of the {len(ids)} {key} are not where their sites are; request "
                "the table with the coordinates in that order")


def _valhalla_distance(path: Path, cell, a: int, b: int, ids: list[str]):
    pair = (f" (from {ids[a]!r} to {ids[b]!r})" if a < len(ids) and b < len(ids) else "")
    if not isinstance(cell, dict) or "distance" not in cell:
        raise InvalidInstanceError(f"{path}: sources_to_targets[{a}][{b}]{pair} must be an "
                                   "object with a 'distance'")
    for key, want in (("from_index", a), ("to_index", b)):
        # (a cell's own indices, where given, must be its place: else rows or cells
        # were reordered and distances would go to the wrong pairs)
        if key in cell and cell[key] != want:
            raise InvalidInstanceError(
                f"{path}: sources_to_targets[{a}][{b}]{pair}: {key} = "
                f"{short_repr(cell[key])} is not its place in the matrix ({want})")
    return cell["distance"]


def _square(path: Path, rows, ids: list[str], key: str, factor: float,
            suffix: str = "") -> np.ndarray:
    n = len(ids)
    if not isinstance(rows, list) or len(rows) != n or any(
            not isinstance(r, list) or len(r) != n for r in rows):
        raise InvalidInstanceError(f"{path}: {key} must be a {n} x {n} matrix (the instance's "
                                   "BSs then CSs, in file order)")
    km = np.zeros((n, n))
    def pair(a: int, c: int) -> str:
        return f"from {ids[a]!r} to {ids[c]!r}"

    def where(a: int, c: int) -> str:  # (made only for a wrong entry: millions are fine)
        return f"{path}: {key}[{a}][{c}]{suffix} ({pair(a, c)})"

    for a, row in enumerate(rows):
        for c, v in enumerate(row):
            if v is None:
                raise InvalidInstanceError(f"{where(a, c)} is null: no route exists "
                                           f"{pair(a, c)}")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InvalidInstanceError(f"{where(a, c)} = {short_repr(v)} must be a JSON "
                                           "number")
            try:
                value = float(v)
            except OverflowError:
                raise InvalidInstanceError(f"{where(a, c)} = an integer of {len(str(abs(v)))} "
                                           "digits is too large") from None
            if not math.isfinite(value):
                raise InvalidInstanceError(f"{where(a, c)} = {value!r} must be finite")
            km[a, c] = _entry(lambda a=a, c=c, v=v: f"{where(a, c)} = {short_repr(v)}", value,
                              factor, a == c)
    return km


__all__ = ["KM_PER_MILE", "Table", "import_csv", "read_matrix", "read_table"]
