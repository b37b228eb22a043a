"""Evaluation: run solvers over datasets and tabulate the metrics (SPEC §4, §7)."""

from evrp_eps.evaluation.datasets import (apply_overrides, generate_dataset, load_dataset,
                                          load_instance, output_kind, parse_generated,
                                          write_dataset)
from evrp_eps.evaluation.evaluate import (EvaluationTable, evaluate, read_csv,
                                          read_per_instance_csv, warm_up)
from evrp_eps.evaluation.metrics import (InstanceMetrics, SolverSummary, format_duration,
                                         format_km, format_sig, summarize)
from evrp_eps.evaluation.report import format_solution, save_solution, solution_json

__all__ = [
    "EvaluationTable", "InstanceMetrics", "SolverSummary", "apply_overrides", "evaluate",
    "format_duration", "format_km", "format_sig", "format_solution", "generate_dataset",
    "load_dataset", "load_instance", "output_kind", "parse_generated", "read_csv",
    "read_per_instance_csv",
    "save_solution", "solution_json", "summarize", "warm_up", "write_dataset",
]
