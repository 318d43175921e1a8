"""coopdiag.io: result files (netCDF), metrics.json, scenario TOML text, atomic writes."""

from coopdiag.io.atomic import OutputTransaction, atomic_write_bytes, atomic_write_text
from coopdiag.io.metrics import demo_metrics, metrics_to_json, read_metrics, write_metrics
from coopdiag.io.results import read_results, result_groups, results_to_dataset, write_results
from coopdiag.io.scenario_file import dumps_toml, scenario_to_toml

__all__ = [
    "OutputTransaction",
    "atomic_write_bytes",
    "atomic_write_text",
    "demo_metrics",
    "dumps_toml",
    "metrics_to_json",
    "read_metrics",
    "read_results",
    "result_groups",
    "results_to_dataset",
    "scenario_to_toml",
    "write_metrics",
    "write_results",
]
