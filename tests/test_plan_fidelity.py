"""Plan-fidelity figures (benchmark/plan_fidelity.py), time to success and the per-scene table, on
constructed records with known answers (record formats 1 and 2), through `report` and its exports."""

import csv
import json
import math

import pytest

from rope_planning.benchmark.plan_fidelity import summarize_fidelity, trial_fidelity
from rope_planning.benchmark.report import build_report, load_trials
from rope_planning.benchmark.trial_export import run_entries, trial_row
from rope_planning.cli.main import main
from rope_planning.errors import RopePlanningError
from rope_planning.planning.trial import RECORD_FORMAT, TrialRecord


def _attempt(index, n_actions, executed, predicted, after, status="exact", state=None):
    return {"index": index, "started_at": 0.0, "planning_time": 1.0, "status": status, "tree_size": 10,
            "n_actions": n_actions, "predicted_distance": predicted, "distance_before": 0.5, "distance_after": after,
            "execution_time": float(executed), "executed": executed, "stats": {}, "state_after": state}


def _record(method, attempts, final, time_spent, fmt=2, stop="success", contacts=None, overstretch=0):
    n = sum(a["executed"] for a in attempts)
    rec = {"method": method, "task": "dragging", "scene_file": None, "scene_seed": 1, "scene_kind": "blocked",
           "seed": 0, "budget_s": 60.0, "success": final is not None and final <= 0.05, "stop_reason": stop,
           "initial_distance": 0.5, "final_distance": final, "time_spent": time_spent, "planning_time": 5.0,
           "execution_time": float(n), "unstable_steps": 0, "max_grasp_force": 1.0, "attempts": attempts,
           "recoveries": [], "executed_actions": [[0.0, 0.0]] * n, "config": {}, "budget_clock": "robot",
           "extensions_used": 0, "version": "0.1.0"}
    if fmt == 2:
        rec |= {"goal": [0.0, 0.0, 0.015], "goal_tolerance": 0.05, "obstacle_contacts": contacts or [False] * n,
                "overstretch_steps": overstretch, "record_format": 2}
    return rec


# gated, scene a: plans (predicted, true) 0.03 -> 0.08 (predicted to reach, missed), 0.04 -> 0.045 (reached),
# 0.20 -> 0.30 (not predicted to reach), a plan cut short (not an executed plan) and a recovery action
GATED_A = _record("gated", [_attempt(0, 3, 3, 0.03, 0.08), _attempt(1, 3, 3, 0.20, 0.30, "approximate"),
                            _attempt(2, 5, 2, 0.04, 0.25), _attempt(3, 0, 1, 0.25, 0.26, "not_progressing"),
                            _attempt(4, 3, 3, 0.04, 0.045)],
                  final=0.045, time_spent=30.0, contacts=[True, False, False, True] + [False] * 7 + [True],
                  overstretch=2)
GATED_B = _record("gated", [_attempt(0, 4, 4, 0.02, 0.03)], final=0.03, time_spent=10.0)
# ungated, format 1 (no tolerance, contacts or overstretch): one miss, then a dropped rope
UNGATED_A = _record("ungated", [_attempt(0, 3, 3, 0.03, 0.08)], final=0.08, time_spent=60.0, fmt=1, stop="budget")
UNGATED_B = _record("ungated", [_attempt(0, 2, 2, 0.01, 0.40)], final=None, time_spent=12.0, fmt=1, stop="dropped")


@pytest.fixture()
def run_dir(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    records = {("a", "gated"): GATED_A, ("a", "ungated"): UNGATED_A,
               ("b", "gated"): GATED_B, ("b", "ungated"): UNGATED_B}
    (run / "trials.jsonl").write_text("".join(json.dumps({"scene": s, "method": m, "record": r}) + "\n"
                                              for (s, m), r in records.items()))
    return run


def test_a_plan_predicted_at_003_that_ends_at_008_is_a_miss():
    f = trial_fidelity(GATED_A)
    assert f.plans == [(0.03, 0.08), (0.20, 0.30), (0.04, 0.045)]  # cut-short plan and recovery left out
    assert (f.actions, f.contacts, f.overstretch, f.goal_tolerance) == (12, 3, 2, 0.05)
    s = summarize_fidelity("gated", [f], [False], [True], [30.0], threshold=0.05)
    assert (s.executed_plans, s.predicted_reach, s.missed, s.miss_share) == (3, 2, 1, 0.5)
    assert s.gap_median == pytest.approx(0.05)  # gaps 0.05, 0.10, 0.005
    assert s.gap_p90 == pytest.approx(0.09)  # linear between 0.05 and 0.10 at 0.8
    assert s.contact_share == pytest.approx(3 / 12) and s.overstretch_actions == 2 and s.overstretch_trials == 1
    assert s.time_to_success_median == 30.0


def test_report_figures_per_method_old_and_new_records(run_dir):
    trials, _, _ = load_trials(run_dir)
    report = build_report(trials, threshold=0.05).to_dict()
    fid = {f["method"]: f for f in report["fidelity"]}
    g, u = fid["gated"], fid["ungated"]
    assert (g["executed_plans"], g["predicted_reach"], g["missed"]) == (4, 3, 1)
    assert g["gap_median"] == pytest.approx(0.03) and g["gap_p90"] == pytest.approx(0.085)  # 0.005 .01 .05 .1
    assert g["contact_share"] == pytest.approx(3 / 16) and g["actions"] == 16
    assert (g["overstretch_actions"], g["overstretch_trials"], g["drops"]) == (2, 1, 0)
    assert g["successes"] == 2 and g["time_to_success_median"] == pytest.approx(20.0)
    # format 1: misses judged at the report threshold; no contact or overstretch figures; the drop counts
    assert (u["executed_plans"], u["predicted_reach"], u["missed"], u["miss_share"]) == (2, 2, 2, 1.0)
    assert u["gap_median"] == pytest.approx((0.05 + 0.39) / 2)
    assert u["contact_share"] is None and u["overstretch_actions"] is None and u["actions"] is None
    assert u["drops"] == 1 and u["successes"] == 0 and u["time_to_success_median"] is None
    assert report["time_to_success"]["gated"] == {"n": 2, "times_s": [10.0, 30.0]}
    rows = {r["scene"]: r for r in report["scenes"]["rows"]}
    assert rows["a"]["solved_by"] == 1 and rows["b"]["solved_by"] == 1
    assert rows["b"]["results"]["ungated"] == {"success": False, "final_distance_m": None, "time_s": 12.0}
    json.dumps([report[k] for k in ("fidelity", "time_to_success", "scenes")], allow_nan=False)


def test_report_prints_the_figures_and_writes_scene_csv_and_time_plot(run_dir, tmp_path, capsys):
    scenes, plot = tmp_path / "scenes.csv", tmp_path / "time.png"
    assert main(["report", str(run_dir), "--scene-csv", str(scenes), "--time-plot", str(plot)]) == 0
    out = capsys.readouterr().out
    fidelity = out[out.index("plan fidelity"):].splitlines()
    row = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in fidelity[3:5]}
    assert row["gated"] == ["4", "3", "1 (33 %)", "+0.030", "+0.085", "19 % of 16", "2 (1)", "0", "20.0"]
    assert row["ungated"][5:7] == ["—", "—"]  # format-1 records: not recorded
    assert "note: 2 of 4 trial records predate record format 2" in out
    table = list(csv.DictReader(scenes.open()))
    assert [r["scene"] for r in table] == ["a", "b"]
    assert table[0]["gated success"] == "True" and table[0]["ungated final_distance_m"] == "0.08"
    assert table[1]["ungated final_distance_m"] == "" and table[1]["ungated time_s"] == "12.0"
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_trial_csv_rows_carry_the_figures(run_dir):
    entries, _, _ = run_entries(run_dir)
    rows = {(r["scene"], r["method"]): r for r in map(trial_row, entries)}
    a = rows[("a", "gated")]
    assert (a["executed_plans"], a["predicted_to_reach"], a["predicted_to_reach_missed"]) == (3, 2, 1)
    assert (a["contact_actions"], a["overstretch_actions"], a["record_format"]) == (3, 2, 2)
    old = rows[("a", "ungated")]
    assert (old["contact_actions"], old["overstretch_actions"], old["record_format"]) == (None, None, 1)


def test_record_formats_read_back():
    old = TrialRecord.from_dict(UNGATED_A)
    assert old.record_format == 1 and old.obstacle_contacts is None and old.goal_tolerance is None
    assert old.attempts[0].state_after is None
    new = TrialRecord.from_dict(json.loads(json.dumps(GATED_A)))
    assert new.record_format == 2 == RECORD_FORMAT - 1 and new.obstacle_contacts == GATED_A["obstacle_contacts"]
    assert json.loads(json.dumps(new.to_dict()))["overstretch_steps"] == 2
    with pytest.raises(RopePlanningError, match="format 4"):
        TrialRecord.from_dict({**GATED_A, "record_format": 4})
    assert math.isinf(TrialRecord.from_dict(UNGATED_B).final_distance)
