"""Results never mix: the benchmark run header, train --out, the dynamics a classifier was trained
against; and a worker process that dies names its trial."""

import json
import os
from pathlib import Path

import pytest
import torch

from rope_planning.benchmark import run_header
from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite, make_suite
from rope_planning.benchmark.trial_functions import TrialFunctionBase, synthetic_trial
from rope_planning.cli.main import main
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.errors import RopePlanningError
from rope_planning.models import CheckpointError, load_model_bundle
from rope_planning.models.classifier import LearnedClassifier
from rope_planning.models.config import load_config
from rope_planning.models.dynamics import LearnedDynamics
from rope_planning.models.recovery import LearnedRecovery
from rope_planning.tasks import make_task

TINY = ["hidden=[8]", "train.max_epochs=1", "train.batch_size=16", "ensemble_size=2"]


@pytest.fixture(scope="module")
def suite_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("suite")
    make_suite("dragging", path, n_scenes=3)
    return path


@pytest.fixture(scope="module")
def free_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("integrity") / "free"
    collect_dataset(make_task("dragging"), CollectConfig("free", 6, 3, seed=0, chunk_size=3), out, progress=False)
    return out


def _bench(suite_dir, out, *extra):
    return ["benchmark", "--task", "dragging", "--suite", str(suite_dir), "--methods", "a,b", "--trial",
            "synthetic", "--budget", "0.01", "--out", str(out), "--quiet", *extra]


def _err(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


# ---- benchmark run header ------------------------------------------------------------------------

def test_trials_without_a_header_are_refused_not_appended(suite_dir, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(_bench(suite_dir, out)) == 0
    (out / "run.json").unlink()
    before = (out / "trials.jsonl").read_bytes()
    capsys.readouterr()
    assert main(_bench(suite_dir, out)) == 1
    (line,) = _err(capsys)
    assert line.startswith("rope-planning benchmark: error:") and "holds trials but no run header" in line
    assert (out / "trials.jsonl").read_bytes() == before and not (out / "run.json").exists()


@pytest.mark.parametrize("flag, field", [(["--seed", "1"], "seed is 0 there, 1 now"),
                                         (["--budget", "0.5"], "budget_s is 0.01 there, 0.5 now")])
def test_resume_with_other_settings_names_the_field(suite_dir, tmp_path, capsys, flag, field):
    out = tmp_path / "run"
    assert main(_bench(suite_dir, out)) == 0
    capsys.readouterr()
    assert main(_bench(suite_dir, out, *flag)) == 1
    (line,) = _err(capsys)
    assert line.startswith("rope-planning benchmark: error:") and field in line


class _Configured(TrialFunctionBase):
    """A trial function that reports a planner config, as `PlannerTrial.describe` does."""

    def __init__(self, goal_bias: float):
        self.goal_bias = goal_bias

    def __call__(self, *args):
        return synthetic_trial(*args)

    def describe(self, task_name):
        return {"planner_config": {"goal_bias": self.goal_bias, "planner": "RRT"}, "models": {"dynamics": "ab"}}


def test_header_records_and_checks_the_planner_config_and_version(suite_dir, tmp_path, monkeypatch):
    suite, out = load_suite(suite_dir), tmp_path / "run"
    run_benchmark(suite, ["a"], out, _Configured(0.05), "custom", budget_s=0, progress=False)
    header = json.loads((out / "run.json").read_text())
    assert header["trial_config"]["planner_config"]["goal_bias"] == 0.05
    assert {"suite_id", "task", "methods", "budget_s", "seed", "package_version"} <= set(header)
    with pytest.raises(RopePlanningError, match=r"trial_config\.planner_config\.goal_bias is 0\.05 there, 0\.1 now"):
        run_benchmark(suite, ["a"], out, _Configured(0.1), "custom", budget_s=0, progress=False)
    monkeypatch.setattr(run_header, "__version__", "9.9.9")
    with pytest.raises(RopePlanningError, match="package_version is '.*' there, '9.9.9' now"):
        run_benchmark(suite, ["a"], out, _Configured(0.05), "custom", budget_s=0, progress=False)
    monkeypatch.undo()
    s = run_benchmark(suite, ["a", "b"], out, _Configured(0.05), "custom", budget_s=0, progress=False)
    assert (s.already_done, s.finished) == (3, 3)  # same settings: a method may be added


def test_planner_trial_header_holds_the_full_planner_config_and_model_checksums(suite_dir, tmp_path):
    from rope_planning.benchmark.trial_functions import PlannerTrial
    from rope_planning.planning.config import PlannerConfig

    described = PlannerTrial().describe("dragging")
    assert described["planner_config"] == PlannerConfig().to_dict()
    assert set(described["models"]) == {"dynamics", "classifier", "recovery", "full_dynamics"}
    assert all(len(v) == 64 for v in described["models"].values())


# ---- a worker that dies --------------------------------------------------------------------------

def dying_trial(task, scene_path, method, budget_s, seed):
    """Kills its own process (no exception, no cleanup) on one (scene, method) item."""
    if Path(scene_path).name == "scene_001.json" and method == "b":
        os._exit(7)
    return synthetic_trial(task, scene_path, method, 0.2, seed)


def test_a_dead_worker_names_its_trial_and_the_run_goes_on(suite_dir, tmp_path, capsys, caplog):
    out = tmp_path / "run"
    argv = ["benchmark", "--task", "dragging", "--suite", str(suite_dir), "--methods", "a,b", "--trial",
            f"{__name__}:dying_trial", "--budget", "0.01", "--workers", "2", "--out", str(out), "--quiet"]
    with caplog.at_level("WARNING"):
        assert main(argv) == 1
    err = _err(capsys)
    assert any("1 trial(s) failed" in line for line in err)
    died = [line for line in caplog.text.splitlines() + err if "worker process died" in line and "run goes on" in line]
    assert len(died) == 1
    assert "scene_001" in died[0] and "scene_001.json" in died[0] and "method b" in died[0]
    assert "exit code 7" in died[0]
    trials = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted((t["scene"], t["method"]) for t in trials) == sorted(
        (f"scene_{i:03d}", m) for i in range(3) for m in "ab" if (i, m) != (1, "b"))
    (error,) = [json.loads(x) for x in (out / "errors.jsonl").read_text().splitlines()]
    assert (error["scene"], error["method"], error["worker_died"], error["exit_code"]) == ("scene_001", "b", True, 7)
    assert isinstance(error["seed"], int)
    assert not list((out / ".running").iterdir())
    header = json.loads((out / "run.json").read_text())
    assert header["sessions"][-1]["workers_died"] == 1


# ---- train --out ---------------------------------------------------------------------------------

def test_train_out_refuses_another_run_and_resumes_the_same(free_data, tmp_path, capsys):
    out = tmp_path / "dyn"
    train = ["train", "dynamics", "--data", str(free_data), "--out", str(out), "--quiet", *TINY]
    assert main(train) == 0
    ckpt = out / "model.safetensors"
    stamp = ckpt.stat().st_mtime_ns
    capsys.readouterr()
    assert main(train) == 0  # the same run: nothing to do
    assert "already holds this dynamics run" in capsys.readouterr().out and ckpt.stat().st_mtime_ns == stamp
    assert main([*train, "hidden=[12]"]) == 1
    (line,) = _err(capsys)
    assert line.startswith("rope-planning train: error:") and "config.hidden is [8] there, [12] now" in line
    assert ckpt.stat().st_mtime_ns == stamp
    assert main([*train, "hidden=[12]", "--overwrite"]) == 0
    assert ckpt.stat().st_mtime_ns != stamp
    ckpt.unlink()  # as if killed while training: the same run trains again
    assert main([*train, "hidden=[12]"]) == 0 and ckpt.is_file()


def test_train_out_refuses_a_folder_that_is_no_run(free_data, tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["train", "dynamics", "--data", str(free_data), "--out", str(out), "--quiet", *TINY]) == 1
    (line,) = _err(capsys)
    assert "is not empty and holds no training run" in line and "--overwrite" in line
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_non_finite_loss_stops_training_without_a_checkpoint(free_data, tmp_path, capsys):
    out = tmp_path / "nan"
    assert main(["train", "dynamics", "--data", str(free_data), "--out", str(out), "--quiet", *TINY,
                 "train.lr=1.0e+6", "train.max_epochs=5", "train.grad_clip=0"]) == 1
    (line,) = _err(capsys)
    assert line.startswith("rope-planning train: error:") and "non-finite" in line and "no checkpoint" in line
    assert not (out / "model.safetensors").exists()


# ---- classifier / recovery trained against another dynamics --------------------------------------

def _dynamics(seed: int) -> LearnedDynamics:
    torch.manual_seed(seed)
    model = LearnedDynamics(make_task("dragging"), load_config("dynamics", overrides=["hidden=[8]"]), "ds")
    for p in model.net.parameters():
        p.data.normal_()
    return model


def test_bundle_refuses_a_classifier_trained_against_another_dynamics(tmp_path, caplog):
    task = make_task("dragging")
    d = tmp_path / "bundle"
    trained_with, other = _dynamics(0), _dynamics(1)
    trained_with.save(tmp_path / "original")
    clf = LearnedClassifier(task, load_config("classifier", overrides=["hidden=[8]"]), 0.065)
    clf.save(d / "classifier", extra={"dynamics_sha256": trained_with.checksum})
    LearnedRecovery(task, load_config("recovery", overrides=["hidden=[8]"])).save(
        d / "recovery", extra={"dynamics_sha256": trained_with.checksum, "classifier_sha256": clf.checksum})
    other.save(d / "dynamics")
    with pytest.raises(CheckpointError) as e:
        load_model_bundle(d, "dragging")
    msg = str(e.value)
    assert "classifier was trained against dynamics" in msg and "\n" not in msg
    assert trained_with.checksum[:16] in msg and other.checksum[:16] in msg
    trained_with.save(d / "dynamics")  # the right dynamics: loads, recovery checked against both
    bundle = load_model_bundle(d, "dragging")
    assert bundle.recovery.meta["extra"]["classifier_sha256"] == bundle.classifier.checksum
    # an old classifier without the field loads with a warning
    LearnedClassifier(task, load_config("classifier", overrides=["hidden=[8]"]), 0.065).save(d / "classifier")
    (d / "recovery" / "model.safetensors").unlink()
    with caplog.at_level("WARNING"):
        assert load_model_bundle(d, "dragging").classifier is not None
    assert "records no dynamics checksum" in caplog.text


def test_train_recovery_refuses_a_classifier_of_another_dynamics(tmp_path, capsys):
    task = make_task("dragging")
    a, b = _dynamics(0), _dynamics(1)
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    LearnedClassifier(task, load_config("classifier", overrides=["hidden=[8]"]), 0.065).save(
        tmp_path / "clf", extra={"dynamics_sha256": a.checksum})
    data = tmp_path / "data"
    collect_dataset(task, CollectConfig("cluttered", 2, 2, seed=0, chunk_size=2), data, progress=False)
    assert main(["train", "recovery", "--data", str(data), "--dynamics", str(tmp_path / "b"), "--classifier",
                 str(tmp_path / "clf"), "--out", str(tmp_path / "rec"), "--quiet"]) == 1
    (line,) = _err(capsys)
    assert line.startswith("rope-planning train: error:") and a.checksum[:16] in line and b.checksum[:16] in line
    assert not (tmp_path / "rec").exists()


def test_shipped_models_record_their_dynamics_checksums():
    from rope_planning.models import default_models_dir

    for task in ("dragging", "dual"):
        bundle = load_model_bundle(default_models_dir(task), task)
        assert bundle.classifier.meta["extra"]["dynamics_sha256"] == bundle.dynamics.checksum
        assert bundle.recovery.meta["extra"]["classifier_sha256"] == bundle.classifier.checksum
