"""Seeded instance generators: the paper's synthetic datasets and a
"real-like" layout.

Units everywhere: energy kWh, power kW, time h, distance km.

>>> data = generate("syn-ev12", 100, seed=0)      # 100 instances of Syn-ev12, T = 12 h
>>> data = generate("syn-th-24", 100, seed=0)     # same data as syn-th-12, T = 24 h

Determinism: instance ``i`` depends only on ``(preset, seed, i)`` (and the
overrides), never on ``n``: it is drawn from ``np.random.SeedSequence(seed,
spawn_key=(i,))``, so ``generate(p, 10, s)[:3]`` equals ``generate(p, 3, s)``.
Base stations, charge stations and EVs are drawn from three independent child
streams of that sequence, so the data depend on the preset only through its
layout (synthetic or real-like) and sizes: with the same seed, ``syn-ev6`` and
``syn-ev12`` share their base and charge stations (as the paper's Syn-ev6 and
Syn-ev12 do: their "w/o EVs" rows coincide), and ``syn-th-T`` is ``syn-ev12s``
with another horizon. Use different seeds for training, validation and
evaluation sets.
"""

from __future__ import annotations

import dataclasses
import numbers
import re
from dataclasses import dataclass

import numpy as np

from evrp_eps.problem.builder import EV_CAPACITY_KWH, EV_CONSUMPTION_KWH_PER_KM, EV_DISCHARGE_KW
from evrp_eps.problem.data import Params, ProblemData, chargers_per_cs

# ---------------------------------------------------------------- distributions
BS_CAPACITIES_KWH = np.array([2.34, 11.7, 35.1, 46.8])
"""Possible BS capacities (kWh)."""
BS_CAPACITY_WEIGHTS = np.array([6.0, 9.0, 51.0, 59.0])
"""Relative frequencies of :data:`BS_CAPACITIES_KWH`."""
BS_CONSUMPTIONS_KW = (
    np.array([0.6, 0.7]),
    np.array([1.1, 1.5, 1.7]),
    np.round(np.arange(11, 60) / 10, 1),  # 1.1, 1.2, ..., 5.9
    np.round(np.arange(11, 60) / 10, 1),
)
"""Possible BS consumptions (kW) for each capacity of :data:`BS_CAPACITIES_KWH` (uniform)."""
CS_FAST_RATE_KW = 50.0
CS_SLOW_RATE_KW = 3.0
CS_FAST_PROB = 0.8
"""Probability that a CS is fast (50 kW); otherwise it is slow (3 kW)."""
SYN_AREA_KM = 100.0
"""Synthetic positions are uniform in [0, SYN_AREA_KM]^2 km."""
REAL_LIKE_CENTER_KM = (5.0, 5.0)
"""Centre of the real-like layout (planar km)."""
REAL_LIKE_BS_RADIUS_KM = 2.5
"""Real-like BSs are uniform in the disk of this radius (km) around the centre."""
REAL_LIKE_CS_RING_KM = (3.5, 4.5)
"""Real-like CSs are uniform on this annulus (inner, outer radius, km); the
outer disk covers about 64 km^2 (the paper's real areas: 46 and 66 km^2)."""

OVERRIDES = ("chargers", *(f.name for f in dataclasses.fields(Params) if f.name != "horizon_h"))
"""Keyword overrides :func:`generate` accepts: ``chargers`` (every CS) and Params fields."""


# --------------------------------------------------------------------- presets
@dataclass(frozen=True)
class PresetSpec:
    """A parsed preset: layout and sizes."""

    name: str
    layout: str  # "synthetic" or "real-like"
    n_ev: int
    n_bs: int
    n_cs: int
    horizon_h: float = 12.0


PRESETS: tuple[str, ...] = (
    "syn-ev6", "syn-ev12", "syn-ev12s",
    "syn-th-12", "syn-th-24", "syn-th-36", "syn-th-48",
    "syn-bs-25", "syn-bs-50", "syn-bs-75", "syn-bs-100",
    "syn-ev-6", "syn-ev-12", "syn-ev-18", "syn-ev-24",
    "real-like-ev6", "real-like-ev12",
)
"""The paper's datasets. ``syn-bs-N`` and ``syn-ev-N`` accept any N >= 1,
``syn-th-T`` any T >= 1 (hours)."""
PRESET_PATTERNS: tuple[str, ...] = ("syn-bs-<N>", "syn-ev-<N>", "syn-th-<T>", "syn-bs<N>-ev<M>")

_FIXED = {
    "syn-ev6": ("synthetic", 6, 50, 12),
    "syn-ev12": ("synthetic", 12, 50, 12),
    "syn-ev12s": ("synthetic", 12, 25, 12),
    "real-like-ev6": ("real-like", 6, 33, 62),
    "real-like-ev12": ("real-like", 12, 46, 117),
}


def preset_names() -> list[str]:
    """Names for help texts: the fixed presets, then the parametrised patterns."""
    return [*PRESETS, *PRESET_PATTERNS]


def parse_preset(preset: str) -> PresetSpec:
    """Sizes and layout of a preset (case-insensitive); ValueError if unknown."""
    name = str(preset).strip().lower()
    if name in _FIXED:
        layout, n_ev, n_bs, n_cs = _FIXED[name]
        return PresetSpec(name, layout, n_ev, n_bs, n_cs)
    m = re.fullmatch(r"syn-(th|bs|ev)-(\d+)", name)
    if m and int(m.group(2)) >= 1:
        kind, n = m.group(1), int(m.group(2))
        name = f"syn-{kind}-{n}"
        if kind == "th":
            return PresetSpec(name, "synthetic", 12, 25, 12, horizon_h=float(n))
        if kind == "bs":
            return PresetSpec(name, "synthetic", 12, n, 12)
        return PresetSpec(name, "synthetic", n, 50, n)
    m = re.fullmatch(r"syn-bs(\d+)-ev(\d+)", name)
    if m and int(m.group(1)) >= 1 and int(m.group(2)) >= 1:
        # any size: N BSs, M EVs and (as in syn-ev-<M>) M CSs
        n_bs, n_ev = int(m.group(1)), int(m.group(2))
        return PresetSpec(f"syn-bs{n_bs}-ev{n_ev}", "synthetic", n_ev, n_bs, n_ev)
    raise ValueError(
        f"unknown preset {preset!r}; valid presets: {', '.join(preset_names())} (N, M, T >= 1)"
    )


# ------------------------------------------------------------------- sampling
def _base_stations(rng: np.random.Generator, n: int, layout: str, gamma: float):
    """Positions (n, 2) km, capacity (kWh), consumption (kW), initial battery (kWh)."""
    if layout == "synthetic":
        pos = rng.uniform(0.0, SYN_AREA_KM, size=(n, 2))
    else:
        pos = _annulus(rng, n, 0.0, REAL_LIKE_BS_RADIUS_KM)
    kind = rng.choice(len(BS_CAPACITIES_KWH), size=n, p=BS_CAPACITY_WEIGHTS / BS_CAPACITY_WEIGHTS.sum())
    capacity = BS_CAPACITIES_KWH[kind]
    u = rng.random(n)
    consumption = np.empty(n)
    for c, values in enumerate(BS_CONSUMPTIONS_KW):
        sel = kind == c
        consumption[sel] = values[np.minimum((u[sel] * len(values)).astype(np.int64), len(values) - 1)]
    frac = rng.uniform(0.5, 1.0, size=n)
    if layout == "synthetic":
        initial = frac * (gamma * capacity)
    else:  # the paper: real initial batteries are at 80 % (= gamma) of capacity
        initial = gamma * capacity
    return pos, capacity, consumption, initial


def _charge_stations(rng: np.random.Generator, n: int, layout: str):
    """Positions (n, 2) km and charge rates (kW); at least max(1, n // 2) are fast."""
    if layout == "synthetic":
        pos = rng.uniform(0.0, SYN_AREA_KM, size=(n, 2))
    else:
        pos = _annulus(rng, n, *REAL_LIKE_CS_RING_KM)
    rate = np.where(rng.random(n) < CS_FAST_PROB, CS_FAST_RATE_KW, CS_SLOW_RATE_KW)
    # at least floor(n/2) fast CSs, as the paper draws them; at least one, else an
    # instance with one CS may have no fast CS
    need = max(1, n // 2)
    if np.count_nonzero(rate == CS_FAST_RATE_KW) < need:
        rate[rng.choice(n, size=need, replace=False)] = CS_FAST_RATE_KW
    return pos, rate


def _annulus(rng: np.random.Generator, n: int, r_in: float, r_out: float) -> np.ndarray:
    """n points uniform (by area) on an annulus around REAL_LIKE_CENTER_KM."""
    radius = np.sqrt(rng.uniform(r_in**2, r_out**2, size=n))
    theta = rng.uniform(0.0, 2 * np.pi, size=n)
    return np.column_stack([REAL_LIKE_CENTER_KM[0] + radius * np.cos(theta),
                            REAL_LIKE_CENTER_KM[1] + radius * np.sin(theta)])


MAX_SEED = 2**32 - 1
"""Largest seed: of the generators (``generate --seed``, a dataset's ``PRESET:N:SEED``)
and of every solver (numpy's seeds are 32-bit; CP-TSN folds seeds from 2**31 up onto
CP-SAT's signed 32-bit seed, so ``s`` and ``s + 2**31`` seed it alike)."""


def generate_instance(preset: str, seed: int = 0, index: int = 0,
                      horizon_h: float | None = None, **overrides) -> ProblemData:
    """Instance ``index`` of ``preset`` for ``seed`` (see :func:`generate`)."""
    for name, value in (("seed", seed), ("index", index)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
                or value < 0:
            raise ValueError(f"generate: {name} = {value!r} must be an integer >= 0")
    if seed > MAX_SEED:  # (as on the command line and in a dataset's PRESET:N:SEED)
        raise ValueError(f"generate: seed = {seed!r} must lie in [0, {MAX_SEED}]")
    spec = parse_preset(preset)
    unknown = sorted(set(overrides) - set(OVERRIDES))
    if unknown:
        raise ValueError(f"unknown override {unknown[0]!r}; valid overrides: {', '.join(OVERRIDES)}")
    chargers = chargers_per_cs(overrides.pop("chargers", 1), spec.n_cs, "generate")
    params = Params(**{"horizon_h": spec.horizon_h if horizon_h is None else horizon_h, **overrides})

    bs_seq, cs_seq, ev_seq = np.random.SeedSequence(seed, spawn_key=(index,)).spawn(3)
    bs_pos, bs_cap, bs_cons, bs_init = _base_stations(
        np.random.default_rng(bs_seq), spec.n_bs, spec.layout, params.gamma)
    cs_pos, cs_rate = _charge_stations(np.random.default_rng(cs_seq), spec.n_cs, spec.layout)
    ev_start = np.random.default_rng(ev_seq).integers(0, spec.n_cs, size=spec.n_ev)
    ones = np.ones(spec.n_ev)
    return ProblemData(
        bs_pos=bs_pos, bs_capacity_kwh=bs_cap, bs_consumption_kw=bs_cons, bs_initial_kwh=bs_init,
        cs_pos=cs_pos, cs_rate_kw=cs_rate,
        cs_chargers=chargers,
        ev_start_cs=ev_start, ev_capacity_kwh=EV_CAPACITY_KWH * ones,
        ev_consumption_kwh_per_km=EV_CONSUMPTION_KWH_PER_KM * ones,
        ev_discharge_kw=EV_DISCHARGE_KW * ones,
        ev_initial_kwh=params.beta * EV_CAPACITY_KWH * ones,
        params=params, coordinates="planar", name=f"{spec.name}/seed{seed}/{index}",
    )


def generate(preset: str, n: int, seed: int = 0, horizon_h: float | None = None,
             first: int = 0, **overrides) -> list[ProblemData]:
    """``n`` validated instances of ``preset``, indices ``first ..
    first+n-1``.

    ``horizon_h`` (h) defaults to 12, or to T for ``syn-th-T``. ``overrides``:
    ``chargers=k`` gives every CS k chargers; any :class:`Params` field (e.g.
    ``alpha=50``, ``gamma=0.9``) sets that parameter, and generation uses it
    (BS initial battery from gamma, EV initial battery beta*Q_ev). Unknown
    presets or overrides raise ValueError. Instances are named
    ``"<preset>/seed<seed>/<index>"``.
    """
    for name, value in (("n", n), ("first", first)):  # (as seed and index, below)
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
                or value < 0:
            raise ValueError(f"generate: {name} = {value!r} must be an integer >= 0")
    return [generate_instance(preset, seed, i, horizon_h, **overrides)
            for i in range(first, first + n)]


__all__ = [
    "MAX_SEED", "PRESETS", "PRESET_PATTERNS", "OVERRIDES", "PresetSpec", "preset_names",
    "parse_preset",
    "generate", "generate_instance",
]
