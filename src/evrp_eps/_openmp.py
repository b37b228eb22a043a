"""How OpenMP threads wait for work, settled before anything loads OpenMP.

The simulator's parallel loops (numba's OpenMP layer) and torch share one OpenMP
runtime, which reads ``OMP_WAIT_POLICY`` once, when it loads. By default its idle
threads spin: a little faster on a quiet machine, several times slower on a busy
one, where the spinning threads spend the process's share of the cores while the
thread with the work waits for its turn (on 2 cores beside 3 busy processes, a
500-iteration search took 15.4 s spinning and 4.6 s passive, against 1.65 and
1.76 s quiet: ``python benchmarks/omp_wait.py``). So the package makes them wait
passively, unless the user set the variable; ``evrp-eps train``, a long job
where spinning pays, sets ``active`` instead (see :func:`prefer_spinning`)."""

from __future__ import annotations

import os
import sys

DEFAULTED = "OMP_WAIT_POLICY" not in os.environ
"""True when the user left ``OMP_WAIT_POLICY`` unset and the package chose it."""

if DEFAULTED:
    os.environ["OMP_WAIT_POLICY"] = "passive"


def prefer_spinning() -> bool:
    """Let OpenMP threads spin while waiting, for a long job on a machine kept
    for it, where that is faster (training: 10.5 s against 11.4 s passive on a
    short run). Effective only if the user did not set ``OMP_WAIT_POLICY`` and
    no OpenMP runtime is loaded yet (torch not imported, no parallel loop run);
    returns whether it took effect."""
    if not DEFAULTED or "torch" in sys.modules or _numba_threads_launched():
        return False
    os.environ["OMP_WAIT_POLICY"] = "active"
    return True


def _numba_threads_launched() -> bool:
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return bool(parallel is not None and getattr(parallel, "_is_initialized", False))
