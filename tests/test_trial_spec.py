"""TrialSpec: one typed trial (method, budget, seed, planner config), read back from the files as written."""

import json
from pathlib import Path

import pytest

from rope_planning.benchmark.runner import plan_trials, run_benchmark
from rope_planning.benchmark.suites import load_suite
from rope_planning.benchmark.trial_functions import TrialFunctionBase
from rope_planning.errors import RopePlanningError
from rope_planning.parallel import BackendConfig
from rope_planning.planning import PlannerConfig, TrialRecord, TrialSpec

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "data/suites/dragging_quick"
FULL_RUN = REPO / "docs/results/full/dragging"  # a run written before TrialSpec existed


def test_dict_view_round_trips_and_names_the_run_header_key():
    spec = TrialSpec("classifier", 42.5, 7, PlannerConfig(goal_bias=0.2, budget_kind="extensions"))
    d = json.loads(json.dumps(spec.to_dict()))
    assert set(d) == {"method", "budget_s", "seed", "planner_config"}
    assert d["planner_config"] == spec.config.to_dict()
    assert list(d["planner_config"]) == ["search", "gate", "recovery", "trial", "mppi"]
    assert d["planner_config"]["search"]["goal_bias"] == 0.2
    assert TrialSpec.from_dict(d) == spec
    assert spec.budget_clock == "extensions" and TrialSpec("a").config == PlannerConfig()


@pytest.mark.parametrize("bad", [{"seed": -1}, {"seed": 1.5}, {"budget_s": float("nan")}, {"budget_s": "10"}])
def test_bad_budget_or_seed_is_refused(bad):
    with pytest.raises(RopePlanningError, match="trial (budget|seed)"):
        TrialSpec("classifier", **bad)


@pytest.mark.skipif(not (FULL_RUN / "run.json").is_file(), reason="no committed full run")
def test_spec_from_an_existing_run_header_is_the_one_its_records_ran():
    header = json.loads((FULL_RUN / "run.json").read_text())
    lines = (FULL_RUN / "trials.jsonl").read_text().splitlines()[:6]
    assert lines
    for line in lines:
        entry = json.loads(line)
        spec = TrialSpec.from_run_header(header, entry["method"], entry["seed"])
        assert spec == TrialSpec.from_record(entry["record"])
        assert spec.budget_s == entry["budget_s"] and spec.budget_clock == header["budget_clock"]
        record = TrialRecord.from_dict(entry["record"])  # format 2: its flat config reads back nested
        assert entry["record"]["record_format"] == 2 and record.config == spec.config.to_dict()


def test_flat_configs_of_older_headers_and_records_read_as_the_nested_ones():
    """Run headers before format 4 and records before format 3 stored the flat names (`mppi_samples`)."""
    config = PlannerConfig(goal_bias=0.2, mppi_samples=64, recovery_noise=0.01, budget_kind="extensions")
    flat = {"planner": "RRT", "goal_bias": 0.2, "mppi_samples": 64, "recovery_noise": 0.01, "budget_kind": "extensions"}
    header = {"budget_s": 5.0, "trial_config": {"planner_config": flat}}
    nested = {"budget_s": 5.0, "trial_config": {"planner_config": config.to_dict()}}
    assert TrialSpec.from_run_header({**header, "format": 3}, "a", 1) == \
        TrialSpec.from_run_header({**nested, "format": 4}, "a", 1) == TrialSpec("a", 5.0, 1, config)
    record = {"method": "a", "budget_s": 5.0, "seed": 1}
    assert TrialSpec.from_record({**record, "config": flat, "record_format": 2}) == \
        TrialSpec.from_record({**record, "config": config.to_dict(), "record_format": 3}) == \
        TrialSpec("a", 5.0, 1, config)
    with pytest.raises(RopePlanningError, match=r"^unknown planner setting\(s\): mppi_sample "):
        TrialSpec.from_record({**record, "config": {"mppi_sample": 1}, "record_format": 2})


def test_a_header_without_planner_config_is_refused():
    with pytest.raises(RopePlanningError, match="no budget and planner config"):
        TrialSpec.from_run_header({"trial_function": "synthetic", "budget_s": 1.0, "trial_config": {}}, "a", 0)


def test_benchmark_jobs_carry_the_runs_spec():
    config = PlannerConfig(goal_bias=0.3)
    jobs = plan_trials(load_suite(QUICK), ["a", "b"], 5, 0, max_scenes=2, config=config)
    assert [j.key for j in jobs] == [("scene_000", "a"), ("scene_000", "b"), ("scene_001", "a"), ("scene_001", "b")]
    assert {j.spec.config for j in jobs} == {config} and {j.spec.budget_s for j in jobs} == {5.0}
    assert jobs[0].spec.seed == jobs[1].spec.seed != jobs[2].spec.seed  # methods share a scene's seed


class _SpecTrial(TrialFunctionBase):
    """A trial function taking the whole spec (`run_spec`), as PlannerTrial does."""

    budget_clock = "extensions"

    def planner_config(self):
        return PlannerConfig(budget_kind="extensions", goal_bias=0.25)

    def describe(self, task_name):
        return {"planner_config": self.planner_config().to_dict()}

    def run_spec(self, task_name, scene_path, spec):
        return {"method": spec.method, "task": task_name, "seed": spec.seed, "budget_s": spec.budget_s,
                "final_distance": 0.0, "time_spent": None, "attempts": [], "recoveries": [],
                "config": spec.config.to_dict(), "record_format": 3}

    def __call__(self, *args):
        raise AssertionError("a function with run_spec gets the spec")


def test_workers_get_the_spec_and_the_header_reads_back_as_it(tmp_path):
    out = tmp_path / "run"
    run_benchmark(load_suite(QUICK), ["a"], out, _SpecTrial(), "tests:_SpecTrial", budget_s=3,
                  backend=BackendConfig(workers=1), max_scenes=2, progress=False)
    header = json.loads((out / "run.json").read_text())
    for line in (out / "trials.jsonl").read_text().splitlines():
        entry = json.loads(line)
        assert set(entry) == {"scene", "method", "task", "seed", "budget_s", "record", "provenance"}  # no timings
        spec = TrialSpec.from_run_header(header, entry["method"], entry["seed"])
        assert spec == TrialSpec.from_record(entry["record"]) and spec.config.search.goal_bias == 0.25
