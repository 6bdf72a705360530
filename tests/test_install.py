"""The installed package finds its shipped files by one rule (rope_planning/shipped_files.py); a wheel
holds them and runs outside the checkout (slow: scripts/check_install.py, which CI also runs)."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from rope_planning.cli.demo_cmd import demo_scene_path
from rope_planning.errors import RopePlanningError
from rope_planning.models import default_models_dir
from rope_planning.shipped_files import SHIPPED_DIR, resolve_suite, shipped_suite_names

REPO = Path(__file__).resolve().parent.parent


def test_shipped_dir_is_the_checkouts_data_folder():
    assert SHIPPED_DIR == (REPO / "data").resolve()
    assert (default_models_dir("dual") / "dynamics" / "model.safetensors").is_file()
    assert default_models_dir("dragging").is_relative_to(SHIPPED_DIR)
    assert demo_scene_path("dragging").is_file() and demo_scene_path("dual").is_relative_to(SHIPPED_DIR)


def test_shipped_suite_by_name_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert {"dragging", "dragging_quick", "dual", "dual_quick"} <= set(shipped_suite_names())
    assert resolve_suite("dual_quick") == SHIPPED_DIR / "suites" / "dual_quick"
    (tmp_path / "dual_quick").mkdir()  # a folder of that name here wins
    assert resolve_suite("dual_quick") == Path("dual_quick")
    with pytest.raises(RopePlanningError, match="no shipped suite of that name"):
        resolve_suite("no_such_suite")


def test_package_data_patterns_cover_every_shipped_file():
    """What pyproject's package-data globs take into the wheel is every file of data/{models,scenes,suites}."""
    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    patterns = setuptools["package-data"]["rope_planning"]
    package = REPO / "rope_planning"
    taken = {p.resolve() for pattern in patterns for p in package.glob(pattern) if p.is_file()}
    shipped = {p.resolve() for part in ("models", "scenes", "suites") for p in (REPO / "data" / part).rglob("*")
               if p.is_file()}
    assert shipped and shipped <= taken


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "scripts" / "check_install.py"), "--workdir", str(tmp_path)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "the installed wheel works outside the checkout" in proc.stdout


@pytest.mark.slow
def test_check_install_passes_when_run_from_a_non_editable_install(tmp_path):
    """Run by the python of a venv holding the wheel as a plain package (what `pip install .` gives),
    check_install builds and checks its own wheel: pip installs it although a rope_planning of the same
    version is seen through the reused site-packages, and the new venv imports its own copy (issue 22 item 5)."""
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        import check_install
    finally:
        sys.path.remove(str(REPO / "scripts"))
    python = check_install.make_venv(tmp_path / "installed", check_install.build_wheel(tmp_path / "dist", False))
    where = subprocess.run([str(python), "-c", "import rope_planning; print(rope_planning.__file__)"],
                           capture_output=True, text=True, cwd=tmp_path, check=True).stdout.strip()
    assert Path(where).is_relative_to(tmp_path / "installed")  # a non-editable install runs the script
    proc = subprocess.run([str(python), str(REPO / "scripts" / "check_install.py"), "--no-build-isolation",
                           "--workdir", str(tmp_path / "check")], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "FAILED" not in proc.stderr and proc.stdout.endswith("the installed wheel works outside the checkout\n")
