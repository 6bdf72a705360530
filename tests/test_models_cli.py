"""`rope-planning train` / `evaluate` end to end on tiny collected datasets, and their errors."""

import json

import pytest
import torch

from rope_planning.cli.main import main
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.tasks import make_task

TINY = ["hidden=[16]", "train.max_epochs=2", "train.batch_size=16"]


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("models_cli")
    task = make_task("dragging")
    collect_dataset(task, CollectConfig("free", 8, 4, seed=0, chunk_size=4), root / "free", progress=False)
    collect_dataset(task, CollectConfig("cluttered", 8, 5, seed=1, chunk_size=4), root / "clut", progress=False)
    return root


def test_train_and_evaluate_all_three_networks(datasets, capsys):
    r = datasets
    runs = r / "runs"
    assert main(["train", "dynamics", "--data", str(r / "free"), "--out", str(runs / "dynamics"), "--quiet",
                 *TINY, "ensemble_size=2"]) == 0
    assert {"config.yaml", "metrics.jsonl", "model.safetensors"} <= {p.name for p in (runs / "dynamics").iterdir()}
    assert main(["evaluate", "dynamics", str(runs / "dynamics"), "--data", str(r / "free"),
                 "--constrained", str(r / "clut"), "--json", str(r / "dyn.json")]) == 0
    figs = json.loads((r / "dyn.json").read_text())
    assert figs["held_out_split"] and "ood_auroc" in figs and figs["error_1step_m"] > 0
    # a threshold that splits the tiny dataset into both classes
    assert main(["train", "classifier", "--data", str(r / "clut"), "--dynamics", str(runs / "dynamics"),
                 "--out", str(runs / "classifier"), "--quiet", *TINY, "threshold=0.03", "label_horizon=1"]) == 0
    assert main(["evaluate", "classifier", str(runs / "classifier"), "--data", str(r / "clut"),
                 "--json", str(r / "clf.json")]) == 0
    figs = json.loads((r / "clf.json").read_text())
    assert "nearest_neighbour" in figs["baselines"]  # found the dynamics' data through its run
    printed = capsys.readouterr().out  # the splits are printed, an empty one (no chained steps) too
    assert "by_clearance:" in printed and "by_window_step:" in printed
    assert [line.split()[1] for line in printed.splitlines() if line.startswith("chained")] == ["0"]
    assert main(["train", "recovery", "--data", str(r / "clut"), "--dynamics", str(runs / "dynamics"),
                 "--classifier", str(runs / "classifier"), "--out", str(runs / "recovery"), "--quiet",
                 *TINY, "n_samples=4", "stuck_threshold=1.0"]) == 0
    assert main(["evaluate", "recovery", str(runs / "recovery"), "--data", str(r / "clut"), "--states", "2"]) == 0
    out = printed + capsys.readouterr().out
    assert "trained dynamics" in out and "balanced_accuracy" in out and "escape_rate_network" in out


def test_errors_are_one_line(datasets, capsys, tmp_path):
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a checkpoint")
    assert main(["evaluate", "dynamics", str(bad), "--data", str(datasets / "free")]) == 1
    assert main(["train", "dynamics", "--data", str(datasets / "free"), "--out", str(tmp_path / "x"),
                 "widht=3"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("rope-planning evaluate: error:") and "not a readable" in err[0]
    assert err[1].startswith("rope-planning train: error: unknown dynamics config key")
