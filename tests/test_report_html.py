"""`rope-planning report --html / --csv / --ompl-log`: one browsable page with a replay per trial
(re-simulated exactly from the recorded actions), one CSV row per trial, a log OMPL's own parser reads."""

from __future__ import annotations

import csv
import json
import re
import sqlite3

import pytest

from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite, make_suite
from rope_planning.benchmark.trial_export import replay_trial, run_entries, trial_scene_file
from rope_planning.cli.main import main
from rope_planning.planning import PlannerConfig, TrialSpec, run_trial
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.scenes import Scene

METHODS = ("classifier", "no-classifier")


def kinematic_trial(task_name: str, scene_path: str, method: str, budget_s: float, seed: int) -> dict:
    """A real planner trial on the kinematic stand-in models, under an extension budget (no clock)."""
    scene = Scene.load(scene_path)
    task = scene.make_task()
    config = PlannerConfig(budget_kind="extensions", attempt_extensions=3000, trial_extensions=9000)
    return run_trial(task, scene, TrialSpec(method, budget_s=budget_s, seed=seed, config=config),
                     kinematic_models(task), scene_file=scene_path).to_dict()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("report_html")
    make_suite("dragging", root / "suite", n_scenes=2)
    run_benchmark(load_suite(root / "suite"), METHODS, root / "run", kinematic_trial, "kinematic", budget_s=30,
                  progress=False)
    return root / "run"


def test_replay_re_simulates_exactly(run_dir):
    entries, manifest, file = run_entries(run_dir)
    assert len(entries) == 4
    for entry in entries:
        replay = replay_trial(entry, trial_scene_file(entry, manifest, file))
        assert len(replay.states) == len(entry["record"]["executed_actions"]) + 1 > 1
        assert replay.distance_error == 0.0


def test_html_csv_and_ompl_log(run_dir, tmp_path, capsys):
    page, table, log = tmp_path / "r.html", tmp_path / "t.csv", tmp_path / "b.log"
    assert main(["report", str(run_dir), "--html", str(page), "--csv", str(table), "--ompl-log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "4 of 4 trials with a replay" in out
    text = page.read_text()
    assert text.count('class="rp-trial"') == 4 and "<svg" in text and "MeshCat.Viewer" in text
    replays = json.loads(re.search(r"var replays = (\[.*?\]);\n", text).group(1))
    assert len(replays) == 4 and all(r for r in replays)
    for label in ("rope", "gripper", "obstacle", "goal region", "executed path"):
        assert label in text
    for section in ("Plan fidelity", "Time to success", "Scenes"):  # with the threshold and time plots
        assert f"<h2>{section}</h2>" in text
    assert text.count("<svg") >= 2 and text.count("&#10003;") + text.count("&#10007;") == 4
    rows = list(csv.DictReader(table.open()))
    assert sorted((r["scene"], r["method"]) for r in rows) == [(s, m) for s in ("scene_000", "scene_001")
                                                                for m in sorted(METHODS)]
    records = {(e["scene"], e["method"]): e["record"] for e in run_entries(run_dir)[0]}
    for r in rows:
        rec = records[(r["scene"], r["method"])]
        assert float(r["final_distance_m"]) == rec["final_distance"] and (r["success"] == "True") == rec["success"]
        assert int(r["executed_actions"]) == len(rec["executed_actions"])
        assert int(r["contact_actions"]) == sum(rec["obstacle_contacts"]) and r["record_format"] == "3"
    ompl_stats = pytest.importorskip("ompl._benchmark_statistics")
    db = tmp_path / "b.db"
    ompl_stats.readBenchmarkLog(str(db), [str(log)], False)
    con = sqlite3.connect(db)
    assert sorted(n for (n,) in con.execute("select name from plannerConfigs")) == sorted(METHODS)
    assert con.execute("select count(*) from runs").fetchone()[0] == 4
    solved = dict(con.execute("select p.name, sum(r.solved) from runs r join plannerConfigs p on r.plannerid = p.id "
                              "group by p.name").fetchall())
    assert solved == {m: sum(rec["success"] for (s, mm), rec in records.items() if mm == m) for m in METHODS}


def test_exports_of_several_runs_refused(run_dir, tmp_path, capsys):
    assert main(["report", str(run_dir), str(run_dir), "--csv", str(tmp_path / "t.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "one run" in err[0] and not (tmp_path / "t.csv").exists()
