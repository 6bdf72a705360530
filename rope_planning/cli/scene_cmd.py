"""`rope-planning scene`: generate a seeded scene file (and optionally its MJCF)."""

from __future__ import annotations

import argparse

from rope_planning.atomic_files import atomic_write_text
from rope_planning.cli.arg_types import add_mkdir, nonnegative_int, output_file, output_file_of, task_name
from rope_planning.scenes import SCENE_KINDS, generate_scene
from rope_planning.sim.mjcf_builder import export_mjcf
from rope_planning.tasks import make_task, task_names


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scene", help="generate a seeded scene (obstacles, start, goal) as JSON",
                       description="Generate a scene from a seed; the same seed always gives the same scene.")
    p.add_argument("--task", required=True, type=task_name, help=f"task name ({', '.join(task_names())})")
    p.add_argument("--kind", choices=SCENE_KINDS, default="cluttered",
                   help="free: no obstacles; cluttered: random obstacles; blocked: cluttered with the goal "
                   "at least 0.35 m away behind an obstacle (test scenes)")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="scene seed: the same task, kind and seed always give the same scene")
    p.add_argument("--out", required=True, type=output_file, help="scene JSON file to write")
    p.add_argument("--mjcf", type=output_file_of(".xml"), help="also write the scene's MuJoCo model (MJCF) here")
    add_mkdir(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    task = make_task(args.task)
    scene = generate_scene(task, args.kind, args.seed)
    scene.save(args.out)
    msg = f"wrote {args.out}: {task.name}, {args.kind}, seed {args.seed}, {len(scene.obstacles)} obstacles"
    if args.mjcf:
        atomic_write_text(args.mjcf, export_mjcf(task, scene.obstacles, scene.start, scene.goal,
                                                 model_name=args.out.stem))
        msg += f"; MJCF {args.mjcf}"
    print(msg)
    return 0
