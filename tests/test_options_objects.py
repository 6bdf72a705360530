"""The option value objects of the public entry points (issue 21: no function over 8 parameters): each takes
its options as one frozen object or as that object's fields in keywords, with the same result, and refuses
both at once."""

import dataclasses
import json

import numpy as np
import pytest

from rope_planning.benchmark.runner import BenchmarkOptions, run_benchmark
from rope_planning.benchmark.suites import load_suite, make_suite
from rope_planning.benchmark.trial_functions import noop_trial
from rope_planning.envs import make_rope_env
from rope_planning.learning.training import FitReport
from rope_planning.planning.trial import TrialOptions, run_trial
from rope_planning.scenes import generate_scene
from rope_planning.sim.env_options import EnvOptions
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks import make_task


@pytest.mark.parametrize("options", [BenchmarkOptions, TrialOptions, EnvOptions, FitReport])
def test_options_are_frozen(options):
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(options(), dataclasses.fields(options)[0].name, None)
    with pytest.raises(TypeError):
        options(no_such_option=1)


def test_run_benchmark_options_object_and_keywords_give_the_same_trials(tmp_path):
    make_suite("dragging", tmp_path / "suite", n_scenes=2)
    suite = load_suite(tmp_path / "suite")
    a = run_benchmark(suite, ["a", "b"], tmp_path / "kw", noop_trial, "noop", budget_s=0.0, seed=3, max_scenes=1,
                      progress=False)
    b = run_benchmark(suite, ["a", "b"], tmp_path / "obj", noop_trial, "noop",
                      BenchmarkOptions(budget_s=0.0, seed=3, max_scenes=1, progress=False))
    assert (a.finished, b.finished) == (2, 2)
    kw, obj = ([{k: v for k, v in json.loads(line).items() if k not in ("wall_s", "worker", "finished", "provenance")}
                for line in (tmp_path / d / "trials.jsonl").read_text().splitlines()] for d in ("kw", "obj"))
    assert sorted(map(str, kw)) == sorted(map(str, obj)) and {t["seed"] for t in kw} == {t["seed"] for t in obj}
    with pytest.raises(TypeError, match="not both"):
        run_benchmark(suite, ["a"], tmp_path / "both", noop_trial, "noop", BenchmarkOptions(), progress=False)
    assert not (tmp_path / "both").exists()


def test_rope_env_options_object_and_keywords_truncate_alike():
    task = make_task("dragging")
    scene = generate_scene(task, "free", 0)
    for env in (RopeEnv(task, scene, max_episode_steps=2), RopeEnv(task, scene, EnvOptions(max_episode_steps=2))):
        assert [env.step(np.zeros(2))[3] for _ in range(2)] == [False, True]
    assert RopeEnv(task, scene, measure_penetration=True).measure_penetration is True
    with pytest.raises(TypeError, match="not both"):
        RopeEnv(task, scene, EnvOptions(), width=10)
    with pytest.raises(ValueError, match="max_episode_steps must be a positive integer"):
        RopeEnv(task, scene, EnvOptions(max_episode_steps=0))


def test_make_rope_env_passes_its_keywords_to_the_env():
    env = make_rope_env("dragging", kind="free", max_episode_steps=4, width=32, height=24)
    assert (env.max_episode_steps, env.frame_size, env.scene_kind, env.measure_penetration) == (4, (32, 24), "free",
                                                                                                  True)
    assert make_rope_env("dragging", measure_penetration=False).measure_penetration is False


def test_run_trial_refuses_options_and_keywords_together():
    task = make_task("dragging")
    with pytest.raises(TypeError, match="not both"):
        run_trial(task, generate_scene(task, "free", 0), None, None, TrialOptions(), checked=True)  # type: ignore
