"""`rope-planning report` on a hand-made results file with known success rates and intervals."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rope_planning.benchmark.report import build_report, load_trials
from rope_planning.cli.main import main

# 10 scenes; no-classifier reaches 3 of them, classifier 8 (all of those 3, plus 5 more).
BASE = [0.02, 0.04, 0.05, 0.06, 0.08, 0.1, 0.12, 0.2, 0.3, 0.4]
CLS = [0.01, 0.03, 0.05, 0.01, 0.02, 0.03, 0.04, 0.045, 0.09, 0.5]


def _entry(scene, method, dist, attempts, recoveries, time_s):
    record = {"method": method, "final_distance": dist, "success": dist <= 0.05, "time_spent": time_s,
              "recoveries": [{"attempt": 0}] * recoveries,
              "attempts": [{"time": 1.0, "status": "exact", "tree_size": 5}] * attempts}
    return {"scene": scene, "method": method, "record": record}


def _old_entry(scene, method, dist, attempts, recoveries, time_s):
    """The layouts before benchmark/trial_entry.py: `time_s`, a recovery count, bare records."""
    record = {"method": method, "final_distance": dist, "success": dist <= 0.05, "time_s": time_s,
              "recoveries": recoveries, "attempts": [{"time": 1.0, "status": "exact", "tree_size": 5}] * attempts}
    return record | {"scene": scene} if scene.endswith(("0", "5")) else {"scene": scene, "method": method,
                                                                         "record": record}


@pytest.fixture
def run_dir(tmp_path):
    _write_run(tmp_path, _entry)
    (tmp_path / "run.json").write_text(json.dumps({"task": "dragging", "suite_name": "hand", "suite_id": "x",
                                                   "methods": ["no-classifier", "classifier"], "n_scenes": 10,
                                                   "budget_s": 60.0, "seed": 0, "trial_function": "hand"}))
    return tmp_path


def _write_run(run_dir, make_entry):
    lines = []
    for i in range(10):
        lines.append(make_entry(f"scene_{i:03d}", "no-classifier", BASE[i], 1, 0, 10.0))
        lines.append(make_entry(f"scene_{i:03d}", "classifier", CLS[i], 2 + i % 2, i % 3, 20.0 + i))
    (run_dir / "trials.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))


def test_report_refuses_an_old_trials_file_and_the_migration_rewrites_it(run_dir, capsys):
    current = build_report(load_trials(run_dir)[0], ["no-classifier", "classifier"])
    _write_run(run_dir, _old_entry)
    assert main(["report", str(run_dir)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trials.jsonl entry 1: an old trials format" in err
    assert "scripts/migrate_trials.py" in err
    script = Path(__file__).parents[1] / "scripts" / "migrate_trials.py"
    out = run_dir / "migrated.jsonl"
    done = subprocess.run([sys.executable, str(script), str(run_dir / "trials.jsonl"), "--out", str(out)],
                          capture_output=True, text=True, check=True)
    assert "20 line(s) migrated" in done.stdout
    assert build_report(load_trials(out)[0], ["no-classifier", "classifier"]) == current
    again = subprocess.run([sys.executable, str(script), str(out)], capture_output=True, text=True, check=True)
    assert "0 line(s) migrated" in again.stdout  # idempotent
    assert [json.loads(line)["scene"] for line in out.read_text().splitlines()][:2] == ["scene_000"] * 2


def test_report_numbers(run_dir):
    trials, manifest, duplicates = load_trials(run_dir)
    report = build_report(trials, manifest["methods"]).to_dict()
    base, cls = report["methods"]
    assert (base["method"], base["successes"], base["n"]) == ("no-classifier", 3, 10)
    assert (cls["method"], cls["successes"], cls["success_rate"]) == ("classifier", 8, 0.8)
    assert (cls["ci_low"], cls["ci_high"]) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert (base["ci_low"], base["ci_high"]) == pytest.approx((0.1078, 0.6032), abs=1e-4)
    assert base["median_final_distance"] == pytest.approx(0.09)
    assert cls["median_final_distance"] == pytest.approx(0.035)
    assert cls["mean_time_s"] == pytest.approx(24.5)
    assert cls["mean_attempts"] == pytest.approx(2.5)
    assert cls["mean_recoveries"] == pytest.approx(0.9)
    (comp,) = report["comparisons"]
    assert (comp["method"], comp["only_method"], comp["only_baseline"]) == ("classifier", 5, 0)
    assert comp["mcnemar_p"] == pytest.approx(0.0625)
    curve = report["curve"]
    i = curve["thresholds_m"].index(0.05)
    assert curve["success"]["classifier"][i] == pytest.approx(0.8)
    assert curve["success"]["no-classifier"][-1] == pytest.approx(0.8)  # 0.3 and 0.4 stay above 0.25 m
    assert duplicates == 0


def test_report_cli_table_json_plot(run_dir, tmp_path, capsys):
    out_json, plot = tmp_path / "r.json", tmp_path / "curve.svg"
    assert main(["report", str(run_dir), "--json", str(out_json), "--plot", str(plot)]) == 0
    text = capsys.readouterr().out
    assert "| classifier | 10 | 80 % | 49-94 % |" in text
    assert "5/0 of 10" in text
    assert json.loads(out_json.read_text())["methods"][1]["successes"] == 8
    assert plot.read_text().lstrip().startswith("<?xml") and "classifier" in plot.read_text()
    assert main(["report", str(run_dir), "--plot", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


def test_report_tolerates_truncated_last_line_and_drops_duplicates(run_dir):
    with open(run_dir / "trials.jsonl", "a") as f:
        f.write(json.dumps(_entry("scene_000", "classifier", 0.9, 1, 0, 1.0)) + "\n")
        f.write('{"scene": "scene_011", "method": "class')
    trials, _, duplicates = load_trials(run_dir)
    assert len(trials) == 20 and duplicates == 1
    assert [t.final_distance for t in trials if t.scene == "scene_000" and t.method == "classifier"] == [0.01]


def test_report_refuses_corrupt_line(run_dir, capsys):
    lines = (run_dir / "trials.jsonl").read_text().splitlines(keepends=True)
    lines[3] = "{not json\n"
    (run_dir / "trials.jsonl").write_text("".join(lines))
    assert main(["report", str(run_dir)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("rope-planning report: error:") and "trials.jsonl:4: corrupt line" in err
    assert len(err.splitlines()) == 1


def test_budget_trend_over_several_runs(run_dir, tmp_path, capsys):
    other = tmp_path / "b120"
    other.mkdir()
    manifest = json.loads((run_dir / "run.json").read_text()) | {"budget_s": 120.0}
    (other / "run.json").write_text(json.dumps(manifest))
    lines = [_entry(f"scene_{i:03d}", m, 0.01 if i < k else 0.2, 1, 0, 1.0)
             for m, k in (("no-classifier", 5), ("classifier", 9)) for i in range(10)]
    (other / "trials.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    out_json, plot = tmp_path / "trend.json", tmp_path / "trend.png"
    assert main(["report", str(other), str(run_dir), "--json", str(out_json), "--trend-plot", str(plot)]) == 0
    text = capsys.readouterr().out
    assert "| method | 60 s | 120 s |" in text
    assert "| classifier | 80 % (10) | 90 % (10) |" in text and "| no-classifier | 30 % (10) | 50 % (10) |" in text
    trend = json.loads(out_json.read_text())["trend"]
    assert trend["budgets_s"] == [60.0, 120.0] and plot.read_bytes()[:4] == b"\x89PNG"
    assert main(["report", str(other), str(run_dir), "--plot", str(tmp_path / "x.png")]) == 1
