"""`rope-planning plan`: plan, execute, recover and replan one scene; write the record and a replay."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rope_planning.atomic_files import atomic_write_text
from rope_planning.cli.arg_types import (
    add_mkdir,
    nonnegative_int,
    output_file_of,
    positive_float,
    positive_int,
    task_name,
)
from rope_planning.cli.planner_options import add_config_options, resolve_planner_config
from rope_planning.cli.scene_input import load_scene, models_path, scene_file
from rope_planning.errors import RopePlanningError
from rope_planning.planning import (PLANNER_NAMES, PlannerConfig, TrialRecord, TrialSpec, TrialTrace, method_names,
                                    run_trial)
from rope_planning.models.devices import resolve_device
from rope_planning.models.interfaces import ModelSet
from rope_planning.planning.methods import Method, make_method
from rope_planning.planning.problem_checks import check_problem
from rope_planning.scenes import Scene
from rope_planning.tasks import Task, task_names
from rope_planning.version import provenance

if TYPE_CHECKING:
    from rope_planning.models.bundle import ModelBundle


def add_planner_options(p: argparse.ArgumentParser, budget: float) -> None:
    defaults = PlannerConfig()
    p.add_argument("--method", default="classifier+recovery", help=f"one of: {', '.join(method_names())}")
    p.add_argument("--budget", type=positive_float, default=budget, metavar="SECONDS",
                   help=f"seconds of planning plus execution per trial, on the --budget-clock (default {budget:g})")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="seed of the trial's random numbers (OMPL sampling, recovery actions): same seed, same "
                        "trial apart from timings (with --budget-clock extensions: the same record, byte for byte)")
    p.add_argument("--planner", choices=PLANNER_NAMES, default=None,
                   help=f"OMPL control planner (RRT, KPIECE1, EST; SST is not offered: the ompl 2.0.1 bindings cannot "
                        f"build it) or batched_rrt, the numpy RRT growing many children per model call "
                        f"(docs/planning.md) "
                        f"(default: {defaults.search.planner})")
    p.add_argument("--attempt-time", type=positive_float, default=None, metavar="SECONDS",
                   help=f"planning time limit of one attempt in seconds, also capped by the budget left "
                        f"(default: {defaults.trial.attempt_time_s:g})")
    p.add_argument("--candidates", type=positive_int, default=None,
                   help=f"candidate controls evaluated per tree extension in one batched model call "
                        f"(default: {defaults.search.candidates_per_extension})")
    p.add_argument("--threads", type=positive_int, default=1,
                   help="torch CPU threads (default 1: the planner's small batches run fastest on one)")
    p.add_argument("--device", default="cpu",
                   help="torch device of the models: cpu, cuda or cuda:N (default cpu; the planner's batch-1 "
                        "calls use CPU numpy copies of the weights either way)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_config_options(p)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan and execute one scene (progress, JSON record, HTML replay)",
                       description="Plan with the learned models, execute open loop in MuJoCo, measure, recover "
                                   "when not progressing, and replan until the goal or the budget is reached.")
    p.add_argument("--task", type=task_name, default=None,
                   help=f"task name ({', '.join(task_names())}); default: the scene's own task (with the scene's "
                        "task_config); a different task is refused")
    p.add_argument("--scene", required=True, type=scene_file,
                   help="scene JSON file (rope-planning scene), or a shipped scene's name: demo_dragging, demo_dual, "
                        "SUITE/scene_NNN such as dragging_quick/scene_000 (rope-planning shipped lists them)")
    p.add_argument("--models", type=models_path,
                   help="directory of trained models: DIR/dynamics, DIR/classifier, DIR/recovery (run folders of "
                        "`train --out DIR/<name>`; any may be absent if the method does not use it), or DIR/<name>"
                        ".safetensors, or shipped models by name (dragging, dual); default: the shipped models of "
                        "the scene's task")
    p.add_argument("--record", type=output_file_of(".json"), help="write the trial record (JSON) here")
    p.add_argument("--html", type=output_file_of(".html"), help="write a self-contained meshcat HTML replay here")
    add_mkdir(p)
    add_planner_options(p, budget=180.0)
    p.set_defaults(func=run)


def planner_config(args: argparse.Namespace) -> PlannerConfig:
    """The PlannerConfig the options ask for (defaults <- --config <- --planner/--attempt-time/
    --candidates <- --budget-clock <- --set); also applies --threads."""
    import torch

    flags: dict[str, Any] = {}
    if args.planner is not None:
        flags["planner"] = args.planner
    if args.attempt_time is not None:
        flags["attempt_time_s"] = args.attempt_time
    if args.candidates is not None:
        flags["candidates_per_extension"] = args.candidates
    config = resolve_planner_config(args, flags)
    torch.set_num_threads(max(1, args.threads))
    return config


def trial_spec(args: argparse.Namespace, config: PlannerConfig) -> TrialSpec:
    """The trial `--method --budget --seed` ask for, with the resolved planner `config`."""
    return TrialSpec(args.method, args.budget, args.seed, config)


def load_models(task: Task, directory: Path | None) -> ModelBundle:
    """The learned models of `directory` (default: the task's shipped ones), checked against `task`."""
    from rope_planning.models import default_models_dir, load_model_bundle

    return load_model_bundle(directory or default_models_dir(task.name), task)


def spent_text(record: TrialRecord) -> str:
    """'12.3/60 robot s' (used/budget on the budget's clock), or the extensions used under an extensions budget."""
    if record.time_spent is None:
        return f"{record.extensions_used} extensions"
    return f"{record.time_spent:.1f}/{record.budget_s:g} {record.budget_clock} s"


def replay_html(task: Task, scene: Scene, trace: TrialTrace, record: TrialRecord | None = None) -> str:
    from rope_planning.viz import plan_html
    from rope_planning.viz.page_panels import outcome_html

    edges = [e for e in trace.tree_edges if len(e)]
    plans = [p for p in trace.planned_states if len(p) > 1]
    info = {} if record is None else {
        **({"file": Path(record.scene_file).name} if record.scene_file else {}),
        "method": record.method,
        "outcome": outcome_html(record.success, ("" if record.success else f"{record.stop_reason}, ")
                                + f"final distance {record.final_distance:.3f} m, {record.n_attempts} attempts, "
                                  f"{spent_text(record)}"),
    }
    return plan_html(task, scene, np.concatenate(edges) if edges else None,
                     np.concatenate(plans) if plans else None, np.stack(trace.executed_states), info=info)


def plan_scene(task: Task, scene: Scene, scene_file: str | None, spec: TrialSpec, models: ModelSet,
               record_path: Path | None, html_path: Path | None, quiet: bool = False) -> TrialRecord:
    """Run the trial `spec` asks for, print progress, write the record and replay where asked. The
    command has checked the problem and the models already (`check_scene_and_models`): not again here."""
    trace = TrialTrace() if html_path else None
    progress = None if quiet else (lambda line: print(f"  {line}", flush=True))
    record = run_trial(task, scene, spec, models, progress=progress, trace=trace, scene_file=scene_file, checked=True)
    verdict = "reached the goal" if record.success else f"stopped ({record.stop_reason})"
    print(f"{task.name} / {spec.method}: {verdict}: distance {record.initial_distance:.3f} -> "
          f"{record.final_distance:.3f} m, {record.n_attempts} attempts, {record.n_recoveries} recoveries, "
          f"{spent_text(record)}", flush=True)
    if record_path:
        record_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(record_path, json.dumps({**record.to_dict(), "provenance": provenance()}, indent=1) + "\n")
        print(f"  record: {record_path}")
    if html_path and trace is not None:
        html_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(html_path, replay_html(task, scene, trace, record))
        print(f"  replay: {html_path}")
    return record


def scene_task(scene: Scene, requested: str | None, where: str) -> Task:
    """The task a scene is planned with: the scene's own (its `task_config` when it has one); a
    `requested` task name that disagrees is refused in one line."""
    if requested is not None and requested != scene.task:
        raise RopePlanningError(f"{where} is a {scene.task!r} scene, not {requested!r}; drop --task (it defaults "
                                "to the scene's task) or give a matching one")
    return scene.make_task()


def check_scene_and_models(task: Task, scene: Scene, method: Method, directory: Path | None,
                           device: str = "cpu") -> ModelBundle:
    """Check the problem (before any model is loaded), load the models of `directory` onto `device` and
    check them for `method`: the one place a command checks a trial, so each check runs once."""
    check_problem(task, scene)
    models = load_models(task, directory)
    if device != "cpu":
        models.to(device)
    method.check_models(models, task)
    return models


def run(args: argparse.Namespace) -> int:
    method = make_method(args.method)  # unknown method: refused before anything is loaded
    config = planner_config(args)
    device = resolve_device(args.device)
    scene = load_scene(args.scene)
    task = scene_task(scene, args.task, str(args.scene))
    models = check_scene_and_models(task, scene, method, args.models, device)
    plan_scene(task, scene, str(args.scene), trial_spec(args, config), models, args.record, args.html, args.quiet)
    return 0
