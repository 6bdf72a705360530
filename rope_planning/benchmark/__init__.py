"""Planning benchmark: fixed test-scene suites, resumable parallel runs, statistics and plots."""

from rope_planning.benchmark.budget_trend import budget_trend, plot_trend, trend_table
from rope_planning.benchmark.report import build_report, load_trials, markdown_table, plot_success_curves, run_report
from rope_planning.benchmark.report_model import BenchmarkReport, RunHeader
from rope_planning.benchmark.runner import RunSummary, TrialJob, run_benchmark
from rope_planning.benchmark.suites import Suite, SuiteError, load_suite, make_suite
from rope_planning.benchmark.trial_functions import PlannerTrial, noop_trial, resolve_trial_function, synthetic_trial

__all__ = ["BenchmarkReport", "PlannerTrial", "RunHeader", "RunSummary", "Suite", "SuiteError", "TrialJob",
           "budget_trend", "build_report", "load_suite", "load_trials", "make_suite", "markdown_table", "noop_trial",
           "plot_success_curves", "plot_trend", "resolve_trial_function", "run_benchmark", "run_report",
           "synthetic_trial", "trend_table"]
