"""Evaluation analysis: cost of transport, gait statistics and labels, plots, HTML report, comparisons."""

from aerloco.analysis.compare import CotComparison, compare_cot
from aerloco.analysis.cot import SpeedRunSummary, cost_of_transport, summarise_speed_run
from aerloco.analysis.gait import (
    FEET,
    GAIT_LABELS,
    GaitStats,
    PhaseEstimate,
    classify_gait,
    clean_contacts,
    duty_factors,
    foot_stride_frequency_hz,
    gait_stats,
    phase_offsets,
    stride_frequency_hz,
    touchdown_frames,
)
from aerloco.analysis.plots import plot_cot_vs_speed, plot_gait_diagram, plot_gait_map, plot_training_curves
from aerloco.analysis.report import (
    PolicyResults,
    SpeedResult,
    load_results,
    save_results,
    speed_result_from_rollout,
    write_report,
)

__all__ = [
    "CotComparison",
    "FEET",
    "GAIT_LABELS",
    "GaitStats",
    "PhaseEstimate",
    "PolicyResults",
    "SpeedResult",
    "SpeedRunSummary",
    "classify_gait",
    "clean_contacts",
    "compare_cot",
    "cost_of_transport",
    "duty_factors",
    "foot_stride_frequency_hz",
    "gait_stats",
    "load_results",
    "phase_offsets",
    "plot_cot_vs_speed",
    "plot_gait_diagram",
    "plot_gait_map",
    "plot_training_curves",
    "save_results",
    "speed_result_from_rollout",
    "stride_frequency_hz",
    "summarise_speed_run",
    "touchdown_frames",
    "write_report",
]
