"""Every `rope-planning evaluate ...` command of docs/models.md (code blocks and inline code spans) runs as
written on small data: the test works in a folder laid out as the docs' first block leaves it (runs/free,
runs/cluttered, runs/m/<model>, data/models -> the shipped models), with tiny collected datasets and tiny
trained runs; placeholders (RUN, HELDOUT, F, N, S, <task>, <a|b>) and the build's dataset paths
(runs/models/<task>/..., runs/models2/<task>/...) are replaced by those. No command needs an allow-list."""

import re
import shlex
from pathlib import Path

import pytest
import torch

from rope_planning.cli.main import main
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.tasks import make_task

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "models.md"
TINY = ["hidden=[16]", "train.max_epochs=2", "train.batch_size=16"]
ALLOWED_TO_FAIL: dict[str, str] = {}  # command -> why it cannot run on small data (none so far)


def doc_commands(text: str) -> list[str]:
    """The `rope-planning evaluate` commands of a markdown text, one line each, in order of appearance."""
    found, rest = [], []
    for i, part in enumerate(re.split(r"^```[^\n]*\n", text, flags=re.M)):
        if i % 2:  # inside a fenced block: continued lines joined, comments dropped
            for line in part.replace("\\\n", " ").splitlines():
                found.append(line.split(" #")[0].strip())
        else:
            rest.append(part)
    found += [span for span in re.findall(r"`([^`]+)`", "\n".join(rest))]
    return [" ".join(c.split()) for c in found if " ".join(c.split()).startswith("rope-planning evaluate ")]


def substituted(command: str, json_out: Path) -> list[str]:
    """The command's arguments (after `rope-planning`) with the small data and runs put in."""
    command = re.sub(r"<([^>|]+)\|[^>]+>", r"\1", command.replace("<task>", "dragging"))
    args = shlex.split(command.replace("[", " ").replace("]", " "))[1:]
    model = args[1]
    out = []
    for prev, arg in zip([None] + args, args):
        if arg == "RUN":
            arg = f"runs/m/{model}"
        elif prev == "--json" or arg == "F":
            arg = str(json_out)
        elif prev in ("--states",) and arg == "N":
            arg = "2"
        elif prev == "--seed" and arg == "S":
            arg = "0"
        elif prev in ("--data", "--constrained", "--free-data") and arg not in ("runs/free", "runs/cluttered"):
            arg = "runs/free" if Path(arg).name.endswith("free") else "runs/cluttered"
        elif prev in ("--dynamics", "--classifier") and not arg.startswith("data/models/"):
            arg = f"runs/m/{Path(arg).name}"
        out.append(arg)
    return out


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """runs/free, runs/cluttered (tiny), runs/m/{dynamics,full_dynamics,classifier,recovery} trained on them,
    data -> the checkout's data (the shipped models)."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("models_doc")
    task = make_task("dragging")
    collect_dataset(task, CollectConfig("free", 8, 4, seed=0, chunk_size=4), root / "runs/free", progress=False)
    collect_dataset(task, CollectConfig("cluttered", 8, 5, seed=1, chunk_size=4), root / "runs/cluttered",
                    progress=False)
    (root / "data").symlink_to(REPO / "data")
    m, free, clut = root / "runs/m", str(root / "runs/free"), str(root / "runs/cluttered")
    steps = [["dynamics", "--data", free, "--out", str(m / "dynamics"), "ensemble_size=2"],
             ["dynamics", "--data", clut, "--out", str(m / "full_dynamics"), "--config", "full_dynamics"],
             ["classifier", "--data", clut, "--dynamics", str(m / "dynamics"), "--out", str(m / "classifier"),
              "threshold=0.03", "label_horizon=1"],
             ["recovery", "--data", clut, "--dynamics", str(m / "dynamics"), "--classifier", str(m / "classifier"),
              "--out", str(m / "recovery"), "n_samples=4", "stuck_threshold=1.0"]]
    for step in steps:
        flags, overrides = [a for a in step if "=" not in a], [a for a in step if "=" in a]
        assert main(["train", *flags, "--quiet", *TINY, *overrides]) == 0, step
    return root


def test_the_doc_lists_the_evaluate_commands_of_every_model_and_the_shipped_ones():
    commands = doc_commands(DOC.read_text())
    assert len(commands) >= 10
    for model in ("dynamics", "classifier", "recovery"):
        assert any(c.startswith(f"rope-planning evaluate {model} ") for c in commands), model
    assert "rope-planning evaluate classifier data/models/dragging/classifier --data runs/cluttered" in commands
    assert not [c for c in commands if "--dynamics data/models" in c]  # the shipped models need no flag
    assert substituted("rope-planning evaluate recovery RUN --data HELDOUT [--states N] [--seed S]", Path("x.json")) \
        == ["evaluate", "recovery", "runs/m/recovery", "--data", "runs/cluttered", "--states", "2", "--seed", "0"]


@pytest.mark.parametrize("command", doc_commands(DOC.read_text()))
def test_every_evaluate_command_of_the_doc_runs_as_written(command, workspace, monkeypatch, tmp_path, capsys):
    if command in ALLOWED_TO_FAIL:
        pytest.skip(ALLOWED_TO_FAIL[command])
    monkeypatch.chdir(workspace)
    args = substituted(command, tmp_path / "figures.json")
    args += ["--quiet"] if args[1] == "recovery" else []  # the bars are tested in test_shipped_model_dependencies
    if args[1] == "classifier" and "--bootstrap" not in args:
        args += ["--bootstrap", "50"]  # the default 1000 resamples, sized down with the data
    code = main(args)
    err = capsys.readouterr().err
    assert code == 0, f"{' '.join(args)}: {err}"
    assert "error" not in err
    if "--json" in args:
        assert (tmp_path / "figures.json").stat().st_size > 0
