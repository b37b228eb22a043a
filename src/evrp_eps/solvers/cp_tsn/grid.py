"""The time grid and the integer scaling of the CP-TSN model, in one place.

CP-SAT works on integers, so every quantity of the model is an integer count of
a fixed unit:

* energy (EV and BS batteries, discharge, charge, travel energy) in units of
  :attr:`Scaling.energy_kwh` (default 0.01 kWh);
* power in the ratio ``D_ev / (D_ev - C_bs)`` (how much an EV gives while a BS
  fills up) in units of :attr:`Scaling.power_kw` (default 0.01 kW);
* the objective in units of :attr:`Scaling.objective` (default 1e-7 of the simulator's
  obj), so that the smallest term, one energy unit of BS deficit on a large
  instance, still has a coefficient in the hundreds.

Constants are rounded so that the model errs on the safe side: energy an EV
needs (travel, reserve, discharge floor) is rounded up, energy it receives or
may give is rounded down. The rounding error is then at most one energy unit
per term, far below the grid's own error (see ``docs/cp-tsn.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evrp_eps.problem.tolerance import TOL


@dataclass(frozen=True)
class Scaling:
    """Units of the integers in the CP model."""

    energy_kwh: float = 0.01
    power_kw: float = 0.01
    objective: float = 1e-7

    def __post_init__(self) -> None:
        for name in ("energy_kwh", "power_kw", "objective"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"Scaling: field '{name}' = {value!r} must be a number > 0")

    def energy_up(self, kwh: float) -> int:
        """kWh -> energy units, rounded up (a need)."""
        return int(math.ceil(kwh / self.energy_kwh - TOL))

    def energy_down(self, kwh: float) -> int:
        """kWh -> energy units, rounded down (a supply)."""
        return int(math.floor(kwh / self.energy_kwh + TOL))

    def energy_near(self, kwh: float) -> int:
        """kWh -> energy units, rounded to nearest (a state such as an initial battery)."""
        return int(round(kwh / self.energy_kwh))

    def power(self, kw: float) -> int:
        return max(1, int(round(kw / self.power_kw)))

    def objective_coef(self, value: float) -> int:
        """An objective coefficient (in obj units) -> integer."""
        return int(round(value / self.objective))


@dataclass(frozen=True)
class TimeGrid:
    """Time steps of length ``resolution_h`` covering [0, T].

    Step ``s`` spans ``[s * resolution_h, min((s+1) * resolution_h, T)]``;
    boundary ``s`` is its start. The last step is shorter when T is not a
    multiple of the resolution.
    """

    resolution_h: float
    horizon_h: float
    rounding: str = "nearest"
    """How move durations (clean-up + drive + prepare) snap to the grid: 'up'
    (never shorter than in the simulator) or 'nearest' (as long on average,
    which offsets the time lost waiting for the boundary after each work)."""

    def __post_init__(self) -> None:
        r = self.resolution_h
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise ValueError(f"cp-tsn: resolution_h = {r!r} must be a number > 0 (h)")
        if self.rounding not in ("up", "nearest"):
            raise ValueError(f"cp-tsn: rounding = {self.rounding!r} must be 'up' or 'nearest'")
        if self.n_steps > 100_000:
            raise ValueError(f"cp-tsn: resolution_h = {r!r} gives {self.n_steps} steps over "
                             f"T = {self.horizon_h:g} h; choose a coarser resolution")

    @property
    def n_steps(self) -> int:
        return max(1, int(math.ceil(self.horizon_h / self.resolution_h - TOL)))

    @property
    def step_h(self) -> np.ndarray:
        """(n_steps,) length of each step (h)."""
        starts = self.resolution_h * np.arange(self.n_steps)
        return np.minimum(self.resolution_h, self.horizon_h - starts)

    def time_h(self, boundary: int) -> float:
        """Time (h) of a step boundary."""
        return min(boundary * self.resolution_h, self.horizon_h)

    def steps_for(self, hours: float) -> int:
        """Whole steps needed to fit ``hours`` (rounded up, at least 1)."""
        return max(1, int(math.ceil(hours / self.resolution_h - TOL)))

    def stay_threshold(self, step_units: int) -> int:
        """Work (energy units) still to do at a step's start for which the EV also
        stays the next step: more than the step holds, so that it leaves at the
        first boundary after its work ends (as the simulator's EV, which cannot
        leave before)."""
        return step_units + 1

    def move_steps(self, hours: float) -> int:
        """Steps a move of ``hours`` takes on the grid (see :attr:`rounding`), at least 1."""
        if self.rounding == "up":
            return self.steps_for(hours)
        return max(1, int(math.floor(hours / self.resolution_h + 0.5)))
