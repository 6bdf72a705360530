"""Check that a non-editable install works: build the wheel, check what it holds, install it into a
fresh virtual environment and run the command from a directory outside the checkout.

    python scripts/check_install.py [--demo] [--workdir DIR] [--no-build-isolation]

1. `pip wheel . --no-deps` (pip fetches the build backend, setuptools, for its isolated build;
   `--no-build-isolation` uses this environment's, which then must be setuptools >= 77);
2. the wheel holds every shipped file of data/models, data/scenes and data/suites under
   rope_planning/shipped/ (rope_planning/shipped_files.py), and the config presets;
3. a fresh venv (no pip, no packages of its own) that reuses this environment's dependencies
   through a .pth file (every site-packages folder on this interpreter's sys.path, those its own .pth
   files add included), with the wheel installed by `pip --python VENV install --no-deps --no-index
   --ignore-installed`: this environment's own rope_planning may be seen through the .pth file (a
   non-editable install is a plain package in site-packages; an editable one is not seen, .pth files of
   a folder added that way are not run), so pip must not take it for the wheel, and the venv's own
   site-packages comes first on sys.path, so the wheel's package is the one imported (step 4 checks it);
4. from an empty directory outside the checkout: the installed package is the one imported, its
   default models are the wheel's, `rope-planning demo --help`, `scene` and `plan` (default models,
   2 s budget) run; with --demo also `rope-planning demo --budget 3`.

Prints one line per step; exit 1 (with the failing step) when something does not hold.
"""

from __future__ import annotations

import argparse
import json
import os
import site
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SHIPPED = ("models", "scenes", "suites")


class CheckFailed(Exception):
    pass


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 600) -> str:
    started = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise CheckFailed(f"{' '.join(cmd)} (in {cwd}) exited {proc.returncode}:\n{proc.stdout[-2000:]}"
                          f"\n{proc.stderr[-3000:]}")
    print(f"  ok ({time.perf_counter() - started:.1f} s): {' '.join(str(c) for c in cmd[-6:])}", flush=True)
    return proc.stdout


def build_wheel(out: Path, isolated: bool = True) -> Path:
    _run([sys.executable, "-m", "pip", "wheel", ".", "--no-deps", *([] if isolated else ["--no-build-isolation"]),
          "-q", "-w", str(out)], REPO)
    wheels = sorted(out.glob("rope_planning-*.whl"))
    if len(wheels) != 1:
        raise CheckFailed(f"expected one wheel in {out}, found {[w.name for w in wheels]}")
    return wheels[0]


def check_wheel_contents(wheel: Path) -> int:
    """Every shipped file of data/ is in the wheel under rope_planning/shipped/; returns their count."""
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"rope_planning/shipped/{p.relative_to(REPO / 'data').as_posix()}"
                for part in SHIPPED for p in (REPO / "data" / part).rglob("*") if p.is_file()}
    expected |= {f"rope_planning/configs/{p.name}" for p in (REPO / "rope_planning" / "configs").glob("*.yaml")}
    missing = sorted(expected - names)
    if missing:
        raise CheckFailed(f"{wheel.name} lacks {len(missing)} shipped file(s), e.g. {missing[:3]}")
    for needed in ("models/dragging/dynamics/model.safetensors", "models/dual/classifier/model.safetensors",
                   "scenes/demo_dragging.json", "suites/dragging_quick/suite.json"):
        if f"rope_planning/shipped/{needed}" not in names:
            raise CheckFailed(f"{wheel.name} lacks rope_planning/shipped/{needed}")
    print(f"  ok: {wheel.name} holds the {len(expected)} shipped files and presets", flush=True)
    return len(expected)


def dependency_folders() -> list[str]:
    """This environment's site-packages folders, those on sys.path through .pth files included (where a
    venv reuses another's packages that way, as this script's own venvs do)."""
    own = [*site.getsitepackages(), sysconfig.get_path("purelib"), sysconfig.get_path("platlib")]
    added = [p for p in sys.path if Path(p).name in ("site-packages", "dist-packages") and Path(p).is_dir()]
    return list(dict.fromkeys(own + added))


def make_venv(root: Path, wheel: Path) -> Path:
    """A venv without packages of its own that sees this environment's site-packages; returns its python."""
    _run([sys.executable, "-m", "venv", "--without-pip", str(root)], REPO)
    python = root / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    (purelib / "_rope_planning_parent_env.pth").write_text("".join(f"{p}\n" for p in dependency_folders()))
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
          "--ignore-installed", "-q", str(wheel)], REPO)
    return python


def check_installed(python: Path, work: Path, demo: bool) -> None:
    venv = python.parent.parent
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{python.parent}{os.pathsep}{env.get('PATH', '')}"
    probe = ("import json, rope_planning; from rope_planning.models import default_models_dir as d; "
             "print(json.dumps([rope_planning.__file__, str(d('dragging'))]))")
    where = json.loads(_run([str(python), "-c", probe], work, env))
    for path in where:
        if not Path(path).resolve().is_relative_to(venv.resolve()):
            raise CheckFailed(f"the installed package should be used, but {path} is outside {venv}")
    if not (Path(where[1]) / "dynamics" / "model.safetensors").is_file():
        raise CheckFailed(f"no default dynamics model in {where[1]}")
    cli = str(python.parent / "rope-planning")
    _run([cli, "demo", "--help"], work, env)
    _run([cli, "scene", "--task", "dragging", "--kind", "blocked", "--seed", "1", "--out", "s.json"], work, env)
    _run([cli, "plan", "--scene", "s.json", "--budget", "2", "--record", "r.json", "--quiet"], work, env)
    record = json.loads((work / "r.json").read_text())
    if record.get("method") != "classifier+recovery" or not record.get("attempts"):
        raise CheckFailed(f"plan wrote no planning attempt: {sorted(record)}")
    if demo:
        _run([cli, "demo", "--budget", "3", "--out", "demo_out", "--quiet"], work, env)
        for name in ("dragging_record.json", "dual_record.json", "dragging_replay.html", "dual_replay.html"):
            if not (work / "demo_out" / name).is_file():
                raise CheckFailed(f"demo wrote no demo_out/{name}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demo", action="store_true", help="also run `rope-planning demo --budget 3` (~1 min)")
    parser.add_argument("--workdir", type=Path, help="folder to build in (default: a temporary one, removed)")
    parser.add_argument("--no-build-isolation", action="store_true",
                        help="build with this environment's setuptools (no download)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rope_install_") as tmp:
        root = args.workdir or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        work = root / "elsewhere"
        work.mkdir(exist_ok=True)
        try:
            print("check_install: building the wheel", flush=True)
            wheel = build_wheel(root / "dist", isolated=not args.no_build_isolation)
            check_wheel_contents(wheel)
            print("check_install: installing it into a fresh venv", flush=True)
            python = make_venv(root / "venv", wheel)
            print(f"check_install: running it from {work}", flush=True)
            check_installed(python, work, args.demo)
        except (CheckFailed, subprocess.TimeoutExpired) as e:
            print(f"check_install: FAILED: {e}", file=sys.stderr)
            return 1
    print("check_install: the installed wheel works outside the checkout")
    return 0


if __name__ == "__main__":
    sys.exit(main())
