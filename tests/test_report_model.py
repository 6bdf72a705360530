"""BenchmarkReport: the typed report with its run header; its JSON view is report.json as written before."""

import json
import shutil
from pathlib import Path

import pytest

from rope_planning.benchmark.report import run_report
from rope_planning.benchmark.report_model import BenchmarkReport, RunHeader
from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite
from rope_planning.benchmark.trial_functions import synthetic_trial
from rope_planning.cli.main import main

QUICK = Path(__file__).resolve().parents[1] / "data/suites/dragging_quick"
TOP_KEYS = ["threshold_m", "baseline", "methods", "comparisons", "curve", "fidelity", "time_to_success", "scenes",
            "run", "incomplete", "duplicates_dropped"]
RUN_KEYS = ["path", "task", "suite_name", "suite_id", "budget_s", "budget_clock", "seed", "trial_function",
            "n_scenes", "planner_config", "suite", "methods"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report_model") / "run"
    run_benchmark(load_suite(QUICK), ["no-classifier", "classifier"], out, synthetic_trial, "synthetic", budget_s=0,
                  seed=5, max_scenes=4, progress=False)
    return out


def test_json_view_round_trips_with_the_run_header(run_dir):
    report, trials = run_report(run_dir)
    d = report.to_dict()
    assert list(d) == TOP_KEYS and list(d["run"]) == RUN_KEYS
    header = json.loads((run_dir / "run.json").read_text())
    assert report.run.methods == header["methods"] and report.run.suite == header["suite"]
    run = report.run
    assert (run.task, run.budget_clock, run.seed, run.n_scenes) == ("dragging", "wall", 5, 4)
    assert [s.method for s in report.methods] == ["no-classifier", "classifier"] and len(trials) == 8
    assert report.comparisons and report.comparisons[0].baseline == "no-classifier"
    text = json.dumps(d)
    again = BenchmarkReport.from_dict(json.loads(text))
    assert again == report and json.dumps(again.to_dict()) == text


def test_an_incomplete_run_and_a_nan_time_survive_the_round_trip(run_dir, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    entries = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()][:-1]  # one trial fewer
    for e in entries:
        e["record"]["time_spent"] = None  # as an extensions budget records it: no mean time (NaN)
    (out / "trials.jsonl").write_text("".join(json.dumps(e) + "\n" for e in entries))
    report, _ = run_report(out)
    assert report.incomplete == {"classifier": 3}
    text = json.dumps(report.to_dict())
    assert "NaN" in text and json.dumps(BenchmarkReport.from_dict(json.loads(text)).to_dict()) == text


def test_a_run_without_run_json_still_reports(run_dir, tmp_path, capsys):
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(run_dir / "trials.jsonl", bare / "trials.jsonl")
    report, _ = run_report(bare)
    assert report.run == RunHeader(str(bare)) and not report.run.has_header and report.run.config_lines() == []
    assert [s.n for s in report.methods] == [4, 4] and report.incomplete == {}
    out = tmp_path / "r.json"
    assert main(["report", str(bare), "--json", str(out)]) == 0
    written = json.loads(out.read_text())
    assert written["run"] == {k: (str(bare) if k == "path" else None) for k in RUN_KEYS}
    assert "| classifier | 4 |" in capsys.readouterr().out
