"""`rope-planning view`: a scene file or a dataset trajectory in meshcat (HTML page or live)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rope_planning.atomic_files import atomic_write_text
from rope_planning.cli.arg_types import add_mkdir, host, input_path, output_file_of, positive_float
from rope_planning.cli.scene_input import load_scene, scene_file
from rope_planning.errors import RopePlanningError
from rope_planning.scenes import Scene
from rope_planning.tasks import Task


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="show a scene or a dataset trajectory in meshcat (HTML page or live view)",
        description="Draw a scene (obstacles, goal, rope, grippers) and animate a dataset trajectory in\n"
                    "meshcat. With --html, write a self-contained page that opens in any browser with no\n"
                    "server; without it, serve a live view on 127.0.0.1 (this machine only; --host to\n"
                    "choose another interface) until Ctrl-C.",
        epilog="examples:\n  rope-planning view --scene scene.json --html scene.html\n"
               "  rope-planning view data/drag_cluttered --trajectory 3 --html traj3.html",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dataset", nargs="?", type=input_path, metavar="DIR", help="dataset directory (from `collect`)")
    p.add_argument("--scene", type=scene_file,
                   help="scene JSON file (from `scene`), or a shipped scene's name: demo_dragging, demo_dual, "
                        "dragging_quick/scene_000 (rope-planning shipped lists them)")
    p.add_argument("--trajectory", type=int, default=0, metavar="I",
                   help="trajectory index in DIR (default 0)")
    p.add_argument("--html", type=output_file_of(".html"), metavar="OUT.html",
                   help="write a self-contained HTML page here")
    add_mkdir(p)
    p.add_argument("--fps", type=positive_float, default=4.0, help="animation speed, states per second (default 4)")
    p.add_argument("--host", type=host, default="127.0.0.1",
                   help="live view: the address its web server listens on (default 127.0.0.1, reachable from "
                        "this machine only; 0.0.0.0 serves every interface, i.e. anyone on your network)")
    p.set_defaults(func=run)


def load_view(args: argparse.Namespace) -> tuple[Task, Scene, np.ndarray | None, str]:
    """(task, scene, states [T, S] or None, one-line description) for the command's arguments."""
    if (args.scene is None) == (args.dataset is None):
        raise RopePlanningError("give either --scene FILE or a dataset DIR (with --trajectory I)")
    if args.scene is not None:
        scene = load_scene(args.scene)
        task = scene.make_task()
        return task, scene, None, f"{task.name} scene {args.scene}, {len(scene.obstacles)} obstacles"
    from rope_planning.data import load_dataset

    ds = load_dataset(args.dataset)
    n = len(ds)
    if not 0 <= args.trajectory < n:
        raise RopePlanningError(f"trajectory {args.trajectory} out of range: {args.dataset} holds {n} "
                                f"trajectories (0..{n - 1})")
    scene = ds.scenes[args.trajectory]
    states = np.asarray(ds.states[args.trajectory], dtype=float)
    return ds.task, scene, states, (f"{ds.task.name} trajectory {args.trajectory} of {args.dataset}, "
                                    f"{len(states)} states, {len(scene.obstacles)} obstacles")


def run(args: argparse.Namespace) -> int:
    task, scene, states, what = load_view(args)
    if args.html is None:
        from rope_planning.viz import show_live

        print(f"serving {what}")
        show_live(task, scene, states, fps=args.fps, host=args.host)
        return 0
    from rope_planning.viz import scene_html

    source = ({"file": Path(args.scene).name} if args.scene is not None
              else {"dataset": f"{Path(args.dataset).name}, trajectory {args.trajectory}"})
    html = scene_html(task, scene, states, fps=args.fps, info=source)
    atomic_write_text(args.html, html)
    print(f"wrote {args.html} ({len(html) / 1e6:.1f} MB): {what}")
    return 0
