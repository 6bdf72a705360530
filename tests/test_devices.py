"""`--device`: cpu works end to end; cuda on a machine without CUDA is one error line (exit 1) before
any work; device names are checked. No GPU is needed (the CUDA run itself is scripts/bench/bench_planner.py's)."""

import numpy as np
import pytest
import torch

from rope_planning.cli.main import main
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.errors import RopePlanningError
from rope_planning.models.devices import resolve_device
from rope_planning.tasks import make_task

TINY = ["hidden=[8]", "train.max_epochs=1", "train.batch_size=16", "ensemble_size=2"]
NO_CUDA = pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")


@pytest.fixture(scope="module")
def free_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("devices")
    collect_dataset(make_task("dragging"), CollectConfig("free", 6, 3, seed=0, chunk_size=3), root / "free",
                    progress=False)
    return root / "free"


def test_device_names_are_checked():
    assert resolve_device("cpu") == "cpu" and resolve_device(" CPU ") == "cpu"
    for bad in ("gpu", "cuda:x", "cuda:-1", ""):
        with pytest.raises(RopePlanningError, match="unknown device"):
            resolve_device(bad)


@NO_CUDA
def test_cuda_without_cuda_is_one_line():
    with pytest.raises(RopePlanningError, match="CUDA is not available"):
        resolve_device("cuda")


def test_cpu_device_trains_evaluates_and_plans(free_data, tmp_path, capsys):
    run = tmp_path / "dynamics"
    assert main(["train", "dynamics", "--data", str(free_data), "--out", str(run), "--quiet", "--device", "cpu",
                 *TINY]) == 0
    assert main(["evaluate", "dynamics", str(run), "--data", str(free_data), "--device", "cpu"]) == 0
    from rope_planning.models import load_model_bundle

    task = make_task("dragging")
    bundle = load_model_bundle(tmp_path, task, device="cpu")
    assert bundle.dynamics.device.type == "cpu" and bundle.dynamics.to("cpu") is bundle.dynamics
    x = np.zeros((2, task.state_dim))
    assert bundle.dynamics.predict(x, np.zeros((2, task.action_dim))).shape == (2, task.state_dim)
    assert "trained dynamics" in capsys.readouterr().out


@NO_CUDA
def test_cuda_flag_without_cuda_fails_every_command_in_one_line(free_data, tmp_path, capsys):
    scene = tmp_path / "s.json"
    assert main(["scene", "--task", "dragging", "--kind", "free", "--seed", "0", "--out", str(scene)]) == 0
    capsys.readouterr()
    commands = {
        "train": ["train", "dynamics", "--data", str(free_data), "--out", str(tmp_path / "d"), "--device", "cuda"],
        "evaluate": ["evaluate", "dynamics", str(tmp_path / "missing"), "--data", str(free_data), "--device", "cuda"],
        "plan": ["plan", "--scene", str(scene), "--method", "no-classifier", "--device", "cuda"],
        "benchmark": ["benchmark", "--suite", "data/suites/dragging_quick", "--methods", "no-classifier",
                      "--out", str(tmp_path / "b"), "--device", "cuda:0"],
    }
    for name, argv in commands.items():
        assert main(argv) == 1, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"rope-planning {name}: error: device 'cuda"), err
        assert "CUDA is not available" in err[0]
    assert not (tmp_path / "d" / "model.safetensors").exists()  # nothing was trained
