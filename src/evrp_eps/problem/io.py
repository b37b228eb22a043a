"""Reading and writing instances: JSON (one instance) and ``.npz`` (a batch).

Units everywhere: energy kWh, power kW, time h, distance km. The formats are
documented field by field in ``docs/instance-format.md``.

* :func:`to_dict` / :func:`from_dict` convert between :class:`ProblemData` and
  the JSON schema ``evrp-eps/instance`` version 1; :func:`save_json` /
  :func:`load_json` do the same with a file. Floats are written with ``repr``
  precision, so ``from_dict(to_dict(d))`` gives identical arrays.
* :func:`save_batch` / :func:`load_batch` / :func:`load_batch_arrays` store
  many same-sized instances (training sets) as stacked float64 arrays in one
  compressed ``.npz`` file (format ``evrp-eps/batch`` version 1).

Every problem with a file raises :class:`InvalidInstanceError` with a
single-line message that names the entity, its index and id, the field and
the value, e.g. ``base_stations[3] (id 'bs3'): field 'capacity_kwh' is missing``.
Range rules (negative capacities, unreachable stations, ...) are those of
:meth:`ProblemData.validate`; this module only adds what a file needs
(missing fields, wrong types, unknown keys, unknown ids).
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import json
import os
import re
import zipfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from evrp_eps.problem.data import InvalidInstanceError, Params, ProblemData
from evrp_eps.problem.distances import distance_matrix_km

SCHEMA = "evrp-eps/instance"
VERSION = 1
BATCH_FORMAT = "evrp-eps/batch"
BATCH_VERSION = 1

_TOP_KEYS = ("schema", "version", "name", "start_time", "coordinates", "params",
             "base_stations", "charge_stations", "evs", "distance_km")
_POS_KEYS = {"planar": ("x", "y"), "latlon": ("lat", "lon"), "matrix": ()}
# JSON entity list -> (id prefix, numeric fields that are required, in order).
_BS_FIELDS = ("capacity_kwh", "consumption_kw", "initial_kwh")
_CS_FIELDS = ("rate_kw",)
_EV_FIELDS = ("capacity_kwh", "consumption_kwh_per_km", "discharge_kw", "initial_kwh")
_PARAM_KEYS = tuple(f.name for f in dataclasses.fields(Params))

PathLike = str | os.PathLike


# --------------------------------------------------------------------- helpers
def _is_number(v: Any) -> bool:
    """True for int/float (and numpy scalars), False for bool and everything else."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


MAX_INT = 2**53
"""Largest integer magnitude read from a file (beyond it floats lose integers)."""


def check_flag(owner: str, name: str, value: Any, none: bool = False) -> None:
    """TypeError unless ``value`` is True or False (or None where ``none``): any other
    value would be taken by its truth, so that 'no' meant yes."""
    if not (isinstance(value, (bool, np.bool_)) or (none and value is None)):
        what = "True, False or None" if none else "True or False"
        raise TypeError(f"{owner}: {name} = {short_repr(value)} must be {what}")


def short_repr(v: Any) -> str:
    """``repr(v)``, cut short for very long values (error messages stay one short line)."""
    text = repr(v)
    return text if len(text) <= 80 else f"{text[:60]}..."


def _number_problem(v: Any) -> str | None:
    """Why ``v`` is not a usable number, or None: not a number, or an integer
    too large for a float (JSON integers have no size limit)."""
    if not _is_number(v):
        return "must be a number"
    if _is_int(v) and abs(int(v)) > MAX_INT:
        return f"is too large (an integer of {len(str(abs(int(v))))} digits)"
    return None


def unknown_field_message(where: str, name: Any, allowed: Sequence[str], extra: str = "") -> str:
    """The message for an unknown key: a did-you-mean (case-insensitive) and the allowed keys."""
    lower = {a.lower(): a for a in allowed}
    close = difflib.get_close_matches(str(name).lower(), list(lower), n=1, cutoff=0.75)
    hint = f"; did you mean {lower[close[0]]!r}?" if close else ""
    return f"{where}: unknown field {name!r}{hint} (allowed: {', '.join(allowed)}{extra})"


def closest_id(ident: Any, ids: Sequence[str]) -> str | None:
    """The id of ``ids`` that ``ident`` most likely meant: one equal but for case, else
    one equal but for separators and leading zeros ('bs-4' for 'bs-04', 'truck1' for
    'truck-1'), else a close spelling (None if none is close). Ids are compared
    exactly elsewhere."""
    text = str(ident)
    same = [i for i in ids if i.lower() == text.lower()]
    if same:
        return same[0]
    key = _id_key(text)
    alike = [i for i in ids if _id_key(i) == key]
    if alike and key:
        return alike[0]
    close = difflib.get_close_matches(text, list(ids), n=1, cutoff=0.6)
    return close[0] if close else None


def _id_key(ident: str) -> str:
    """``ident`` lower-cased, without separators (space, '-', '_', '.') and without
    the leading zeros of its numbers: ids that a spreadsheet or a typist would make
    of one another share it."""
    text = re.sub(r"[\s\-_.]+", "", ident.lower())
    return re.sub(r"(?<!\d)0+(?=\d)", "", text)


def _check_keys(where: str, obj: dict, allowed: Sequence[str]) -> None:
    unknown = [k for k in obj if k not in allowed]
    if unknown:
        raise InvalidInstanceError(unknown_field_message(where, unknown[0], allowed))


def _derived_distances(data: ProblemData) -> bool:
    """True if ``data.distance_km`` is exactly what its positions give (so a
    file need not store it)."""
    if data.coordinates == "matrix":
        return False
    with np.errstate(invalid="ignore"):
        computed = distance_matrix_km(np.vstack([data.bs_pos, data.cs_pos]), data.coordinates)
    return bool(np.array_equal(computed, data.distance_km))


def _params_from_mapping(raw: Any, where: str = "params") -> Params:
    if not isinstance(raw, dict):
        raise InvalidInstanceError(f"instance: field 'params' = {raw!r} must be an object")
    _check_keys(where, raw, _PARAM_KEYS)
    return Params(**raw)  # Params rejects strings, bools, non-finite and out-of-range values


# ------------------------------------------------------------------------ JSON
def to_dict(data: ProblemData) -> dict:
    """The JSON-ready dict (schema ``evrp-eps/instance`` v1) of an instance.

    ``distance_km`` is written for ``coordinates == 'matrix'`` and whenever the
    instance's distances differ from those its positions give (road distances).
    """
    pos_keys = _POS_KEYS[data.coordinates]

    def position(p: np.ndarray) -> dict:
        return dict(zip(pos_keys, p.tolist()))

    def named(name: str) -> dict:
        return {"name": name} if name else {}

    d: dict[str, Any] = {
        "schema": SCHEMA, "version": VERSION, "name": data.name,
        "coordinates": data.coordinates, "params": data.params.to_dict(),
        "base_stations": [
            {"id": data.bs_ids[i], **named(data.bs_names[i]), **position(data.bs_pos[i]),
             "capacity_kwh": float(data.bs_capacity_kwh[i]),
             "consumption_kw": float(data.bs_consumption_kw[i]),
             "initial_kwh": float(data.bs_initial_kwh[i])}
            for i in range(data.n_bs)
        ],
        "charge_stations": [
            {"id": data.cs_ids[j], **named(data.cs_names[j]), **position(data.cs_pos[j]),
             "rate_kw": float(data.cs_rate_kw[j]), "chargers": int(data.cs_chargers[j])}
            for j in range(data.n_cs)
        ],
        "evs": [
            {"id": data.ev_ids[k], **named(data.ev_names[k]),
             "start": data.cs_ids[int(data.ev_start_cs[k])],
             "capacity_kwh": float(data.ev_capacity_kwh[k]),
             "consumption_kwh_per_km": float(data.ev_consumption_kwh_per_km[k]),
             "discharge_kw": float(data.ev_discharge_kw[k]),
             "initial_kwh": float(data.ev_initial_kwh[k])}
            for k in range(data.n_ev)
        ],
    }
    if data.start_time:
        d = {**{k: d[k] for k in ("schema", "version", "name")}, "start_time": data.start_time,
             **{k: v for k, v in d.items() if k not in ("schema", "version", "name")}}
    if not _derived_distances(data):
        d["distance_km"] = data.distance_km.tolist()
    return d


def _read_entities(d: dict, key: str, prefix: str, fields: tuple[str, ...],
                   optional: dict[str, Any], pos_keys: tuple[str, ...]) -> tuple[list[dict], list[str]]:
    """Check one entity list of the JSON; returns its objects and their ids."""
    if key not in d:
        raise InvalidInstanceError(f"instance: field {key!r} is missing")
    items = d[key]
    if not isinstance(items, list):
        raise InvalidInstanceError(f"instance: field {key!r} = {items!r} must be a list")
    allowed = ("id", *pos_keys, *fields, *optional)
    ids: list[str] = []
    first_index: dict[str, int] = {}
    for i, obj in enumerate(items):
        if not isinstance(obj, dict):
            raise InvalidInstanceError(f"{key}[{i}]: expected an object, got {obj!r}")
        ident = obj.get("id", f"{prefix}{i}")
        where = f"{key}[{i}] (id {ident!r})"
        if not isinstance(ident, str) or not ident:
            raise InvalidInstanceError(f"{where}: field 'id' = {ident!r} must be a non-empty string")
        if ident in first_index:
            raise InvalidInstanceError(
                f"{where}: field 'id' = {ident!r} repeats {key}[{first_index[ident]}]"
            )
        first_index[ident] = i
        ids.append(ident)
        # unknown keys first: a misspelt key is the likely cause of a missing one
        for name in obj:
            if name not in allowed:
                coords = f", coordinates = {d.get('coordinates', 'planar')!r}" if name in (
                    "x", "y", "lat", "lon") else ""
                raise InvalidInstanceError(unknown_field_message(where, name, allowed, coords))
        for name in (*pos_keys, *fields):
            if name not in obj:
                raise InvalidInstanceError(f"{where}: field {name!r} is missing")
        for name in (*pos_keys, *fields):
            problem = _number_problem(obj[name])
            if problem:
                shown = short_repr(obj[name])
                raise InvalidInstanceError(f"{where}: field {name!r} = {shown} {problem}")
    return items, ids


def from_dict(d: dict) -> ProblemData:
    """Build a validated :class:`ProblemData` from a dict of schema v1.

    Raises :class:`InvalidInstanceError` naming entity, index, id, field and
    value for a missing field, a wrong type, an unknown key, an unknown start
    CS id, an unknown schema/version, or any rule of :meth:`ProblemData.validate`.
    """
    if not isinstance(d, dict):
        raise InvalidInstanceError(f"instance: expected a JSON object, got {type(d).__name__}")
    if "schema" not in d:
        raise InvalidInstanceError(f"instance: field 'schema' is missing (expected {SCHEMA!r})")
    if d["schema"] != SCHEMA:
        raise InvalidInstanceError(
            f"instance: field 'schema' = {d['schema']!r} is not {SCHEMA!r}"
        )
    if "version" not in d:
        raise InvalidInstanceError(f"instance: field 'version' is missing (expected {VERSION})")
    if not _is_int(d["version"]) or d["version"] != VERSION:
        raise InvalidInstanceError(
            f"instance: field 'version' = {d['version']!r} is not supported (supported: {VERSION})"
        )
    _check_keys("instance", d, _TOP_KEYS)
    name = d.get("name", "")
    if not isinstance(name, str):
        raise InvalidInstanceError(f"instance: field 'name' = {name!r} must be a string")
    start_time = d.get("start_time", "")
    if not isinstance(start_time, str):
        raise InvalidInstanceError(f"instance: field 'start_time' = {short_repr(start_time)} "
                                   "must be a string (ISO 8601 with a zone)")
    coordinates = d.get("coordinates", "planar")
    if not isinstance(coordinates, str) or coordinates not in _POS_KEYS:
        raise InvalidInstanceError(
            f"instance: field 'coordinates' = {short_repr(coordinates)} must be 'planar', "
            "'latlon' or 'matrix'")
    params = _params_from_mapping(d.get("params", {}))
    pos_keys = _POS_KEYS[coordinates]

    bs, bs_ids = _read_entities(d, "base_stations", "bs", _BS_FIELDS, {"name": ""}, pos_keys)
    cs, cs_ids = _read_entities(d, "charge_stations", "cs", _CS_FIELDS,
                                {"chargers": 1, "name": ""}, pos_keys)
    evs, ev_ids = _read_entities(d, "evs", "ev", _EV_FIELDS, {"start": None, "name": ""}, ())

    def names(items: list[dict], key: str, ids: list[str]) -> tuple[str, ...]:
        out = []
        for n, obj in enumerate(items):
            v = obj.get("name", "")
            if not isinstance(v, str):
                raise InvalidInstanceError(f"{key}[{n}] (id {ids[n]!r}): field 'name' = "
                                           f"{short_repr(v)} must be a string")
            out.append(v)
        return tuple(out)

    chargers = []
    for j, obj in enumerate(cs):
        c = obj.get("chargers", 1)
        if isinstance(c, float) and c.is_integer():  # numbers may be written as decimals
            c = int(c)
        if not _is_int(c) or abs(int(c)) > MAX_INT:
            shown = short_repr(c)
            raise InvalidInstanceError(
                f"charge_stations[{j}] (id {cs_ids[j]!r}): field 'chargers' = {shown} must be "
                f"a whole number of at most {MAX_INT}"
            )
        chargers.append(int(c))
    if not cs:
        raise InvalidInstanceError("charge_stations: none given; every EV starts at one, so "
                                   "an instance needs at least one")
    cs_index = {ident: j for j, ident in enumerate(cs_ids)}
    starts = []
    for k, obj in enumerate(evs):
        where = f"evs[{k}] (id {ev_ids[k]!r})"
        if "start" not in obj:
            raise InvalidInstanceError(f"{where}: field 'start' is missing")
        s = obj["start"]
        if isinstance(s, str):
            if s not in cs_index:
                raise InvalidInstanceError(f"{where}: field 'start' = {s!r} is not a charge station id")
            starts.append(cs_index[s])
        elif _is_int(s) and abs(int(s)) <= MAX_INT:
            starts.append(int(s))  # an index; its range is checked by ProblemData
        else:
            raise InvalidInstanceError(
                f"{where}: field 'start' = {s!r} must be a charge station id (string) or index"
            )

    distance = None
    if "distance_km" in d:
        rows = d["distance_km"]
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
            raise InvalidInstanceError(
                "instance: field 'distance_km' must be a list of rows (lists of numbers)"
            )
        # (the common case in one pass over the types: a call per entry took seconds
        # on the millions of entries of a large road matrix)
        types = {type(v) for row in rows for v in row}
        plain = types <= {float} or (types <= {int, float} and max(
            (abs(v) for row in rows for v in row if type(v) is int), default=0) <= MAX_INT)
        for a, row in enumerate(() if plain else rows):
            for b, v in enumerate(row):
                problem = _number_problem(v)
                if problem:
                    shown = short_repr(v)
                    raise InvalidInstanceError(
                        f"instance: field 'distance_km' [{a}][{b}] = {shown} {problem}"
                    )
        if any(len(r) != len(rows) for r in rows):
            a = next(i for i, r in enumerate(rows) if len(r) != len(rows))
            raise InvalidInstanceError(
                f"instance: field 'distance_km' row {a} has {len(rows[a])} entries, "
                f"expected {len(rows)} (a square matrix over base stations then charge stations)"
            )
        distance = np.array(rows, dtype=np.float64).reshape(len(rows), len(rows))

    def col(items: list[dict], key: str) -> np.ndarray:
        return np.array([o[key] for o in items], dtype=np.float64)

    def positions(items: list[dict]) -> np.ndarray:
        if not pos_keys:
            return np.full((len(items), 2), np.nan)
        return np.column_stack([col(items, pos_keys[0]), col(items, pos_keys[1])]).reshape(-1, 2)

    return ProblemData(
        bs_pos=positions(bs), bs_capacity_kwh=col(bs, "capacity_kwh"),
        bs_consumption_kw=col(bs, "consumption_kw"), bs_initial_kwh=col(bs, "initial_kwh"),
        cs_pos=positions(cs), cs_rate_kw=col(cs, "rate_kw"),
        cs_chargers=np.array(chargers, dtype=np.int64),
        ev_start_cs=np.array(starts, dtype=np.int64), ev_capacity_kwh=col(evs, "capacity_kwh"),
        ev_consumption_kwh_per_km=col(evs, "consumption_kwh_per_km"),
        ev_discharge_kw=col(evs, "discharge_kw"), ev_initial_kwh=col(evs, "initial_kwh"),
        params=params, coordinates=coordinates, distance_km=distance,
        bs_ids=tuple(bs_ids), cs_ids=tuple(cs_ids), ev_ids=tuple(ev_ids), name=name,
        bs_names=names(bs, "base_stations", bs_ids), cs_names=names(cs, "charge_stations", cs_ids),
        ev_names=names(evs, "evs", ev_ids), start_time=start_time,
    )


def dumps(data: ProblemData) -> str:
    """JSON text of an instance: one entity (or distance row) per line."""
    items = []
    for key, value in to_dict(data).items():
        if isinstance(value, list) and value:
            inner = ",\n".join("    " + json.dumps(v) for v in value)
            items.append(f"  {json.dumps(key)}: [\n{inner}\n  ]")
        else:
            items.append(f"  {json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(items) + "\n}\n"


def _reject_constant(name: str):
    raise InvalidInstanceError(f"not valid JSON: {name} is not a number in JSON")


class DuplicateKeyError(ValueError):
    """A JSON object gives one key twice (``json`` keeps the last silently)."""


def unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    """``object_pairs_hook`` for ``json.loads``: a key given twice in one object is an
    error, as an unknown one is (a hand-edited file with two values for one field
    would otherwise use the last without a word)."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise DuplicateKeyError(f"the key {key!r} is given twice in one object")
        out[key] = value
    return out


def json_text(raw: bytes) -> str:
    """A JSON file's bytes as text: UTF-8, with or without the byte-order mark that
    Windows editors write. Raises ``UnicodeDecodeError``."""
    return raw.decode("utf-8-sig")


def loads(text: str) -> ProblemData:
    """Parse JSON text of schema v1 (NaN/Infinity are rejected)."""
    try:
        d = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=unique_keys)
    except json.JSONDecodeError as exc:
        raise InvalidInstanceError(f"not valid JSON: {exc}") from None
    except DuplicateKeyError as exc:
        raise InvalidInstanceError(f"not a valid instance: {exc}") from None
    except RecursionError:
        raise InvalidInstanceError("not valid JSON for an instance: nested too deeply") from None
    except InvalidInstanceError:
        raise
    except ValueError:  # an integer of more digits than Python converts (4300)
        raise InvalidInstanceError("not valid JSON for an instance: it holds an integer of "
                                   "thousands of digits") from None
    return from_dict(d)


@contextlib.contextmanager
def atomic_path(path: PathLike):
    """A temporary path beside ``path`` (with its suffix, for writers that go by it)
    to write ``path`` through, all at once: renamed over ``path`` when the block ends
    without an error, so that a full disk or an interruption leaves the old file (or
    none), never a cut-off one. Errors name the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):  # (none was made where the folder is a file)
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, f"cannot write {path}: {exc.strerror or exc}") from None
        raise


@contextlib.contextmanager
def atomic_file(path: PathLike, binary: bool = False, newline: str | None = None,
                encoding: str = "utf-8"):
    """An open file (text: UTF-8 unless ``encoding`` says otherwise) to write ``path``
    through, all at once (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp, (open(tmp, "wb") if binary else
                                    open(tmp, "w", encoding=encoding, newline=newline)) as fh:
        yield fh


def write_text_atomic(path: PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` all at once (see :func:`atomic_file`)."""
    with atomic_file(path) as fh:
        fh.write(text)
    return Path(path)


def save_json(data: ProblemData, path: PathLike) -> Path:
    """Write an instance as JSON (UTF-8); returns the path. An instance file holds no
    live state: an instance that starts from one is refused (write the state with
    ``evrp_eps.problem.state_io.save_state``, and ``data.with_start(None)`` here)."""
    if not isinstance(data, ProblemData):  # (the arguments the other way round)
        raise TypeError(f"save_json(data, path): data = {short_repr(data)} is not a "
                        "ProblemData (the instance comes first, then the path)")
    if data.start is not None:
        raise InvalidInstanceError(LIVE_STATE_NOT_HELD.format(
            what=f"instance {data.name or 'unnamed'}", file="an instance file"))
    return write_text_atomic(path, dumps(data))


LIVE_STATE_NOT_HELD = (
    "{what} starts from a live state, which {file} does not hold: write the state with "
    "save_state (evrp_eps.problem.state_io) and the instance with data.with_start(None)")


def load_json(path: PathLike) -> ProblemData:
    """Read an instance from a JSON file. Errors are prefixed by the file name;
    a missing file raises :class:`FileNotFoundError`."""
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = json_text(raw)
        return loads(text)
    except UnicodeDecodeError as exc:
        raise InvalidInstanceError(f"{path}: not valid JSON: not UTF-8 text ({exc})") from None
    except InvalidInstanceError as exc:
        raise InvalidInstanceError(f"{path}: {exc}") from None


# ----------------------------------------------------------------- npz batches
_BATCH_FLOAT = ("bs_pos", "bs_capacity_kwh", "bs_consumption_kw", "bs_initial_kwh",
                "cs_pos", "cs_rate_kw", "ev_capacity_kwh", "ev_consumption_kwh_per_km",
                "ev_discharge_kw", "ev_initial_kwh")
_BATCH_INT = ("cs_chargers", "ev_start_cs")
_BATCH_IDS = ("bs_ids", "cs_ids", "ev_ids")
_BATCH_META = ("format", "version", "params_json", "coordinates", "names")


def save_batch(instances: Sequence[ProblemData], path: PathLike) -> Path:
    """Write same-sized instances as one compressed ``.npz`` (written to
    exactly ``path``; no suffix is added). Arrays stay float64.

    All instances must share sizes, params and coordinates kind; otherwise
    :class:`InvalidInstanceError` names the first instance that differs.
    Distances are stored (key ``distance_km``, shape (B, n, n)) only when
    coordinates == 'matrix' or some instance's distances are not those its
    positions give.
    """
    if isinstance(instances, ProblemData):  # (one instance: save_json is for that)
        raise TypeError("save_batch takes a list of instances; for one, use save_batch([data], "
                        "path), or save_json(data, path)")
    if Path(path).suffix.lower() == ".json":  # (every reader would take it for an instance)
        raise ValueError(f"save_batch: {str(path)!r} ends in .json, but a batch is an .npz "
                         "archive: give a name ending in .npz (or save_json for one instance)")
    instances = list(instances)
    if not instances:
        raise InvalidInstanceError("batch: no instance to save")
    for b, inst in enumerate(instances):
        named = any(inst.bs_names + inst.cs_names + inst.ev_names)
        if inst.start is not None:
            raise InvalidInstanceError(LIVE_STATE_NOT_HELD.format(
                what=f"batch: instance {b} ({inst.name or 'unnamed'})", file="a batch file"))
        if inst.start_time or named:
            what = "has a start time" if inst.start_time else "has names"
            raise InvalidInstanceError(f"batch: instance {b} ({inst.name or 'unnamed'}) {what}, "
                                       "which a batch file does not hold; save it as JSON")
    first = instances[0]
    sizes0 = (first.n_bs, first.n_cs, first.n_ev)
    for b, inst in enumerate(instances):
        if not isinstance(inst, ProblemData):
            raise InvalidInstanceError(f"batch: instances[{b}] is a {type(inst).__name__}, not ProblemData")
        where = f"batch: instances[{b}] (name {inst.name!r})"
        sizes = (inst.n_bs, inst.n_cs, inst.n_ev)
        if sizes != sizes0:
            raise InvalidInstanceError(
                f"{where}: has (n_bs, n_cs, n_ev) = {sizes}, instances[0] has {sizes0}"
            )
        if inst.coordinates != first.coordinates:
            raise InvalidInstanceError(
                f"{where}: coordinates = {inst.coordinates!r}, instances[0] has {first.coordinates!r}"
            )
        if inst.params != first.params:
            diff = next(k for k in _PARAM_KEYS if getattr(inst.params, k) != getattr(first.params, k))
            raise InvalidInstanceError(
                f"{where}: params differ from instances[0] ({diff} = "
                f"{getattr(inst.params, diff)!r} vs {getattr(first.params, diff)!r})"
            )
    arrays: dict[str, np.ndarray] = {
        "format": np.array(BATCH_FORMAT), "version": np.array(BATCH_VERSION, dtype=np.int64),
        "params_json": np.array(json.dumps(first.params.to_dict())),
        "coordinates": np.array(first.coordinates),
        "names": np.array([inst.name for inst in instances], dtype=str),
    }
    for key in _BATCH_FLOAT:
        arrays[key] = np.stack([getattr(inst, key) for inst in instances]).astype(np.float64)
    for key in _BATCH_INT:
        arrays[key] = np.stack([getattr(inst, key) for inst in instances]).astype(np.int64)
    for key, n in zip(_BATCH_IDS, sizes0):
        arrays[key] = np.array([getattr(inst, key) for inst in instances], dtype=str).reshape(
            len(instances), n)
    if first.coordinates == "matrix" or not all(_derived_distances(i) for i in instances):
        arrays["distance_km"] = np.stack([inst.distance_km for inst in instances])
    path = Path(path)
    with atomic_file(path, binary=True) as fh:
        np.savez_compressed(fh, **arrays)
    return path


def batch_distances_km(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """(B, n, n) distance matrices of a batch (as from :func:`load_batch_arrays`),
    equal to the ones :class:`ProblemData` computes from the positions."""
    if "distance_km" in arrays:
        return arrays["distance_km"]
    pos = np.concatenate([arrays["bs_pos"], arrays["cs_pos"]], axis=1)  # (B, n, 2)
    kind = str(arrays["coordinates"])
    if kind == "planar":
        diff = pos[:, :, None, :] - pos[:, None, :, :]
        return np.sqrt((diff**2).sum(axis=-1))
    return np.stack([distance_matrix_km(p, kind) for p in pos])


def load_batch_arrays(path: PathLike, distances: bool = False) -> dict[str, np.ndarray]:
    """Stacked arrays of a batch file, without building per-instance objects.

    Keys: ``bs_pos`` (B, n_bs, 2), ``bs_capacity_kwh``, ``bs_consumption_kw``,
    ``bs_initial_kwh`` (B, n_bs), ``cs_pos`` (B, n_cs, 2), ``cs_rate_kw``,
    ``cs_chargers`` (B, n_cs), ``ev_start_cs``, ``ev_capacity_kwh``,
    ``ev_consumption_kwh_per_km``, ``ev_discharge_kw``, ``ev_initial_kwh``
    (B, n_ev), ``bs_ids``/``cs_ids``/``ev_ids``, ``names`` (B,), the 0-d
    strings ``format``, ``params_json``, ``coordinates`` and ``version``, and
    ``distance_km`` (B, n, n) if stored, or if ``distances`` is true
    (computed from the positions then). The instances are not validated.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(path)
    if path.is_file() and not zipfile.is_zipfile(path):  # (numpy would speak of pickles)
        raise InvalidInstanceError(f"{path}: not an evrp-eps batch file (not an .npz archive)")
    try:
        npz = np.load(path, allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):  # a plain .npy array
            raise ValueError("a .npy array, not an .npz archive")
        with npz:
            arrays = {key: npz[key] for key in npz.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise InvalidInstanceError(f"{path}: not an evrp-eps batch file ({exc})") from None
    fmt = str(arrays.get("format", ""))
    if fmt != BATCH_FORMAT:
        raise InvalidInstanceError(f"{path}: field 'format' = {fmt!r} is not {BATCH_FORMAT!r}")
    version = arrays.get("version")
    if version is None or version.shape != () or version.dtype.kind not in "iu" \
            or int(version) != BATCH_VERSION:
        shown = None if version is None else short_repr(version.tolist())
        raise InvalidInstanceError(
            f"{path}: field 'version' = {shown} is not supported (supported: {BATCH_VERSION})"
        )
    known = (*_BATCH_META, *_BATCH_FLOAT, *_BATCH_INT, *_BATCH_IDS, "distance_km")
    for key in arrays:
        if key not in known:  # (as an instance file refuses unknown fields)
            raise InvalidInstanceError(unknown_field_message(str(path), key, known))
    for key in (*_BATCH_META, *_BATCH_FLOAT, *_BATCH_INT, *_BATCH_IDS):
        if key not in arrays:
            raise InvalidInstanceError(f"{path}: field {key!r} is missing")
    n_batch = len(arrays["names"])
    for key in (*_BATCH_FLOAT, *_BATCH_INT, *_BATCH_IDS):
        if arrays[key].ndim < 2 or arrays[key].shape[0] != n_batch:
            raise InvalidInstanceError(
                f"{path}: field {key!r} has shape {arrays[key].shape}, expected ({n_batch}, ...)"
            )
    if distances and "distance_km" not in arrays:
        arrays["distance_km"] = batch_distances_km(arrays)
    return arrays


def load_batch(path: PathLike) -> list[ProblemData]:
    """Read a batch file into validated :class:`ProblemData` objects."""
    arrays = load_batch_arrays(path)
    try:
        raw_params = json.loads(str(arrays["params_json"]))
    except json.JSONDecodeError as exc:
        raise InvalidInstanceError(f"{path}: field 'params_json' is not valid JSON ({exc})") from None
    try:
        params = _params_from_mapping(raw_params)
    except InvalidInstanceError as exc:
        raise InvalidInstanceError(f"{path}: {exc}") from None
    coordinates = str(arrays["coordinates"])
    out = []
    for b in range(len(arrays["names"])):
        fields = {key: arrays[key][b] for key in (*_BATCH_FLOAT, *_BATCH_INT)}
        try:
            out.append(ProblemData(
                **fields, params=params, coordinates=coordinates,
                distance_km=arrays["distance_km"][b] if "distance_km" in arrays else None,
                bs_ids=tuple(arrays["bs_ids"][b].tolist()), cs_ids=tuple(arrays["cs_ids"][b].tolist()),
                ev_ids=tuple(arrays["ev_ids"][b].tolist()), name=str(arrays["names"][b]),
            ))
        except InvalidInstanceError as exc:
            raise InvalidInstanceError(f"{path}: instances[{b}]: {exc}") from None
    return out


__all__ = [
    "SCHEMA", "VERSION", "BATCH_FORMAT", "BATCH_VERSION", "to_dict", "from_dict", "dumps",
    "loads", "save_json", "load_json", "save_batch", "load_batch", "load_batch_arrays",
    "batch_distances_km", "unknown_field_message",
]
