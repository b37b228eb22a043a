"""A thin builder for :class:`ProblemData`, for hand-made instances."""

from __future__ import annotations

import numbers

import numpy as np

from evrp_eps.problem.data import CoordinateKind, InvalidInstanceError, Params, ProblemData

# Per-EV defaults: Nissan Leaf e+ (the paper's EV).
EV_CAPACITY_KWH = 60.0
EV_CONSUMPTION_KWH_PER_KM = 0.161
EV_DISCHARGE_KW = 10.0


class Builder:
    """Collects stations and EVs, then builds a validated :class:`ProblemData`.

    >>> b = Builder()
    >>> cs = b.add_charge_station(0, 0, rate_kw=50)
    >>> bs = b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5)
    >>> ev = b.add_ev(start_cs=cs)
    >>> data = b.build()
    """

    def __init__(self, params: Params | None = None, coordinates: CoordinateKind = "planar",
                 name: str = ""):
        if params is not None and not isinstance(params, Params):
            raise TypeError(f"builder: params = {params!r:.60} must be a Params, e.g. "
                            "Params(horizon_h=5)")
        self.params = params or Params()
        self.coordinates = coordinates
        self.name = name
        self._bs: list[tuple] = []
        self._cs: list[tuple] = []
        self._ev: list[tuple] = []
        self.distance_km: np.ndarray | None = None

    def add_base_station(self, x: float, y: float, *, capacity_kwh: float,
                         consumption_kw: float, initial_kwh: float | None = None,
                         id: str | None = None, name: str = "") -> int:
        """Add a BS at (x, y) (km, or lat/lon degrees; with ``coordinates="matrix"`` the
        instance has no positions, and x, y are not kept); returns its BS index.
        ``name`` is what maps and schedules show (default: the id).

        ``initial_kwh`` defaults to the fill ceiling ``gamma * capacity_kwh``."""
        where = f"builder: base station {len(self._bs)}"
        x, y, capacity_kwh, consumption_kw = (_real(where, f, v) for f, v in (
            ("x", x), ("y", y), ("capacity_kwh", capacity_kwh), ("consumption_kw", consumption_kw)))
        if initial_kwh is None:
            initial_kwh = self.params.gamma * capacity_kwh
        initial_kwh = _real(where, "initial_kwh", initial_kwh)
        self._bs.append((x, y, capacity_kwh, consumption_kw, initial_kwh, id or f"bs{len(self._bs)}",
                         name))
        return len(self._bs) - 1

    def add_charge_station(self, x: float, y: float, *, rate_kw: float, chargers: int = 1,
                           id: str | None = None, name: str = "") -> int:
        """Add a CS; returns its CS index (not its node index)."""
        where = f"builder: charge station {len(self._cs)}"
        x, y, rate_kw = (_real(where, f, v) for f, v in (("x", x), ("y", y), ("rate_kw", rate_kw)))
        chargers = _whole(where, "chargers", chargers)
        self._cs.append((x, y, rate_kw, chargers, id or f"cs{len(self._cs)}", name))
        return len(self._cs) - 1

    def add_ev(self, start_cs: int, *, capacity_kwh: float = EV_CAPACITY_KWH,
               consumption_kwh_per_km: float = EV_CONSUMPTION_KWH_PER_KM,
               discharge_kw: float = EV_DISCHARGE_KW, initial_kwh: float | None = None,
               id: str | None = None, name: str = "") -> int:
        """Add an EV at CS index ``start_cs``; ``initial_kwh`` defaults to
        ``beta * capacity_kwh``. Returns its EV index."""
        where = f"builder: EV {len(self._ev)}"
        start_cs = _whole(where, "start_cs", start_cs)
        capacity_kwh, consumption_kwh_per_km, discharge_kw = (_real(where, f, v) for f, v in (
            ("capacity_kwh", capacity_kwh), ("consumption_kwh_per_km", consumption_kwh_per_km),
            ("discharge_kw", discharge_kw)))
        if initial_kwh is None:
            initial_kwh = self.params.beta * capacity_kwh
        initial_kwh = _real(where, "initial_kwh", initial_kwh)
        self._ev.append((start_cs, capacity_kwh, consumption_kwh_per_km, discharge_kw,
                         initial_kwh, id or f"ev{len(self._ev)}", name))
        return len(self._ev) - 1

    def set_distance_matrix(self, distance_km) -> None:
        """Use road distances (km) over all nodes, BSs first, then CSs."""
        self.distance_km = np.asarray(distance_km, dtype=float)

    def build(self) -> ProblemData:
        """The instance added so far, validated: InvalidInstanceError (a ValueError)
        naming the bad field otherwise."""
        bs = list(zip(*self._bs)) or [()] * 7
        cs = list(zip(*self._cs)) or [()] * 6
        ev = list(zip(*self._ev)) or [()] * 7
        return ProblemData(
            bs_pos=np.column_stack([bs[0], bs[1]]) if self._bs else np.zeros((0, 2)),
            bs_capacity_kwh=bs[2], bs_consumption_kw=bs[3], bs_initial_kwh=bs[4],
            cs_pos=np.column_stack([cs[0], cs[1]]) if self._cs else np.zeros((0, 2)),
            cs_rate_kw=cs[2], cs_chargers=np.asarray(cs[3], dtype=np.int64),
            ev_start_cs=np.asarray(ev[0], dtype=np.int64), ev_capacity_kwh=ev[1],
            ev_consumption_kwh_per_km=ev[2], ev_discharge_kw=ev[3], ev_initial_kwh=ev[4],
            params=self.params, coordinates=self.coordinates, distance_km=self.distance_km,
            bs_ids=tuple(bs[5]), cs_ids=tuple(cs[4]), ev_ids=tuple(ev[5]), name=self.name,
            bs_names=tuple(bs[6]), cs_names=tuple(cs[5]), ev_names=tuple(ev[6]),
        )


def _real(where: str, field: str, value) -> float:
    """``value`` as a float, if it is a number (a bool is not: True is no capacity)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InvalidInstanceError(f"{where}: {field} = {value!r} must be a number")
    return float(value)


def _whole(where: str, field: str, value) -> int:
    """``value`` as an int, if it is a whole number (1.5 chargers is not 1)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InvalidInstanceError(f"{where}: {field} = {value!r} must be a whole number")
    return int(value)
