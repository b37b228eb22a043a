"""Stopping criteria: when a solver that can go on (sampling, search) should stop.

A criterion is a small frozen value, so one can be handed to many solvers and
instances: every solve starts its own :class:`Progress`, which holds the clock
and the counts. Criteria combine with ``|`` (stop at whichever comes first)::

    stop = MaxRuntime(30) | NoImprovement(5000)

What one *iteration* is depends on the solver: for ``Random`` and RL sampling it
is one sampled episode. Solvers that construct one plan and are done (Greed,
Saving, RL greedy) take no criterion; CP-TSN reads only the time part.

Inside :func:`stop_on_interrupt` (what ``evrp-eps solve`` runs in), the first
Ctrl-C asks every solve that checks its criterion to stop at its next check and
return its best plan so far, whatever the criterion; a second Ctrl-C aborts.
"""

from __future__ import annotations

import math
import numbers
import signal
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np


class StoppingCriterion(ABC):
    """Base of the criteria; ``a | b`` stops at whichever of them comes first."""

    @abstractmethod
    def reached(self, progress: "Progress") -> bool:
        """Whether to stop now."""

    def time_left_s(self, elapsed_s: float) -> float:
        """Seconds left before the criterion stops the solve (inf: no time limit)."""
        return math.inf

    def iterations_left(self, progress: "Progress") -> float:
        """Iterations left before the criterion stops the solve (inf: no such limit)."""
        return math.inf

    def after(self, elapsed_s: float) -> "StoppingCriterion":
        """The criterion for a solve that starts ``elapsed_s`` seconds into this
        one (another process picking up the work): time limits shortened by that."""
        return self

    def __or__(self, other: "StoppingCriterion") -> "AnyOf":
        if not isinstance(other, StoppingCriterion):
            return NotImplemented
        return AnyOf(self, other)


def _check_count(owner: str, value) -> int:
    """``value`` as an int >= 1 (numpy's integers too), else ValueError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
            or value < 1:
        raise ValueError(f"{owner}: {value!r} must be an integer >= 1")
    return int(value)


@dataclass(frozen=True)
class MaxRuntime(StoppingCriterion):
    """Stop once ``seconds`` of wall-clock time have passed since the solve began.

    Wall-clock limits make results depend on the machine: use
    :class:`MaxIterations` where a result must be reproducible."""

    seconds: float

    def __post_init__(self):
        if isinstance(self.seconds, (bool, np.bool_)) or not isinstance(self.seconds,
                                                                         numbers.Real) \
                or not self.seconds > 0 or not math.isfinite(self.seconds):
            infinite = isinstance(self.seconds, numbers.Real) and math.isinf(self.seconds)
            raise ValueError(f"MaxRuntime: seconds = {self.seconds!r} must be a "
                             + ("finite number (for no time limit, give no criterion)"
                                if infinite else "number > 0"))
        object.__setattr__(self, "seconds", float(self.seconds))

    def reached(self, progress: "Progress") -> bool:
        return progress.elapsed_s >= self.seconds

    def time_left_s(self, elapsed_s: float) -> float:
        return max(0.0, self.seconds - elapsed_s)

    def after(self, elapsed_s: float) -> "MaxRuntime":
        # (a limit already passed leaves a token microsecond: seconds must be > 0)
        return MaxRuntime(max(self.seconds - max(elapsed_s, 0.0), 1e-6))


@dataclass(frozen=True)
class MaxIterations(StoppingCriterion):
    """Stop after ``iterations`` iterations (for sampling solvers: sampled episodes).

    Reproducible: the same seed and limit give the same plan on any machine."""

    iterations: int

    def __post_init__(self):
        object.__setattr__(self, "iterations",
                           _check_count("MaxIterations: iterations", self.iterations))

    def reached(self, progress: "Progress") -> bool:
        return progress.iterations >= self.iterations

    def iterations_left(self, progress: "Progress") -> float:
        return max(0, self.iterations - progress.iterations)


@dataclass(frozen=True)
class NoImprovement(StoppingCriterion):
    """Stop once ``iterations`` iterations in a row have not improved the best obj.

    Solvers check it between their chunks of work, so a solve may run up to
    one chunk past it."""

    iterations: int

    def __post_init__(self):
        object.__setattr__(self, "iterations",
                           _check_count("NoImprovement: iterations", self.iterations))

    def reached(self, progress: "Progress") -> bool:
        return progress.iterations - progress.best_iteration >= self.iterations


@dataclass(frozen=True, init=False)
class AnyOf(StoppingCriterion):
    """Stop as soon as any of ``criteria`` says so (what ``a | b`` builds)."""

    criteria: tuple[StoppingCriterion, ...]

    def __init__(self, *criteria: StoppingCriterion):
        flat: list[StoppingCriterion] = []
        for c in criteria:
            if not isinstance(c, StoppingCriterion):
                raise TypeError(f"AnyOf: {c!r} is not a stopping criterion")
            flat.extend(c.criteria if isinstance(c, AnyOf) else (c,))
        if not flat:
            raise ValueError("AnyOf: give at least one criterion")
        object.__setattr__(self, "criteria", tuple(flat))

    def reached(self, progress: "Progress") -> bool:
        return any(c.reached(progress) for c in self.criteria)

    def time_left_s(self, elapsed_s: float) -> float:
        return min(c.time_left_s(elapsed_s) for c in self.criteria)

    def iterations_left(self, progress: "Progress") -> float:
        return min(c.iterations_left(progress) for c in self.criteria)

    def after(self, elapsed_s: float) -> "AnyOf":
        return AnyOf(*(c.after(elapsed_s) for c in self.criteria))


PROBE_DIVISOR = 16
"""Under a time limit, the first chunk of work is this many times smaller than
a full one: it measures the pace that sizes the chunks after it."""


class Progress:
    """The running state of one solve against its criterion: clock, iterations, best.

    Solvers create one when they start on an instance, report work with
    :meth:`advance` and new bests with :meth:`improve`, and ask
    :meth:`should_stop` between chunks of work.
    """

    def __init__(self, stop: StoppingCriterion | None = None):
        if stop is not None and not isinstance(stop, StoppingCriterion):
            raise TypeError(f"stop = {stop!r} is not a stopping criterion "
                            "(MaxRuntime, MaxIterations, NoImprovement or a | of them)")
        self.stop = stop
        self._start = time.perf_counter()
        self.iterations = 0
        """Iterations done so far."""
        self.best_obj = math.inf
        self.best_iteration = 0
        """Iterations done when the best so far was found (its index + 1)."""
        self.best_found_s = 0.0
        """Seconds into the solve at which the best so far was found."""

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self._start

    def advance(self, iterations: int) -> None:
        self.iterations += int(iterations)

    def improve(self, obj: float, iteration: int) -> bool:
        """Record ``obj`` found at 0-based ``iteration``; True if it is a new best.
        ``iteration = -1``: found before the first iteration (a construction), so
        that :class:`NoImprovement` counts every iteration after it."""
        if obj < self.best_obj:
            self.best_obj = float(obj)
            self.best_iteration = int(iteration) + 1
            self.best_found_s = self.elapsed_s
            return True
        return False

    def should_stop(self) -> bool:
        return interrupt_requested() or (self.stop is not None and self.stop.reached(self))

    def time_left_s(self) -> float:
        return math.inf if self.stop is None else self.stop.time_left_s(self.elapsed_s)

    def stop_reason(self) -> str:
        """Why a solve ended before its own count: ``'interrupt'`` (a Ctrl-C, see
        :func:`stop_on_interrupt`) or ``'stop'`` (its criterion)."""
        return "interrupt" if interrupt_requested() else "stop"

    def next_chunk(self, size: int, probe: int | None = None) -> int:
        """Iterations to do next, at most ``size``: 0 once the criterion is met;
        no more than its iteration limit leaves; and, under a time limit, no more
        than fit in the time left at the pace so far (at least 1), so that a
        solve ends close to its limit instead of up to a whole chunk past it.
        Under a time limit the first chunk, before any pace is known, is cut to
        ``size // PROBE_DIVISOR`` (at least 1): a whole first chunk of RL
        samples took 1.8 s, so a 0.2 s limit ran nine times too long. ``probe`` sets
        that first chunk instead (at most ``size``), for work whose items are known to
        be slow (one RL sample of 2,000 BSs takes seconds)."""
        if self.should_stop():
            return 0
        n = min(size, self.iterations_left())
        left = self.time_left_s()
        if math.isfinite(left):
            if self.iterations > 0:
                pace_s = self.elapsed_s / self.iterations
                n = min(n, max(1, int(left / pace_s)))
            else:
                n = min(n, max(1, size // PROBE_DIVISOR if probe is None else probe))
        return int(max(n, 0))

    def iterations_left(self) -> float:
        return math.inf if self.stop is None else self.stop.iterations_left(self)


# ------------------------------------------------------------------ Ctrl-C
_requests: list = []
"""Events that a first Ctrl-C inside :func:`stop_on_interrupt` sets: this
process's own, and those shared with worker processes (:func:`share_request`)."""


def interrupt_requested() -> bool:
    """Whether a Ctrl-C has asked the solves in progress to stop (see
    :func:`stop_on_interrupt`); every :class:`Progress` stops on it."""
    return any(r.is_set() for r in _requests)


@contextmanager
def stop_on_interrupt(notice: Callable[[], None] | None = None) -> Iterator[None]:
    """Within this block, the first Ctrl-C (SIGINT) does not abort: every solve that
    checks a criterion (sampling, search) stops at its next check and returns the
    best plan found so far (CP-TSN: its models stop at their best plans), and
    ``notice()`` is called (to tell the user); a second Ctrl-C raises
    :class:`KeyboardInterrupt` as usual. Solvers that build one plan finish it. Outside the main
    thread (where signals cannot be caught) the block changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    own = threading.Event()

    def on_sigint(signum, frame):
        if own.is_set():
            raise KeyboardInterrupt
        for request in list(_requests):
            request.set()
        if notice is not None:
            notice()

    _requests.append(own)
    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _requests.remove(own)


def share_request(request) -> None:
    """Inside :func:`stop_on_interrupt`, have a first Ctrl-C set ``request`` too (an
    event that worker processes stop on, :func:`listen_for_request`), at once if one
    was pressed already; give it back with :func:`release_request`. Outside the
    block nothing changes: a Ctrl-C then raises :class:`KeyboardInterrupt` here, and
    the caller sets ``request`` itself to stop the workers."""
    if not _requests or request in _requests:
        return
    if interrupt_requested():
        request.set()
    _requests.append(request)


def release_request(request) -> None:
    """Stop setting ``request`` (see :func:`share_request`) on Ctrl-C."""
    if request is not None and request in _requests:
        _requests.remove(request)


def listen_for_request(request) -> None:
    """In a worker process: stop on ``request`` (see :func:`share_request`)
    instead of on Ctrl-C, which the parent process turns into that request."""
    if request is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _requests.append(request)


STOP_REASONS = {"stop": "its stopping criterion", "interrupt": "Ctrl-C",
                "samples": "its sample count", "iterations": "its iteration count"}
"""The words a summary uses for each ``stopped_by`` value of a solver's stats."""


def stop_reason_text(stopped_by: str) -> str:
    """``stopped_by`` (e.g. 'stop') in a summary's words ('its stopping criterion')."""
    return STOP_REASONS.get(stopped_by, stopped_by)


__all__ = ["AnyOf", "MaxIterations", "MaxRuntime", "NoImprovement", "Progress",
           "StoppingCriterion", "interrupt_requested", "stop_on_interrupt"]
