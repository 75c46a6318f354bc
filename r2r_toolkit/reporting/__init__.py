"""Tables and figures regenerated from result folders (``r2r report``, ``r2r ablate``)."""

from r2r_toolkit.reporting.report import build_report, find_bounds
from r2r_toolkit.reporting.runs import EvalRun, TrainingRun, discover, load_training_run
from r2r_toolkit.reporting.tables import Cell, Table, ablation_table, over_seeds

__all__ = ["Cell", "EvalRun", "Table", "TrainingRun", "ablation_table", "build_report", "discover",
           "find_bounds", "load_training_run", "over_seeds"]
