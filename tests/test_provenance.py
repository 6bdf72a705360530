"""What code produced a result: `provenance()` (package version, git revision and dirty flag of a checkout,
mujoco/ompl/torch versions) is stored in run.json's sessions, on every trials line, in `plan --record`
files and in dataset manifests, and never blocks a resume."""

import json
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import rope_planning.version as version
from rope_planning.benchmark import runner
from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite, make_suite
from rope_planning.benchmark.trial_functions import noop_trial
from rope_planning.data import CollectConfig, collect_dataset, load_dataset
from rope_planning.data import dataset_format
from rope_planning.planning.trial import TrialRecord
from rope_planning.version import LIBRARIES, provenance

REPO = Path(__file__).resolve().parent.parent
KEYS = ["package_version", "git_revision", "git_dirty", *LIBRARIES]
OTHER = {**provenance(), "git_revision": "0" * 40, "torch": "0.0.0"}  # another commit and torch build


def _installed(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def test_provenance_names_the_checkout_and_the_libraries():
    p = provenance()
    assert list(p) == KEYS and p["package_version"] == version.__version__
    assert all(p[name] == _installed(name) for name in LIBRARIES)
    if (REPO / ".git").exists() and shutil.which("git"):
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True)
        assert p["git_revision"] == head.stdout.strip() and isinstance(p["git_dirty"], bool)
    p["torch"] = "changed"
    assert provenance()["torch"] == _installed("torch")  # a copy: the cached value cannot be changed


def test_provenance_imports_none_of_the_libraries():
    code = ("import sys\nfrom rope_planning.version import provenance\nprovenance()\n"
            "print(sorted(m for m in ('torch', 'mujoco', 'ompl') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert done.stdout.strip() == "[]", done.stderr


def test_git_state_of_a_checkout_clean_dirty_and_absent(tmp_path, monkeypatch):
    if not shutil.which("git"):
        pytest.skip("git is not installed")
    repo = tmp_path / "checkout"
    repo.mkdir()
    (repo / "pyproject.toml").write_text("[project]\nname = 'x'\n")

    def git(*args):
        subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args], check=True,
                       capture_output=True)

    git("init", "-q")
    git("add", "pyproject.toml")
    git("commit", "-q", "-m", "one")
    head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert version._git_state(repo) == (head, False)
    (repo / "untracked.txt").write_text("not part of the code")
    assert version._git_state(repo) == (head, False)
    (repo / "pyproject.toml").write_text("[project]\nname = 'y'\n")
    assert version._git_state(repo) == (head, True)
    assert not (repo / ".git" / "index.lock").exists()
    monkeypatch.setenv("PATH", str(tmp_path / "no-bin"))  # git missing: no revision, no failure
    assert version._git_state(repo) == (None, None)
    monkeypatch.undo()
    shutil.rmtree(repo / ".git")  # an installed package: no checkout around it
    assert version._git_state(repo) == (None, None)


@pytest.fixture
def suite(tmp_path):
    make_suite("dragging", tmp_path / "suite", n_scenes=2)
    return load_suite(tmp_path / "suite")


def _lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]


def test_run_header_and_trial_lines_carry_it_and_a_resume_from_other_code_goes_on(suite, tmp_path, monkeypatch):
    out = tmp_path / "run"
    run_benchmark(suite, ["a"], out, noop_trial, "noop", budget_s=0.0, progress=False)
    header = json.loads((out / "run.json").read_text())
    assert header["sessions"][0]["provenance"] == provenance()
    assert "git_revision" not in header  # not a fixed setting of the run
    assert [e["provenance"] for e in _lines(out)] == [provenance()] * 2
    monkeypatch.setattr(runner, "provenance", lambda: dict(OTHER))
    summary = run_benchmark(suite, ["a", "b"], out, noop_trial, "noop", budget_s=0.0, progress=False)
    assert summary.finished == 2  # resumed: the new method's trials, under the other revision
    sessions = json.loads((out / "run.json").read_text())["sessions"]
    assert [s["provenance"] for s in sessions] == [provenance(), OTHER]
    assert [(e["method"], e["provenance"]) for e in _lines(out)] == [("a", provenance())] * 2 + [("b", OTHER)] * 2


def test_plan_record_carries_it_and_reads_back(tmp_path, monkeypatch):
    from rope_planning.cli import plan_cmd
    from rope_planning.planning import PlannerConfig, TrialSpec
    from rope_planning.scenes import generate_scene
    from rope_planning.tasks import make_task

    rec = TrialRecord(method="classifier", task="dragging", scene_file=None, scene_seed=1, scene_kind="cluttered",
                      seed=0, budget_s=10.0, success=True, stop_reason="reached", initial_distance=0.4,
                      final_distance=0.01, time_spent=1.0, planning_time=0.5, execution_time=0.5)
    monkeypatch.setattr(plan_cmd, "run_trial", lambda *a, **k: rec)
    task = make_task("dragging")
    path = tmp_path / "record.json"
    plan_cmd.plan_scene(task, generate_scene(task, "cluttered", 0), None, TrialSpec("classifier", 10.0, 0,
                        PlannerConfig()), None, path, None, quiet=True)
    written = json.loads(path.read_text())
    assert written["provenance"] == provenance()
    assert TrialRecord.from_dict(written) == rec
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]  # written through a temporary file


def test_dataset_manifest_lists_every_session_that_wrote_it(tmp_path, monkeypatch):
    from rope_planning.tasks import make_task

    out = tmp_path / "ds"
    collect_dataset(make_task("dragging"), CollectConfig("free", 2, 3, seed=1, chunk_size=2), out, progress=False)
    first = json.loads((out / "manifest.json").read_text())
    assert first["provenance"] == [provenance()]
    monkeypatch.setattr(dataset_format, "provenance", lambda: dict(OTHER))
    collect_dataset(make_task("dragging"), CollectConfig("free", 4, 3, seed=1, chunk_size=2), out, progress=False)
    grown = json.loads((out / "manifest.json").read_text())
    assert grown["provenance"] == [provenance(), OTHER]
    assert len(load_dataset(out)) == 4
