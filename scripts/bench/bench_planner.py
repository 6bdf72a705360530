"""Planner speed: the cost of one gated RRT extension against the bare model forward, and whether
evaluating k candidate controls per extension in one batched call plans faster.

    python scripts/bench/bench_planner.py --task dragging --scenes 0 --profile     # about 1 minute on 2 cores
    python scripts/bench/bench_planner.py --task dual --models data/models/dual
    python scripts/bench/bench_planner.py --task dragging --batched  # batched_rrt vs OMPL RRT vs MPPI: bench_batched.py

Measured (median of `--repeats` rounds, interleaved so machine noise hits every variant alike):
  model forward    the bare torch dynamics.predict (the reference for the targets), and dynamics + classifier
                   (predict_with_uncertainty + p_reliable with that disagreement), batch 1 and batch k,
                   through torch and through the numpy twins (models/fast_inference.py)
  trivial RRT      OMPL control RRT whose Python propagator only copies the state (in C++) and adds the
                   control: the OMPL + callback floor
  gated RRT        the planner's own extension (validity, dynamics, classifier, conversion) on the scene,
                   towards an unreachable goal, for `--extensions` extensions (a fixed tree size: OMPL's
                   nearest-neighbour query grows with the tree, so a fixed time would favour slow variants);
                   "torch" = the reference path (fast=False), "fast" = the default numpy path
  --profile        per-extension timers around each part of the fast and the torch planner (state
                   transfer, gripper validity, dynamics, classifier, the rest of the extension, OMPL)
  --device         also time the torch paths on these devices (default: cpu, plus cuda when present)
  k candidates     time to an exact plan for each k (--ks) over seeded cluttered scenes: the tree uses the
                   kinematic follow-the-leader rope, gated by "reliable = the predicted rope stays 3 cm off
                   obstacles", while the learned networks run on the same batches so every call costs what
                   it costs in a real plan
Without trained models (`--models` absent and nothing in data/models/<task>) untrained networks of the
default configurations stand in: their timing is the same, their answers are not used.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from rope_planning.atomic_files import atomic_write_text
from rope_planning.planning import ompl_quiet  # noqa: F401  (before ompl)
from ompl import base as ob  # noqa: E402
from ompl import control as oc  # noqa: E402
from rope_planning.geometry.sdf import scene_sdf  # noqa: E402
from rope_planning.models.fast_classifier import fast_classifier  # noqa: E402
from rope_planning.models.fast_inference import fast_dynamics  # noqa: E402
from rope_planning.planning.config import PlannerConfig  # noqa: E402
from rope_planning.planning.kinematic_models import FollowTheLeaderDynamics  # noqa: E402
from rope_planning.planning.ompl_planner import OmplPlanner, ompl_spaces, seed_ompl, state_bounds  # noqa: E402
from rope_planning.planning.ompl_state_io import StateIO  # noqa: E402
from rope_planning.planning.transition_gates import ClassifierGate  # noqa: E402
from rope_planning.scenes import generate_scene  # noqa: E402
from rope_planning.tasks import make_task  # noqa: E402


def load_networks(task, models: Path | None):
    """(dynamics, classifier, description): trained ones when found, else untrained stand-ins."""
    from rope_planning.models import default_models_dir, load_model_bundle
    from rope_planning.models.classifier import LearnedClassifier
    from rope_planning.models.config import ClassifierConfig, DynamicsConfig
    from rope_planning.models.dynamics import LearnedDynamics

    directory = models or default_models_dir(task.name)
    if directory.is_dir():
        bundle = load_model_bundle(directory, task)
        if bundle.dynamics is not None and bundle.classifier is not None:
            return bundle.dynamics, bundle.classifier, f"trained models from {directory}"
    dyn = LearnedDynamics(task, DynamicsConfig())
    clf = LearnedClassifier(task, ClassifierConfig(), threshold=task.label_threshold)
    return dyn, clf, "untrained default-config networks"


def per_call(fn, n: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def model_forward(task, scene, dyn, clf, batch: int, n: int = 200) -> dict[str, float]:
    """Seconds per call on `batch` transitions: bare torch dynamics.predict ("dynamics"), torch
    dynamics + classifier as the planner calls them ("both"), and the numpy twins of both ("fast")."""
    rng = np.random.default_rng(0)
    x = np.repeat(scene.start[None], batch, 0)
    a = np.stack([task.sample_action(rng) for _ in range(batch)])
    fd, fc = fast_dynamics(dyn), fast_classifier(clf)
    extra = {"disagreement": None} if getattr(clf, "needs_disagreement", False) else None

    def both(d, c):
        if extra is None:
            return c.p_reliable(x, a, d.predict(x, a, scene.obstacles), scene.obstacles)
        pred, dis = d.predict_with_uncertainty(x, a, scene.obstacles)
        return c.p_reliable(x, a, pred, scene.obstacles, disagreement=dis)
    return {"dynamics": per_call(lambda: dyn.predict(x, a, scene.obstacles), n),
            "fast_dynamics": per_call(lambda: fd.predict_with_uncertainty(x, a, scene.obstacles), n),
            "both": per_call(lambda: both(dyn, clf), n), "fast_both": per_call(lambda: both(fd, fc), n)}


def trivial_rrt(task, extensions: int) -> float:
    """Seconds per extension of OMPL control RRT with a Python propagator that only copies the state
    (in C++) and adds the control, stopped by a Python condition as the planner is."""
    A = task.action_dim
    lo, hi = state_bounds(task)
    space, cspace = ompl_spaces(task, lo, hi)
    si = oc.SpaceInformation(space, cspace)
    calls = [0]

    def propagate(start, control, duration, result):
        calls[0] += 1
        space.copyState(result, start)
        for i in range(A):
            result[i] = start[i] + control[i]

    si.setStatePropagator(propagate)
    si.setStateValidityChecker(lambda s: s[0] == s[0])
    si.setPropagationStepSize(1.0)
    si.setMinMaxControlDuration(1, 1)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    io = StateIO(space, task.state_dim)
    st = si.allocState()
    io.write(st, (lo + hi) / 2)
    pdef.addStartState(st)
    goal = si.allocState()
    io.write(goal, hi)
    pdef.setGoalState(goal, 1e-3)
    planner = oc.RRT(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    t = time.perf_counter()
    planner.solve(ob.PlannerTerminationCondition(lambda: calls[0] >= extensions))
    return (time.perf_counter() - t) / calls[0]


def gated_planner(task, scene, dyn, clf, k: int, fast: bool) -> OmplPlanner:
    """The gated planner towards an unreachable goal; the classifier is evaluated, every transition accepted."""
    unreachable = scene.goal + np.array([10.0, 10.0, 0.0])
    gate = ClassifierGate(clf, scene.obstacles, threshold=-1.0, fast=fast)
    search = PlannerConfig(candidates_per_extension=k).search
    planner = OmplPlanner(task, scene.obstacles, unreachable, dyn, gate, search)
    if not fast:
        planner.extender.dynamics = dyn
    return planner


def gated_rrt(task, scene, dyn, clf, k: int, extensions: int, fast: bool = True) -> float:
    """Seconds per extension of the gated planner over `extensions` extensions."""
    planner = gated_planner(task, scene, dyn, clf, k, fast)
    r = planner.plan(scene.start, math.inf, max_extensions=extensions)
    return r.planning_time / r.stats["extensions"]


def _timed(obj, name: str, totals: dict[str, float], key: str) -> None:
    """Wrap `obj.name` so that every call adds its seconds to `totals[key]` (also used by bench_batched.py)."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - t
    setattr(obj, name, wrapper)


def profile_extension(task, scene, dyn, clf, extensions: int, fast: bool) -> dict[str, float]:
    """Microseconds per extension in each part of the k = 1 gated planner (timers around the parts)."""
    planner = gated_planner(task, scene, dyn, clf, 1, fast)
    parts = ("transfer", "validity", "dynamics", "classifier", "propagate")
    totals = dict.fromkeys(parts, 0.0)
    ext = planner.extender
    _timed(planner, "_read", totals, "transfer")
    _timed(planner, "_write", totals, "transfer")
    _timed(ext.clearance, "check", totals, "validity")
    _timed(ext.dynamics, "predict_with_uncertainty", totals, "dynamics")
    _timed(ext.dynamics, "predict", totals, "dynamics")
    _timed(ext.gate, "accept", totals, "classifier")
    _timed(planner, "_propagate", totals, "propagate")
    r = planner.plan(scene.start, math.inf, max_extensions=extensions)
    n = r.stats["extensions"]
    us = {key: 1e6 * v / n for key, v in totals.items()}
    us["rest of the extension"] = us["propagate"] - sum(us[p] for p in parts[:-1])
    us["OMPL (NN, sampling, callbacks)"] = 1e6 * r.planning_time / n - us["propagate"]
    us["total"] = 1e6 * r.planning_time / n
    del us["propagate"]
    return us


class CostedKinematics:
    """Follow-the-leader predictions at the cost of the learned dynamics (its fast path, run on the same batch)."""

    def __init__(self, task, dyn):
        self.kin, self.dyn, self.task_name = FollowTheLeaderDynamics(task), fast_dynamics(dyn), task.name

    def predict(self, states, actions, obstacles=None):
        self.dyn.predict(states, actions, obstacles)
        return self.kin.predict(states, actions, obstacles)

    def predict_with_uncertainty(self, states, actions, obstacles=None):
        _, disagreement = self.dyn.predict_with_uncertainty(states, actions, obstacles)
        return self.kin.predict(states, actions, obstacles), disagreement


class ClearanceClassifier:
    """p = 1 when the predicted rope keeps `margin` m off every obstacle, else 0; costs the learned one
    (its fast path, fed the disagreement when it uses one)."""

    def __init__(self, task, clf, margin: float = 0.03):
        self.task, self.clf, self.margin, self.task_name = task, fast_classifier(clf), margin, task.name
        self.needs_disagreement = bool(getattr(clf, "needs_disagreement", False))

    def p_reliable(self, states, actions, predicted, obstacles, disagreement=None):
        if self.needs_disagreement:
            self.clf.p_reliable(states, actions, predicted, obstacles, disagreement=disagreement)
        else:
            self.clf.p_reliable(states, actions, predicted, obstacles)
        if not obstacles:
            return np.ones(len(states))
        d = scene_sdf(self.task.rope_points(predicted), obstacles).min(axis=-1)
        return (d >= self.task.rope.radius + self.margin).astype(float)


def time_to_plan(task, dyn, clf, k: int, scene_seeds: list[int], limit: float) -> list[float]:
    """Seconds to an exact plan per scene (limit when none was found)."""
    out = []
    for seed in scene_seeds:
        scene = generate_scene(task, "cluttered", seed)
        gate = ClassifierGate(ClearanceClassifier(task, clf), scene.obstacles, 0.5)
        config = PlannerConfig(candidates_per_extension=k, max_consecutive_rejections=10 ** 6)
        planner = OmplPlanner(task, scene.obstacles, scene.goal, CostedKinematics(task, dyn), gate, config.search)
        r = planner.plan(scene.start, limit, seed=seed)
        out.append(r.planning_time if r.status == "exact" else limit)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="dragging", choices=["dragging", "dual"])
    p.add_argument("--models", type=Path, help="models directory (default: data/models/<task> if present)")
    p.add_argument("--extensions", type=int, default=3000, help="extensions per extension-cost measurement")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--profile", action="store_true", help="per-extension timers of the fast and the torch planner")
    p.add_argument("--device", nargs="+", help="devices of the torch paths (default: cpu, and cuda when present)")
    p.add_argument("--scenes", type=int, default=16, help="scenes for the k-candidates time-to-plan test (0: skip)")
    p.add_argument("--limit", type=float, default=6.0, help="planning time limit per scene (s)")
    p.add_argument("--ks", type=int, nargs="+", default=[1, 4], help="k values of the time-to-plan test")
    p.add_argument("--batched", action="store_true", help="only the batched_rrt figures (bench_batched.py)")
    p.add_argument("--batches", type=int, nargs="+", default=[64], help="batched_rrt batch sizes")
    p.add_argument("--fractions", type=float, nargs="+", default=[0.25], help="batched_rrt batch_tree_fraction values")
    p.add_argument("--plan-seeds", type=int, nargs="+", default=[0], help="--batched: trial seeds per scene")
    p.add_argument("--plan-limit", type=float, default=20.0,
                   help="--batched: CPU s per quick-suite scene for the time to a plan (0: skip)")
    p.add_argument("--json", type=Path, help="also write the figures here")
    args = p.parse_args()
    torch.set_num_threads(1)
    seed_ompl(0)
    task = make_task(args.task)
    scene = generate_scene(task, "cluttered", 0)
    dyn, clf, source = load_networks(task, args.models)
    devices = args.device or ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    print(f"task {task.name}; {source}; torch threads 1; torch devices {', '.join(devices)}")
    if args.batched:
        from bench_batched import batched_main  # this folder is on sys.path when this script runs

        ref = float(np.median([1e6 * model_forward(task, scene, dyn, clf, 1)["dynamics"] for _ in range(args.repeats)]))
        return batched_main(args, task, scene, dyn, clf, source, ref)
    ks = (1, 2, 4, 8)
    rows: dict[str, list[float]] = {}

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(value)
    for _ in range(args.repeats):
        for dev in devices:
            d, c = dyn.to(dev), clf.to(dev)
            for k in ks:
                for name, sec in model_forward(task, scene, d, c, k).items():
                    if dev == "cpu" or not name.startswith("fast"):
                        add(f"{name}_b{k}_us" + ("" if dev == "cpu" else f"_{dev}"), 1e6 * sec)
            if dev != "cpu":
                add(f"gated_torch_k1_us_{dev}", 1e6 * gated_rrt(task, scene, d, c, 1, args.extensions, fast=False))
        dyn, clf = dyn.to("cpu"), clf.to("cpu")
        add("trivial_us", 1e6 * trivial_rrt(task, args.extensions))
        add("gated_torch_k1_us", 1e6 * gated_rrt(task, scene, dyn, clf, 1, args.extensions, fast=False))
        for k in (1, 4):
            add(f"gated_fast_k{k}_us", 1e6 * gated_rrt(task, scene, dyn, clf, k, args.extensions))
        # the target's ratio from the round's own figures (robust to load changing between rounds)
        add("gated_fast_k1_over_dynamics", rows["gated_fast_k1_us"][-1] / rows["dynamics_b1_us"][-1])
        add("gated_torch_k1_over_dynamics", rows["gated_torch_k1_us"][-1] / rows["dynamics_b1_us"][-1])
    fig = {key: float(np.median(v)) for key, v in rows.items()}
    ranges = {key: (float(min(v)), float(max(v))) for key, v in rows.items()}
    print(f"bare torch dynamics forward (the reference), batch 1: {fig['dynamics_b1_us']:.0f} us; "
          + ", ".join(f"batch {k}: {fig[f'dynamics_b{k}_us']:.0f} us" for k in ks[1:]))
    for name, label in (("both", "torch dynamics + classifier"), ("fast_dynamics", "numpy dynamics (with spread)"),
                        ("fast_both", "numpy dynamics + classifier")):
        print(f"{label}, batch 1: {fig[f'{name}_b1_us']:.0f} us; "
              + ", ".join(f"batch {k}: {fig[f'{name}_b{k}_us']:.0f} us" for k in ks[1:]))
    for dev in devices[1:]:
        print(f"{dev}: torch dynamics forward batch 1: {fig[f'dynamics_b1_us_{dev}']:.0f} us, dynamics + "
              f"classifier {fig[f'both_b1_us_{dev}']:.0f} us; gated extension (torch path) "
              f"{fig[f'gated_torch_k1_us_{dev}']:.0f} us")
    print(f"trivial-propagator OMPL RRT ({args.extensions} extensions): {fig['trivial_us']:.0f} us per extension")
    for name in ("gated_torch_k1", "gated_fast_k1", "gated_fast_k4"):
        print(f"{name.replace('_', ' ')}: {fig[f'{name}_us']:.0f} us per extension")
    for name in ("gated_torch_k1", "gated_fast_k1"):
        lo, hi = ranges[f"{name}_over_dynamics"]
        print(f"{name.replace('_', ' ')} / bare torch dynamics forward: {fig[f'{name}_over_dynamics']:.2f}x "
              f"(rounds {lo:.2f}-{hi:.2f}x; target <= 2.5x)")
    if args.profile:
        for fast in (True, False):
            us = profile_extension(task, scene, dyn, clf, args.extensions, fast)
            fig.update({f"profile_{'fast' if fast else 'torch'}_{key}_us": v for key, v in us.items()})
            print(f"profile, {'fast' if fast else 'torch'} path (us per extension): "
                  + ", ".join(f"{key} {v:.0f}" for key, v in us.items()))
    seeds = list(range(args.scenes))
    for k in args.ks if seeds else []:
        times = np.array(time_to_plan(task, dyn, clf, k, seeds, args.limit))
        fig[f"plan_k{k}_median_s"] = float(np.median(times))
        fig[f"plan_k{k}_mean_s"] = float(times.mean())
        fig[f"plan_k{k}_solved"] = int((times < args.limit).sum())
        print(f"k={k}: time to an exact plan median {np.median(times):.2f} s, mean {times.mean():.2f} s "
              f"(unsolved count as {args.limit:.0f} s), solved {fig[f'plan_k{k}_solved']}/{len(seeds)}", flush=True)
    if args.json:
        out = {"task": task.name, "models": source, "ranges": ranges, **fig}
        atomic_write_text(args.json, json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
