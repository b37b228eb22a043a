"""Immutable, validated problem data for EVRP-EPS.

Units everywhere: energy kWh, power kW, time h, distance km.

Node indexing follows the paper: nodes ``0 .. n_bs-1`` are base stations (BS),
nodes ``n_bs .. n_bs+n_cs-1`` are charge stations (CS). EV start positions are
CS indices (``0 .. n_cs-1``), not node indices.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import math
import numbers
import re
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from evrp_eps.problem.clock import parse_start_time
from evrp_eps.problem.distances import distance_matrix_km
from evrp_eps.problem.state import LiveState
from evrp_eps.problem.tolerance import TOL  # noqa: F401  (shared with the simulator's comparisons)

CoordinateKind = Literal["planar", "latlon", "matrix"]


class InvalidInstanceError(ValueError):
    """Raised when problem data break a rule of the model (docs/simulator.md).

    The message names the entity, the field and the offending value, so that
    it can be shown to a user as a single line.
    """


MAX_PLANAR_KM = 1e6
"""Largest planar coordinate magnitude accepted (km): far beyond any real
layout, and small enough that no distance overflows."""

MAX_HORIZON_H = 720.0
"""Longest planning horizon accepted (h): 30 days. Episodes grow with T, and a
plan with constant consumptions over a longer blackout says little."""

MAX_CS_CHARGERS = 2**53
"""Most chargers per CS: the largest whole number a JSON reader holds exactly (a
count past it could be written but not read back)."""

MAX_ALPHA = 1e9
"""Largest downtime weight accepted: keeps obj finite (a weight of 1e308 made it
inf), and 1e9 already makes a km of driving worth nothing beside downtime."""

MIN_DIST_SCALE_KM = 1e-3
"""Smallest distance scale L accepted (km), for the same reason."""

MIN_WAIT_H = 1 / 60
"""Shortest wait action accepted (h): one minute. An EV that waits makes one
decision per wait, so the decisions of an episode (and the memory its record
takes) grow as T / t_wait: a wait of a microsecond over 30 days asked for 515 GiB."""


_ENTITY_LISTS = {"bs": "base_stations", "cs": "charge_stations", "ev": "evs"}
"""The lists of an instance file, by the prefix of their fields (errors name them)."""

_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f]")  # (Unicode's control characters, Cc)


def _control_character(text: str) -> bool:
    """Whether ``text`` holds a control character (tab, newline, NUL ...)."""
    return _CONTROL.search(text) is not None


@dataclass(frozen=True)
class Params:
    """Global parameters of an instance, with the paper's defaults."""

    speed_kmh: float = 41.0
    """EV driving speed V (km/h)."""
    beta: float = 0.8
    """EV charge ceiling, fraction of the EV capacity."""
    gamma: float = 0.8
    """BS fill ceiling, fraction of the BS capacity."""
    mu: float = 0.1
    """EV discharge floor, fraction of the EV capacity."""
    t_pre_bs_h: float = 0.5
    """Preparation time at a BS (h)."""
    t_cln_bs_h: float = 0.5
    """Clean-up time at a BS (h)."""
    t_pre_cs_h: float = 1.0 / 6.0
    """Preparation time at a CS (h)."""
    t_cln_cs_h: float = 1.0 / 6.0
    """Clean-up time at a CS (h)."""
    t_wait_h: float = 0.5
    """Length of a wait action (h)."""
    min_fast_rate_kw: float = 10.0
    """CSs charging slower than this (kW) are not destinations."""
    horizon_h: float = 12.0
    """Planning horizon T (h)."""
    alpha: float = 100.0
    """Weight of the downtime term in the objective."""
    dist_scale_km: float = 100.0
    """Distance scale L (km) that normalises distance in the objective."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InvalidInstanceError(
                    f"params: field '{f.name}' = {value!r} must be a number"
                )
            try:
                number = float(value)
            except OverflowError:  # JSON integers have no size limit
                raise InvalidInstanceError(
                    f"params: field '{f.name}' = an integer of {len(str(abs(value)))} digits "
                    "is too large"
                ) from None
            if not math.isfinite(number):
                raise InvalidInstanceError(
                    f"params: field '{f.name}' = {value!r} must be finite"
                )
            object.__setattr__(self, f.name, number)
        positive = ("speed_kmh", "horizon_h", "dist_scale_km", "t_wait_h")
        for name in positive:
            if getattr(self, name) <= 0:
                raise InvalidInstanceError(
                    f"params: field '{name}' = {getattr(self, name)!r} must be > 0"
                )
        if self.t_wait_h < MIN_WAIT_H:
            raise InvalidInstanceError(
                f"params: field 't_wait_h' = {self.t_wait_h!r} must be at least "
                f"{MIN_WAIT_H:.6g} h (one minute)")
        if self.horizon_h > MAX_HORIZON_H:
            raise InvalidInstanceError(
                f"params: field 'horizon_h' = {self.horizon_h!r} must be at most "
                f"{MAX_HORIZON_H:g} h (30 days)"
            )
        if self.alpha > MAX_ALPHA:
            raise InvalidInstanceError(
                f"params: field 'alpha' = {self.alpha!r} must be at most {MAX_ALPHA:g}")
        if 0 < self.dist_scale_km < MIN_DIST_SCALE_KM:
            raise InvalidInstanceError(
                f"params: field 'dist_scale_km' = {self.dist_scale_km!r} must be at least "
                f"{MIN_DIST_SCALE_KM:g} km")
        for name in ("beta", "gamma", "mu"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise InvalidInstanceError(
                    f"params: field '{name}' = {value!r} must lie in [0, 1]"
                )
        if self.mu >= self.beta:
            raise InvalidInstanceError(
                f"params: field 'mu' = {self.mu!r} must be below beta = {self.beta!r}"
            )
        for name in ("t_pre_bs_h", "t_cln_bs_h", "t_pre_cs_h", "t_cln_cs_h",
                     "min_fast_rate_kw", "alpha"):
            if getattr(self, name) < 0:
                raise InvalidInstanceError(
                    f"params: field '{name}' = {getattr(self, name)!r} must be >= 0"
                )
        # a visit of no time at all (a full EV at a CS, or two BSs at one place) would
        # let decisions follow each other at one instant without end, and put them
        # in ties the vehicle selector cannot order by time
        for site, pre, cln in (("bs", self.t_pre_bs_h, self.t_cln_bs_h),
                               ("cs", self.t_pre_cs_h, self.t_cln_cs_h)):
            if pre + cln < MIN_WAIT_H:
                raise InvalidInstanceError(
                    f"params: fields 't_pre_{site}_h' + 't_cln_{site}_h' = {pre + cln!r} h "
                    f"must be at least {MIN_WAIT_H:.6g} h (one minute): every visit takes "
                    "some time")

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def chargers_per_cs(chargers, n_cs: int, where: str) -> np.ndarray:
    """(n_cs,) chargers per CS from one count for every CS or one count per CS (the
    counts themselves are checked with the instance); ValueError naming ``where``."""
    counts = np.asarray(chargers)
    if counts.ndim > 1 or (counts.ndim == 1 and len(counts) != n_cs):
        raise ValueError(f"{where}: chargers = {repr(chargers)[:60]} must be one count for "
                         f"every CS or one per CS ({n_cs})")
    return np.broadcast_to(counts, (n_cs,)).copy()


def read_only(array: np.ndarray, copy: bool = True) -> np.ndarray:
    """``array`` made read-only for good: a view of a read-only buffer (an array that
    owns its buffer can be made writeable again by setting its flag, and a changed
    instance would no longer be the validated one). ``copy=False`` for an array no
    one else holds (just unpickled): its buffer is locked in place."""
    owner = np.array(array, copy=True) if copy else array
    owner.flags.writeable = False
    return owner.view()


@dataclass(frozen=True, eq=False)
class ProblemData:
    """One EVRP-EPS instance: base stations, charge stations, EVs, parameters.

    All arrays are copied and made read-only on construction; the instance is
    validated (see :meth:`validate`) so that a simulator never meets an
    instance where an EV could get stranded.

    Use :class:`evrp_eps.problem.builder.Builder` to build one by hand, the
    generators in :mod:`evrp_eps.problem.generators` for synthetic ones and
    :mod:`evrp_eps.problem.io` to read and write files.
    """

    bs_pos: np.ndarray
    """(n_bs, 2) planar km (x, y) or degrees (lat, lon); all-NaN for 'matrix'."""
    bs_capacity_kwh: np.ndarray
    bs_consumption_kw: np.ndarray
    bs_initial_kwh: np.ndarray
    cs_pos: np.ndarray
    """(n_cs, 2), as ``bs_pos``."""
    cs_rate_kw: np.ndarray
    cs_chargers: np.ndarray
    """(n_cs,) number of EVs a CS charges at once (int >= 1)."""
    ev_start_cs: np.ndarray
    """(n_ev,) index of each EV's start CS (0-based CS index)."""
    ev_capacity_kwh: np.ndarray
    ev_consumption_kwh_per_km: np.ndarray
    ev_discharge_kw: np.ndarray
    ev_initial_kwh: np.ndarray
    params: Params = field(default_factory=Params)
    coordinates: CoordinateKind = "planar"
    distance_km: np.ndarray = None  # type: ignore[assignment]  # None: from the positions
    """(n_nodes, n_nodes) km; computed from positions unless given (None): never None
    once the instance is made."""
    bs_ids: tuple[str, ...] = ()
    cs_ids: tuple[str, ...] = ()
    ev_ids: tuple[str, ...] = ()
    bs_names: tuple[str, ...] = ()
    """Readable names of the BSs for maps, schedules and reports ("" or () for the id)."""
    cs_names: tuple[str, ...] = ()
    ev_names: tuple[str, ...] = ()
    name: str = ""
    start_time: str = ""
    """Wall-clock time of the plan's t = 0, ISO 8601 with a zone (e.g.
    ``2026-12-16T04:00+09:00``); "" for none (times are then shown as h:mm from 0)."""
    start: LiveState | None = None
    """Where the episodes start: None for t = 0 with every EV ready at its start CS,
    else a live state (see :mod:`evrp_eps.problem.state` and :meth:`with_start`)."""

    def __setstate__(self, state: dict) -> None:
        # (unpickled and deep-copied arrays come back writeable: worker processes,
        # copy.deepcopy; read-only again, as the validated instance has them)
        for name, value in state.items():
            object.__setattr__(self, name, read_only(value, copy=False)
                               if isinstance(value, np.ndarray) else value)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if self.coordinates not in ("planar", "latlon", "matrix"):
            raise InvalidInstanceError(
                f"instance: field 'coordinates' = {self.coordinates!r} must be "
                "'planar', 'latlon' or 'matrix'"
            )
        if not isinstance(self.params, Params):
            raise InvalidInstanceError(
                f"instance: field 'params' = {self.params!r} must be a Params"
            )
        float_fields = (
            "bs_capacity_kwh", "bs_consumption_kw", "bs_initial_kwh",
            "cs_rate_kw", "ev_capacity_kwh", "ev_consumption_kwh_per_km",
            "ev_discharge_kw", "ev_initial_kwh",
        )
        for name in float_fields:
            try:
                given = np.asarray(getattr(self, name))
            except ValueError as exc:  # (a ragged list)
                raise InvalidInstanceError(
                    f"instance: field '{name}' cannot be read as numbers ({exc})") from None
            if given.size and given.dtype.kind not in "iuf":  # (numpy read '5' and True)
                shown = repr(given.reshape(-1)[:3].tolist())[:60]
                what = {"U": "text", "S": "text", "b": "true/false values"}.get(
                    given.dtype.kind, f"values of type {given.dtype}")
                raise InvalidInstanceError(
                    f"instance: field '{name}' must hold numbers, not {what} (e.g. {shown})")
            try:
                arr = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            except (TypeError, ValueError) as exc:
                raise InvalidInstanceError(
                    f"instance: field '{name}' cannot be read as numbers ({exc})"
                ) from None
            set_(name, read_only(arr))
        for name in ("cs_chargers", "ev_start_cs"):
            raw = np.asarray(getattr(self, name)).reshape(-1)
            if raw.size and (raw.dtype.kind not in "iuf"
                             or not np.all(np.isfinite(raw)) or np.any(raw != np.round(raw))):
                raise InvalidInstanceError(
                    f"instance: field '{name}' = {raw.tolist()!r} must hold integers"
                )
            if raw.size and raw.dtype.kind == "f" and np.abs(raw).max() > 2**53:
                raise InvalidInstanceError(  # (the cast would wrap it round to a negative)
                    f"instance: field '{name}' holds {np.abs(raw).max():g}, too large for a "
                    "count or an index")
            set_(name, read_only(raw.astype(np.int64)))
        for name in ("bs_pos", "cs_pos"):
            try:
                arr = np.asarray(getattr(self, name), dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InvalidInstanceError(
                    f"instance: field '{name}' cannot be read as numbers ({exc})"
                ) from None
            if arr.size == 0:
                arr = arr.reshape(0, 2)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise InvalidInstanceError(
                    f"instance: field '{name}' has shape {arr.shape}, expected (n, 2)"
                )
            if self.coordinates == "matrix":  # no positions (as a file read back has none)
                arr = np.full(arr.shape, np.nan)
            set_(name, read_only(arr))
        n_bs, n_cs, n_ev = len(self.bs_capacity_kwh), len(self.cs_rate_kw), len(self.ev_capacity_kwh)
        for name in ("bs_ids", "cs_ids", "ev_ids"):
            if isinstance(getattr(self, name), str):  # (tuple() would split it into letters)
                raise InvalidInstanceError(f"instance: field '{name}' = {getattr(self, name)!r} "
                                           "must be a sequence of ids, one per entity")
        set_("bs_ids", tuple(self.bs_ids) or tuple(f"bs{i}" for i in range(n_bs)))
        set_("cs_ids", tuple(self.cs_ids) or tuple(f"cs{j}" for j in range(n_cs)))
        set_("ev_ids", tuple(self.ev_ids) or tuple(f"ev{k}" for k in range(n_ev)))
        self._check_shapes()
        if self.distance_km is None:
            if self.coordinates == "matrix":
                raise InvalidInstanceError(
                    "instance: field 'distance_km' is missing, required when "
                    "coordinates = 'matrix'"
                )
            self._check_positions()
            dist = distance_matrix_km(np.vstack([self.bs_pos, self.cs_pos]), self.coordinates)
        else:
            if self.coordinates != "matrix":  # (positions still place the sites on maps)
                self._check_positions()
            try:
                dist = np.asarray(self.distance_km, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InvalidInstanceError(
                    f"instance: field 'distance_km' cannot be read as a matrix of numbers ({exc})"
                ) from None
        set_("distance_km", read_only(dist))
        self.validate()

    # ----------------------------------------------------------------- sizes
    @property
    def n_bs(self) -> int:
        return len(self.bs_capacity_kwh)

    @property
    def n_cs(self) -> int:
        return len(self.cs_rate_kw)

    @property
    def n_ev(self) -> int:
        return len(self.ev_capacity_kwh)

    @property
    def n_nodes(self) -> int:
        return self.n_bs + self.n_cs

    @property
    def horizon_h(self) -> float:
        return self.params.horizon_h

    @property
    def cs_is_fast(self) -> np.ndarray:
        """(n_cs,) bool: CS rate >= ``min_fast_rate_kw``."""
        return self.cs_rate_kw >= self.params.min_fast_rate_kw

    @functools.cached_property
    def dist_to_fast_cs_km(self) -> np.ndarray:
        """(n_nodes,) r(n): distance from each node to its nearest fast CS (km). Made
        once per instance (read-only): checking a live state asks for it once per EV,
        and a minimum over the whole matrix each time took seconds on large ones."""
        fast_nodes = self.n_bs + np.flatnonzero(self.cs_is_fast)
        if fast_nodes.size == 0:
            return read_only(np.full(self.n_nodes, np.inf))
        return read_only(self.distance_km[:, fast_nodes].min(axis=1))

    def node_id(self, node: int) -> str:
        """Readable id of a node index (BS ids first, then CS ids)."""
        return self.bs_ids[node] if node < self.n_bs else self.cs_ids[node - self.n_bs]

    def node_label(self, node: int) -> str:
        """A node's name where it has one, else its id (for maps and schedules)."""
        if node < self.n_bs:
            return self.bs_names[node] or self.bs_ids[node]
        return self.cs_names[node - self.n_bs] or self.cs_ids[node - self.n_bs]

    def ev_label(self, ev: int) -> str:
        """An EV's name where it has one, else its id."""
        return self.ev_names[ev] or self.ev_ids[ev]

    # -------------------------------------------------------------- variants
    def replace(self, **changes) -> "ProblemData":
        """A validated copy with some fields replaced (the distances are kept
        unless positions, coordinates or distances change)."""
        current = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        moved = {"bs_pos", "cs_pos", "coordinates"} & changes.keys()
        if moved and "distance_km" not in changes and current["coordinates"] != "matrix":
            current["distance_km"] = None  # recomputed from the new positions
        current.update(changes)
        return ProblemData(**current)

    def with_params(self, **changes) -> "ProblemData":
        """A copy with some global parameters changed, e.g. ``horizon_h=24``."""
        return self.replace(params=dataclasses.replace(self.params, **changes))

    def with_horizon(self, horizon_h: float) -> "ProblemData":
        """A copy with horizon ``horizon_h`` (h), everything else the same."""
        return self.with_params(horizon_h=horizon_h)

    def with_start(self, state: LiveState | None) -> "ProblemData":
        """A copy whose episodes start from the live ``state`` (None: from t = 0)."""
        return self.replace(start=state)

    def with_chargers(self, chargers: int | np.ndarray) -> "ProblemData":
        """A copy where every CS (or each CS, given an array) has that many chargers."""
        return self.replace(cs_chargers=chargers_per_cs(chargers, self.n_cs, "with_chargers"))

    def out_of_reach(self) -> list[tuple[int, int]]:
        """(BS, EV) pairs where that EV, fully charged, cannot drive from a fast CS
        to the BS and on to a fast CS: it never serves that BS (another EV does)."""
        if not self.n_bs:
            return []
        need, full = self._round_trip_kwh()
        return [(int(i), int(k)) for k, i in np.argwhere(need > full[:, None] + TOL)]

    def _round_trip_kwh(self) -> tuple[np.ndarray, np.ndarray]:
        """((n_ev, n_bs) kWh each EV needs from the nearest fast CS to each BS and on
        to a fast CS, (n_ev,) its charge ceiling beta * capacity in kWh)."""
        fast_nodes = self.n_bs + np.flatnonzero(self.cs_is_fast)
        r = self.dist_to_fast_cs_km
        round_trip = (self.distance_km[fast_nodes][:, : self.n_bs].min(axis=0)
                      + r[: self.n_bs])
        return (self.ev_consumption_kwh_per_km[:, None] * round_trip[None, :],
                self.params.beta * self.ev_capacity_kwh)

    # ------------------------------------------------------------ validation
    def _check_shapes(self) -> None:
        n_bs, n_cs, n_ev = self.n_bs, self.n_cs, self.n_ev
        expected = {
            "bs_pos": (n_bs, 2), "bs_consumption_kw": (n_bs,), "bs_initial_kwh": (n_bs,),
            "cs_pos": (n_cs, 2), "cs_chargers": (n_cs,),
            "ev_start_cs": (n_ev,), "ev_consumption_kwh_per_km": (n_ev,),
            "ev_discharge_kw": (n_ev,), "ev_initial_kwh": (n_ev,),
        }
        # (the counts come from these: a field out of step with them is the one named)
        counts = {"bs": ("bs_capacity_kwh", n_bs), "cs": ("cs_rate_kw", n_cs),
                  "ev": ("ev_capacity_kwh", n_ev)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                source, n = counts[name.split("_")[0]]
                raise InvalidInstanceError(
                    f"instance: field '{name}' has shape {getattr(self, name).shape}, "
                    f"expected {shape}: '{source}' gives {n} entries")
        for name, n in (("bs_names", n_bs), ("cs_names", n_cs), ("ev_names", n_ev)):
            names = tuple(getattr(self, name)) or ("",) * n
            if len(names) != n or not all(isinstance(x, str) for x in names):
                raise InvalidInstanceError(f"instance: field '{name}' must hold {n} strings")
            bad = next((i for i, x in enumerate(names) if _control_character(x)), None)
            if bad is not None:  # (they reached figures, schedules and reports raw)
                kind = _ENTITY_LISTS[name[:2]]
                ident = getattr(self, f"{name[:2]}_ids")[bad]
                raise InvalidInstanceError(
                    f"{kind}[{bad}] (id {ident!r}): field 'name' = {repr(names[bad])[:60]} "
                    "holds a control character (tab, line break ...); names are printable "
                    "text")
            object.__setattr__(self, name, names)
        if not isinstance(self.name, str):
            raise InvalidInstanceError(f"instance: field 'name' = {self.name!r} must be a string")
        if _control_character(self.name):
            raise InvalidInstanceError(f"instance: field 'name' = {self.name!r} holds a control "
                                       "character; names are printable text")
        for name, ids, n in (("bs_ids", self.bs_ids, n_bs), ("cs_ids", self.cs_ids, n_cs),
                             ("ev_ids", self.ev_ids, n_ev)):
            # (files name every entity by its id: ids the reader takes, and no other)
            odd = next((n for n, i in enumerate(ids) if isinstance(i, str) and i.strip()
                        and _control_character(i)), None)
            if odd is not None:
                raise InvalidInstanceError(
                    f"{_ENTITY_LISTS[name[:2]]}[{odd}] (id {ids[odd]!r}): the id holds a "
                    "control character (tab, line break ...); ids are printable text")
            bad = [i for i in ids if not isinstance(i, str) or not i.strip()]
            if bad:
                raise InvalidInstanceError(f"instance: field '{name}' holds id {bad[0]!r}; "
                                           "ids must be non-empty strings of printable "
                                           "characters, not only spaces")
            if len(ids) != n:
                raise InvalidInstanceError(
                    f"instance: field '{name}' has {len(ids)} ids for {n} entities"
                )
            if len(set(ids)) != n:
                dup = next(i for i in ids if ids.count(i) > 1)
                raise InvalidInstanceError(f"instance: field '{name}' repeats id {dup!r}")
        shared = sorted(set(self.bs_ids) & set(self.cs_ids))
        if shared:
            # plans, routes and state files name nodes by id: one id, one node
            raise InvalidInstanceError(
                f"instance: id {shared[0]!r} names both a base station and a charge station; "
                "ids must be unique across base and charge stations")
        if n_cs == 0:
            raise InvalidInstanceError("instance: no charge station (need at least one fast CS)")
        if n_ev == 0:
            raise InvalidInstanceError("instance: no EV")

    def _check_positions(self) -> None:
        names = ("lat", "lon") if self.coordinates == "latlon" else ("x", "y")
        for kind, ids, pos in (("base_stations", self.bs_ids, self.bs_pos),
                               ("charge_stations", self.cs_ids, self.cs_pos)):
            ok = np.isfinite(pos)
            if self.coordinates == "latlon":
                ok &= np.abs(pos) <= np.array([90.0, 180.0])
            elif self.coordinates == "planar":
                ok &= np.abs(pos) <= MAX_PLANAR_KM
            if ok.all():  # the common case, checked in one vectorised pass
                continue
            i, c = (int(x) for x in np.argwhere(~ok)[0])
            v = float(pos[i, c])
            what = ("must be finite" if not math.isfinite(v) else
                    f"must lie within +-{MAX_PLANAR_KM:g} km" if self.coordinates == "planar"
                    else "is out of range (latitudes lie in [-90, 90] degrees, longitudes in "
                    "[-180, 180])")
            if (self.coordinates == "latlon" and c == 0 and math.isfinite(v)
                    and abs(pos[i, 1]) <= 90.0 and abs(v) <= 180.0):
                what += f"; are lat and lon swapped? (its lon is {float(pos[i, 1])!r})"
            raise InvalidInstanceError(
                f"{kind}[{i}] (id {ids[i]!r}): field '{names[c]}' = {v!r} {what}"
            )

    def validate(self) -> None:
        """Check every rule that keeps the simulation well-defined.

        Raises :class:`InvalidInstanceError` naming entity, field and value.
        """
        p = self.params

        def check(kind, ids, arr, fname, ok, what):
            bad = np.flatnonzero(~ok(arr))
            if bad.size:
                i = int(bad[0])
                value = arr[i].item()
                if callable(what):  # (a message with the entity's own limit)
                    what = what(i)
                if isinstance(value, float) and not math.isfinite(value):
                    what = "must be finite"  # (NaN is not "below 0")
                raise InvalidInstanceError(
                    f"{kind}[{i}] (id {ids[i]!r}): field '{fname}' = {value!r} {what}"
                )

        pos = lambda a: np.isfinite(a) & (a > 0)  # noqa: E731
        nonneg = lambda a: np.isfinite(a) & (a >= 0)  # noqa: E731
        check("base_stations", self.bs_ids, self.bs_capacity_kwh, "capacity_kwh", pos, "must be > 0")
        check("base_stations", self.bs_ids, self.bs_consumption_kw, "consumption_kw", pos, "must be > 0")
        check("base_stations", self.bs_ids, self.bs_initial_kwh, "initial_kwh", nonneg, "must be >= 0")
        ceiling = p.gamma * self.bs_capacity_kwh
        check("base_stations", self.bs_ids, self.bs_initial_kwh, "initial_kwh",
              lambda a: a <= ceiling + TOL,
              lambda i: f"exceeds the fill ceiling gamma*capacity_kwh = {ceiling[i]:g} kWh "
                        f"(gamma = {p.gamma})")
        check("charge_stations", self.cs_ids, self.cs_rate_kw, "rate_kw", pos, "must be > 0")
        check("charge_stations", self.cs_ids, self.cs_chargers, "chargers", lambda a: a >= 1, "must be >= 1")
        check("charge_stations", self.cs_ids, self.cs_chargers, "chargers",
              lambda a: a <= MAX_CS_CHARGERS, f"must be <= {MAX_CS_CHARGERS} (2**53)")
        check("evs", self.ev_ids, self.ev_capacity_kwh, "capacity_kwh", pos, "must be > 0")
        check("evs", self.ev_ids, self.ev_consumption_kwh_per_km, "consumption_kwh_per_km", nonneg, "must be >= 0")
        check("evs", self.ev_ids, self.ev_discharge_kw, "discharge_kw", pos, "must be > 0")
        check("evs", self.ev_ids, self.ev_initial_kwh, "initial_kwh", nonneg, "must be >= 0")
        check("evs", self.ev_ids, self.ev_initial_kwh, "initial_kwh",
              lambda a: a <= self.ev_capacity_kwh + TOL, "exceeds the EV's capacity_kwh")
        check("evs", self.ev_ids, self.ev_start_cs, "start",
              lambda a: (a >= 0) & (a < self.n_cs), f"is not a CS index in [0, {self.n_cs})")

        # Discharging must always raise the BS battery: D_ev > C_bs (the EV cycle).
        if self.n_bs:
            k = int(np.argmin(self.ev_discharge_kw))
            i = int(np.argmax(self.bs_consumption_kw))
            if self.ev_discharge_kw[k] <= self.bs_consumption_kw[i]:
                raise InvalidInstanceError(
                    f"evs[{k}] (id {self.ev_ids[k]!r}): field 'discharge_kw' = "
                    f"{float(self.ev_discharge_kw[k])!r} must exceed the consumption_kw "
                    f"{float(self.bs_consumption_kw[i])!r} of base_stations[{i}] (id {self.bs_ids[i]!r})"
                )

        dist = self.distance_km
        n = self.n_nodes
        if dist.shape != (n, n):
            raise InvalidInstanceError(
                f"instance: field 'distance_km' has shape {dist.shape}, expected ({n}, {n}) "
                f"for {self.n_bs} base stations + {self.n_cs} charge stations"
            )
        if not np.all(np.isfinite(dist)) or np.any(dist < 0):
            a, b = np.argwhere(~(np.isfinite(dist) & (dist >= 0)))[0]
            raise InvalidInstanceError(
                f"instance: field 'distance_km' [{a}][{b}] = {float(dist[a, b])!r} "
                "must be finite and >= 0"
            )
        if np.any(np.abs(np.diag(dist)) > TOL):
            a = int(np.flatnonzero(np.abs(np.diag(dist)) > TOL)[0])
            raise InvalidInstanceError(
                f"instance: field 'distance_km' [{a}][{a}] = {float(dist[a, a])!r} must be 0"
            )

        fast = self.cs_is_fast
        if not fast.any():
            raise InvalidInstanceError(
                f"instance: no fast charge station (every rate_kw < min_fast_rate_kw = "
                f"{p.min_fast_rate_kw}); rates: {self.cs_rate_kw.tolist()}"
            )
        r = self.dist_to_fast_cs_km
        # Every EV must reach a fast CS from where it starts (visitability).
        start_nodes = self.n_bs + self.ev_start_cs
        need = self.ev_consumption_kwh_per_km * r[start_nodes]
        bad = np.flatnonzero(need > self.ev_initial_kwh + TOL)
        if bad.size:
            k = int(bad[0])
            raise InvalidInstanceError(
                f"evs[{k}] (id {self.ev_ids[k]!r}): field 'initial_kwh' = "
                f"{float(self.ev_initial_kwh[k])!r} cannot reach a fast CS from its start "
                f"{self.cs_ids[self.ev_start_cs[k]]!r} ({r[start_nodes[k]]:.3f} km, "
                f"needs {need[k]:.3f} kWh)"
            )
        # Every BS must be reachable from a fast CS by some fully charged EV that can
        # then reach a fast CS again; otherwise no EV could ever serve it. (An EV
        # that cannot serve a BS simply never finds it visitable: see out_of_reach.)
        if self.n_bs:
            need, full = self._round_trip_kwh()
            served = (need <= full[:, None] + TOL).any(axis=0)
            if not served.all():
                i = int(np.flatnonzero(~served)[0])
                k = int(np.argmin(need[:, i] - full))
                raise InvalidInstanceError(
                    f"base_stations[{i}] (id {self.bs_ids[i]!r}): out of reach of every "
                    f"fast CS for every EV: the round trip from the nearest fast CS needs "
                    f"{need[k, i]:.3f} kWh of evs[{k}] (id {self.ev_ids[k]!r}), above its "
                    f"beta*capacity_kwh = {full[k]:.3f} kWh"
                )
        if self.start_time:
            try:
                when = parse_start_time(self.start_time)
            except ValueError as exc:
                raise InvalidInstanceError(f"instance: field 'start_time' = {exc}") from None
            try:  # schedules and reports show every time to T on the wall clock
                when + datetime.timedelta(hours=self.params.horizon_h + 24)
            except OverflowError:
                raise InvalidInstanceError(
                    f"instance: field 'start_time' = {self.start_time!r}: the horizon of "
                    f"{self.params.horizon_h:g} h from then passes the year 9999") from None
        if self.start is not None:
            if not isinstance(self.start, LiveState):
                raise InvalidInstanceError(
                    f"instance: field 'start' = {self.start!r} must be a LiveState or None")
            self.start.check(self)
