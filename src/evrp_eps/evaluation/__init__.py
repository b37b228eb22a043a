"""Evaluation: run solvers over datasets, tabulate the metrics, show plans, bound them."""

from evrp_eps.evaluation.bound import LowerBound, lower_bound
from evrp_eps.evaluation.evaluate import (EvaluationInterrupted, EvaluationTable, evaluate,
                                          read_csv, read_per_instance_csv, warm_up)
from evrp_eps.evaluation.metrics import (InstanceMetrics, SolverSummary, format_duration,
                                         format_km, format_sig, summarize)
from evrp_eps.evaluation.report import format_solution

__all__ = [
    "EvaluationInterrupted", "EvaluationTable", "InstanceMetrics", "LowerBound", "SolverSummary",
    "evaluate", "format_duration", "format_km", "format_sig", "format_solution", "lower_bound",
    "read_csv", "read_per_instance_csv", "summarize", "warm_up",
]
