"""Per-instance and per-solver metrics of an evaluation, and how to print them.

The numbers are the simulator's :class:`~evrp_eps.solvers.Metrics` (``dist`` km
per EV, time-averaged ``down``, ``obj``); a solver's row holds their means over
the instances and the total wall-clock time. The formatting helpers write them the
way the published results tables do: ``dist`` as whole km, ``down`` and ``obj``
with three significant digits, times as ``0.8s`` / ``51s`` / ``1m 12s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from evrp_eps.solvers.base import Metrics

NOOP_LABEL = "w/o EVs"
"""How the ``noop`` solver (EVs never leave) is labelled in tables."""


# ------------------------------------------------------------------ formatting
def format_duration(seconds: float) -> str:
    """A wall-clock time the way tables show it.

    ``0.0004 -> '0.4ms'``, ``0.83 -> '0.8s'``, ``51.2 -> '51s'``, ``72 -> '1m 12s'``,
    ``3725 -> '1h 02m'``.
    """
    s = float(seconds)
    if not math.isfinite(s) or s < 0:
        return str(s)
    if s < 0.0995:
        ms = s * 1000
        return f"{ms:.1f}ms" if ms < 9.95 else f"{round(ms)}ms"
    if s < 9.95:
        return f"{s:.1f}s"
    whole = round(s)
    if whole < 60:
        return f"{whole}s"
    if whole < 3600:
        return f"{whole // 60}m {whole % 60}s"
    minutes = round(s / 60)
    return f"{minutes // 60}h {minutes % 60:02d}m"


def format_sig(x: float, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits, keeping trailing zeros and never
    using an exponent: ``6.6327 -> '6.63'``, ``20.0 -> '20.0'``, ``1234.5 -> '1235'``."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    decimals = max(digits - 1 - math.floor(math.log10(abs(x))), 0)
    rounded = round(x, decimals)
    if rounded != 0:  # 9.996 rounds to 10.0: one decimal fewer
        decimals = max(digits - 1 - math.floor(math.log10(abs(rounded))), 0)
    return f"{x:.{decimals}f}"


def format_km(x: float) -> str:
    """A distance as whole km (``164.37 -> '164'``)."""
    x = float(x)
    return f"{round(x):d}" if math.isfinite(x) else str(x)


# --------------------------------------------------------------------- records
@dataclass(frozen=True)
class InstanceMetrics:
    """What one solver reached on one instance: the simulator's :class:`Metrics`
    and the solver's time."""

    solver: str
    """Solver label, as the solver reports it (e.g. ``'random:12800'``)."""
    index: int
    """Position of the instance in the dataset."""
    instance: str
    """Instance name."""
    metrics: Metrics
    time_s: float
    """The solver's seconds for this instance (a batched solver's time is split evenly)."""

    def to_dict(self) -> dict:
        """Flat: solver, index, instance, dist_km, down, obj, time_s."""
        return {"solver": self.solver, "index": self.index, "instance": self.instance,
                **self.metrics.to_dict(), "time_s": self.time_s}


@dataclass(frozen=True)
class SolverSummary:
    """One row of the table: the mean metrics over the instances and the total time."""

    solver: str
    instances: int
    metrics: Metrics
    """Means over the instances (obj is linear, so the mean obj is the obj of the means)."""
    time_s: float
    """Total wall-clock seconds for all instances."""

    @property
    def label(self) -> str:
        """Row label for tables: ``w/o EVs`` for ``noop``, else the solver."""
        return NOOP_LABEL if self.solver == "noop" else self.solver

    def to_dict(self) -> dict:
        """Flat: solver, instances, dist_km, down, obj, time_s, label."""
        return {"solver": self.solver, "instances": self.instances, **self.metrics.to_dict(),
                "time_s": self.time_s, "label": self.label}


def summarize(solver: str, rows: Sequence[InstanceMetrics], time_s: float) -> SolverSummary:
    """The table row of one solver from its per-instance metrics."""
    if not rows:
        raise ValueError(f"solver {solver!r}: no instance to summarize")
    n = len(rows)
    return SolverSummary(
        solver=solver, instances=n,
        metrics=Metrics(dist_km=math.fsum(r.metrics.dist_km for r in rows) / n,
                        down=math.fsum(r.metrics.down for r in rows) / n,
                        obj=math.fsum(r.metrics.obj for r in rows) / n),
        time_s=float(time_s),
    )


__all__ = [
    "NOOP_LABEL", "InstanceMetrics", "SolverSummary", "format_duration", "format_km",
    "format_sig", "summarize",
]
