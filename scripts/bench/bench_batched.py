"""The batched RRT against OMPL's RRT and MPPI on the same learned models (`bench_planner.py --batched`).

  per extension     seconds per extension (child tried) of OMPL RRT and of batched_rrt at each batch size, on
                    one cluttered scene towards an unreachable goal for a fixed count of extensions, the
                    classifier evaluated on every transition (threshold -1: all accepted, so the tree grows)
  model evaluations transitions sent to the dynamics model per second of planning: the runs above, and
                    MPPI (pytorch_mppi, `mppi.samples` x `mppi.horizon` per pass) on the same model
  --profile         timers around each part of a batched_rrt run (per extension: nearest neighbour, gripper
                    validity, dynamics, classifier, the rest)
  time to a plan    CPU seconds (time.process_time: machine load changes it little) of method
                    `classifier` to its first exact plan on each scene of data/suites/<task>_quick, plan
                    only: attempts from the scene's start with seeds 0, 1, ... (as a trial's first
                    attempts) until one is exact, `limit` CPU s per scene (unsolved count as the limit)
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from rope_planning.atomic_files import atomic_write_text
from rope_planning.models.fast_inference import fast_dynamics
from rope_planning.planning import gated_extension
from rope_planning.planning.batched_rrt import BatchedRrtPlanner
from rope_planning.planning.config import PlannerConfig
from rope_planning.planning.methods import MethodContext, make_method
from rope_planning.planning.mppi_planner import MppiPlanner
from rope_planning.planning.ompl_planner import OmplPlanner
from rope_planning.planning.transition_gates import ClassifierGate
from rope_planning.planning.tree_neighbours import TreeNeighbours
from rope_planning.scenes.scene import Scene

from bench_planner import _timed  # this folder is on sys.path when these scripts run


def tree_run(task, scene, dyn, clf, config: PlannerConfig, extensions: int) -> dict[str, float]:
    """One gated tree run of `extensions` extensions -> s per extension, model evaluations per s."""
    unreachable = scene.goal + np.array([10.0, 10.0, 0.0])
    gate = ClassifierGate(clf, scene.obstacles, threshold=-1.0)
    planner = config.search.planner
    cls = BatchedRrtPlanner if planner == "batched_rrt" else OmplPlanner
    r = cls(task, scene.obstacles, unreachable, dyn, gate, config.search).plan(scene.start, math.inf,
                                                                        max_extensions=extensions)
    return {"ext_us": 1e6 * r.planning_time / r.stats["extensions"],
            "evals_per_s": r.stats["candidates"] / r.planning_time}


def mppi_run(task, scene, dyn, fast: bool) -> float:
    """Model evaluations (predicted states) per second of one MPPI plan call (`mppi.iterations` passes)."""
    config = PlannerConfig()
    planner = MppiPlanner(task, scene.obstacles, scene.goal, fast_dynamics(dyn) if fast else dyn, config.mppi)
    r = planner.plan(scene.start, math.inf, seed=0)
    return r.stats["passes"] * config.mppi.horizon * config.mppi.samples / r.planning_time


def quick_suite_scenes(task) -> list[Scene]:
    root = Path("data/suites") / f"{task.name}_quick"
    return [Scene.load(p) for p in sorted(root.glob("scene_*.json"))]


def time_to_plan(task, scene: Scene, models, config: PlannerConfig, limit: float, seed: int) -> dict[str, float]:
    """CPU s (and wall s) of method `classifier` to its first exact plan from the scene's start; attempt
    i has seed `seed` + i, as in a trial of that seed."""
    ctx = MethodContext(task, scene, models, config, scene.collision_world(), np.random.default_rng(0))
    search, _ = make_method("classifier").build(ctx)
    c0, w0 = time.process_time(), time.perf_counter()
    attempts, extensions, solved = 0, 0, False
    while not solved and time.process_time() - c0 < limit:
        left = limit - (time.process_time() - c0)
        r = search.plan(scene.start, min(config.trial.attempt_time_s, left), seed=seed + attempts,
                        clock=time.process_time)
        attempts += 1
        extensions += r.stats["extensions"]
        solved = r.status == "exact"
    cpu = time.process_time() - c0
    return {"cpu_s": cpu if solved else limit, "wall_s": time.perf_counter() - w0, "solved": solved,
            "attempts": attempts, "extensions": extensions}


def variants(batches: list[int], fractions: list[float]) -> dict[str, PlannerConfig]:
    out = {"ompl": PlannerConfig(planner="RRT")}
    for b in batches:
        for f in fractions:
            out[f"batched{b}_f{f:g}"] = PlannerConfig(planner="batched_rrt", batch_size=b, batch_tree_fraction=f)
    return out


def run_batched(task, dyn, clf, models, scene, extensions: int, batches: list[int], fractions: list[float],
                limit: float, repeats: int, seeds: list[int]) -> dict[str, object]:
    """All figures of the module docstring; prints them as it goes."""
    rows: dict[str, list[float]] = {}
    configs = variants(batches, fractions)
    for _ in range(repeats):  # interleaved rounds: machine noise hits every variant alike
        for key, config in configs.items():
            for k, v in tree_run(task, scene, dyn, clf, config, extensions).items():
                rows.setdefault(f"{key}_{k}", []).append(v)
        rows.setdefault("mppi_torch_evals_per_s", []).append(mppi_run(task, scene, dyn, fast=False))
        rows.setdefault("mppi_fast_evals_per_s", []).append(mppi_run(task, scene, dyn, fast=True))
    fig: dict[str, object] = {k: float(np.median(v)) for k, v in rows.items()}
    batched = [k for k in configs if k != "ompl"]
    print(f"per extension ({extensions} extensions, median of {repeats}): OMPL RRT {fig['ompl_ext_us']:.0f} us; "
          + ", ".join(f"{k}: {fig[f'{k}_ext_us']:.0f} us" for k in batched))
    print(f"model evaluations per s: OMPL RRT {fig['ompl_evals_per_s']:.0f}; "
          + ", ".join(f"{k}: {fig[f'{k}_evals_per_s']:.0f}" for k in batched)
          + f"; MPPI torch {fig['mppi_torch_evals_per_s']:.0f}, MPPI numpy twin {fig['mppi_fast_evals_per_s']:.0f}",
          flush=True)
    scenes = quick_suite_scenes(task) if limit > 0 else []
    for key, config in configs.items() if scenes else []:
        runs = [time_to_plan(task, s, models, config, limit, seed) for seed in seeds for s in scenes]
        cpu = [r["cpu_s"] for r in runs]
        fig[f"{key}_plan"] = runs
        fig[f"{key}_plan_median_cpu_s"] = float(np.median(cpu))
        fig[f"{key}_plan_mean_cpu_s"] = float(np.mean(cpu))
        print(f"classifier, {key}: CPU s to an exact plan per (seed, scene) " + " ".join(f"{c:.2f}" for c in cpu)
              + f"; median {np.median(cpu):.2f} s, mean {np.mean(cpu):.2f} s, solved "
              f"{sum(r['solved'] for r in runs)}/{len(runs)}, attempts " + " ".join(str(r["attempts"]) for r in runs)
              + ", wall s " + " ".join(f"{r['wall_s']:.1f}" for r in runs), flush=True)
    return fig


def profile_batched(task, scene, dyn, clf, extensions: int) -> dict[str, float]:
    """Microseconds per extension in each part of a default batched_rrt run (as `tree_run`)."""
    totals: dict[str, float] = {}
    gate = ClassifierGate(clf, scene.obstacles, threshold=-1.0)
    planner = BatchedRrtPlanner(task, scene.obstacles, scene.goal + np.array([10.0, 10.0, 0.0]), dyn, gate,
                                PlannerConfig(planner="batched_rrt").search)
    saved = TreeNeighbours.nearest, gated_extension.check_many
    try:
        _timed(TreeNeighbours, "nearest", totals, "nearest neighbour")
        _timed(gated_extension, "check_many", totals, "gripper validity")
        _timed(planner.extender, "predict", totals, "dynamics")
        _timed(planner.extender.gate, "accept", totals, "classifier")
        r = planner.plan(scene.start, math.inf, max_extensions=extensions)
    finally:
        TreeNeighbours.nearest, gated_extension.check_many = saved
    n = r.stats["extensions"]
    us = {k: 1e6 * v / n for k, v in totals.items()}
    us["rest (sampling, clipping, bounds, booking, tree)"] = 1e6 * r.planning_time / n - sum(us.values())
    us["total"] = 1e6 * r.planning_time / n
    return us


def batched_main(args, task, scene, dyn, clf, source: str, ref_us: float) -> int:
    """`bench_planner.py --batched`: every figure above beside `ref_us`, the bare torch forward at batch 1."""
    from rope_planning.models import default_models_dir, load_model_bundle

    load = os.getloadavg()
    print(f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; "
          f"bare torch dynamics forward, batch 1: {ref_us:.0f} us")
    models = load_model_bundle(args.models or default_models_dir(task.name), task)
    fig = run_batched(task, dyn, clf, models, scene, args.extensions, args.batches, args.fractions, args.plan_limit,
                      args.repeats, args.plan_seeds)
    if args.profile:
        us = profile_batched(task, scene, dyn, clf, args.extensions)
        fig |= {f"profile_batched_{k}_us": v for k, v in us.items()}
        print("profile, batched_rrt (us per extension): " + ", ".join(f"{k} {v:.0f}" for k, v in us.items()))
    fig |= {"dynamics_b1_us": ref_us, "load_before": list(load), "load_after": list(os.getloadavg())}
    print(f"per extension / bare forward: OMPL RRT {fig['ompl_ext_us'] / ref_us:.2f}x; "
          + ", ".join(f"{k[:-7]}: {v / ref_us:.2f}x" for k, v in fig.items()
                      if k.startswith("batched") and k.endswith("_ext_us"))
          + f"; load average after {fig['load_after'][0]:.1f}")
    if args.json:
        atomic_write_text(args.json, json.dumps({"task": task.name, "models": source, **fig}, indent=1) + "\n")
    return 0
