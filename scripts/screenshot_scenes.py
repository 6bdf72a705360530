"""Render one cluttered scene per task to HTML (rope-planning's meshcat export) and PNG (headless Chromium).

    python scripts/screenshot_scenes.py                      # docs/images/{dragging,dual}_scene.png
    python scripts/screenshot_scenes.py --check-animation    # also prove the replay animation plays
    python scripts/screenshot_scenes.py --page p.html docs/images/plan_dual_blocked.png  # also any saved page
    python scripts/screenshot_scenes.py --page r.html docs/images/report_page.png --page-size 1200 1700

Needs Debian's Chromium (`apt-get install -y chromium`); software WebGL (SwiftShader) is enough.
The HTML pages go to --html-dir (default build/screenshots/); open them in any browser.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from rope_planning.atomic_files import atomic_write_text
from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks.feasibility import sample_valid_action
from rope_planning.tasks import make_task
from rope_planning.viz import scene_html

SCENES = {"dragging": 1, "dual": 1}  # task -> seed of the cluttered scene shown in the README
ROOT = Path(__file__).resolve().parent.parent


def screenshot(chromium: str, html: Path, png: Path, size: tuple[int, int] = (1200, 900),
               virtual_ms: int = 8000) -> None:
    """Render `html` to `png` in headless Chromium after `virtual_ms` of virtual time."""
    with tempfile.TemporaryDirectory() as profile:
        cmd = [chromium, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--disable-background-networking", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
               f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
               f"--virtual-time-budget={virtual_ms}", f"--screenshot={png}", html.resolve().as_uri()]
        result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if result.returncode != 0 or not png.exists():
        raise RuntimeError(f"chromium failed on {html}: {result.stderr.strip()[-500:]}")


def random_trajectory(task_name: str, seed: int, steps: int) -> tuple[object, object, np.ndarray]:
    """(task, scene, states [steps+1, S]) of random valid actions in the cluttered scene `seed`."""
    task = make_task(task_name)
    scene = generate_scene(task, "cluttered", seed)
    env = RopeEnv(task, scene)
    state, _ = env.reset()
    rng, world = np.random.default_rng(seed), scene.collision_world()
    states, previous = [state], None
    for _ in range(steps):
        previous = sample_valid_action(task, states[-1], rng, world, previous, 0.8)
        state, *_ = env.step(previous)
        states.append(state)
    return task, scene, np.array(states)


def check_animation(chromium: str, html_dir: Path) -> bool:
    """Screenshot a trajectory replay at two playback times; True when the rope moved between them."""
    task, scene, states = random_trajectory("dragging", SCENES["dragging"], 12)
    page = html_dir / "dragging_trajectory.html"
    atomic_write_text(page, scene_html(task, scene, states, fps=4.0))
    shots = []
    for ms in (1200, 3200):
        png = html_dir / f"dragging_trajectory_{ms}ms.png"
        screenshot(chromium, page, png, virtual_ms=ms)
        shots.append(np.asarray(Image.open(png).convert("RGB"), dtype=int))
    changed = int((np.abs(shots[0] - shots[1]).sum(axis=2) > 30).sum())
    print(f"animation check: {page} ({len(states)} states at 4 fps), "
          f"{changed} pixels differ between t=1.2 s and t=3.2 s")
    return changed > 500


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out-dir", type=Path, default=ROOT / "docs" / "images", help="where the PNGs go")
    parser.add_argument("--html-dir", type=Path, default=ROOT / "build" / "screenshots")
    parser.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    parser.add_argument("--check-animation", action="store_true",
                        help="also render a trajectory replay twice and check that the rope moves")
    parser.add_argument("--page", nargs=2, action="append", default=[], metavar=("HTML", "PNG"),
                        help="also screenshot a page saved by rope-planning (plan/report --html) to PNG")
    parser.add_argument("--page-size", type=int, nargs=2, default=(1200, 900), metavar=("W", "H"),
                        help="window size of the --page shots (default 1200 900; the report page: 1200 1700)")
    args = parser.parse_args()
    if not args.chromium:
        print("screenshot_scenes: chromium not found (Debian: apt-get install -y chromium)", file=sys.stderr)
        return 1
    args.out_dir.mkdir(parents=True, exist_ok=True)
    args.html_dir.mkdir(parents=True, exist_ok=True)
    for name, seed in SCENES.items():
        task = make_task(name)
        scene = generate_scene(task, "cluttered", seed)
        page = args.html_dir / f"{name}_scene.html"
        atomic_write_text(page, scene_html(task, scene))
        png = args.out_dir / f"{name}_scene.png"
        screenshot(args.chromium, page, png)
        print(f"{name}: seed {seed}, {len(scene.obstacles)} obstacles -> {page}, {png}")
    for html, png in args.page:
        screenshot(args.chromium, Path(html), Path(png), tuple(args.page_size))
        print(f"{html} -> {png}")
    if args.check_animation and not check_animation(args.chromium, args.html_dir):
        print("screenshot_scenes: the replay did not animate", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
