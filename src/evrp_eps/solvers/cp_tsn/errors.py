"""CP-TSN's error and warning (importable without loading OR-Tools)."""


class NoSolutionError(RuntimeError):
    """CP-SAT found no plan for a sub-problem within the time limit."""


class TimeLimitWarning(UserWarning):
    """CP-SAT stopped at the time limit before proving its plan optimal."""
