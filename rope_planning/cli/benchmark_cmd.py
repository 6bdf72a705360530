"""`rope-planning benchmark` (run a suite x methods, resumably) and `rope-planning suite` (make one)."""

from __future__ import annotations

import argparse
import sys

from rope_planning.benchmark.runner import ERRORS_FILE, TRIALS_FILE, run_benchmark
from rope_planning.benchmark.suites import FULL_SUITE_SIZE, SUITE_FIRST_SEED, load_suite, make_suite
from rope_planning.benchmark.trial_functions import BUILTIN_TRIALS, resolve_trial_function
from rope_planning.models.devices import resolve_device
from rope_planning.cli.arg_types import input_path, nonnegative_int, output_dir, positive_float, positive_int, task_name
from rope_planning.cli.planner_options import add_config_options, resolve_planner_config
from rope_planning.cli.scene_input import models_path
from rope_planning.errors import RopePlanningError
from rope_planning.cli.backend_options import add_backend_arguments, backend_config
from rope_planning.run_folders import BENCHMARK_RUN, claim_output_folder
from rope_planning.shipped_files import resolve_suite
from rope_planning.tasks import task_names


def add_parser(sub: argparse._SubParsersAction) -> None:
    _add_benchmark_parser(sub)
    _add_suite_parser(sub)


def _add_benchmark_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "benchmark",
        help="run every (scene, method) trial of a test suite, in parallel, resumably",
        description="Run each method once on each scene of a suite. Every finished trial is "
        f"appended to OUT/{TRIALS_FILE}; rerun the same command to resume a killed "
        "run (finished trials are never repeated). Summarise with "
        "`rope-planning report OUT`.",
    )
    p.add_argument(
        "--task", type=task_name, default=None,
        help=f"task name ({', '.join(task_names())}); default: the suite's own task; a different task is refused"
    )
    p.add_argument("--suite", required=True, type=input_path,
                   help="suite folder (e.g. data/suites/dragging), or the name of a shipped suite (dragging, "
                        "dragging_quick, dual, dual_quick: found from any directory, see rope_planning.shipped_files)")
    p.add_argument(
        "--methods",
        required=True,
        help="comma-separated method names, e.g. classifier+recovery,no-classifier",
    )
    p.add_argument(
        "--budget",
        type=positive_float,
        default=180.0,
        metavar="SECONDS",
        help="seconds of planning plus execution per trial, on the --budget-clock (default 180)",
    )
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="run seed: every method gets the same seed on a scene")
    p.add_argument("--out", required=True, type=output_dir,
                   help="run folder: new or empty (created), or a benchmark run folder (resumed)")
    p.add_argument(
        "--max-scenes",
        type=int,
        help="only the first N scenes of the suite (default: all; more can be added later into the same --out)",
    )
    p.add_argument("--models", type=models_path,
                   help="trained model folder (DIR/dynamics, DIR/classifier, DIR/recovery, as `plan --models`; or "
                        "shipped models by name: dragging, dual) instead of the task's shipped defaults")
    p.add_argument(
        "--trial",
        default="planner",
        help=f"trial function: {', '.join(BUILTIN_TRIALS)} (synthetic/noop plan nothing: for "
        "testing and overhead), or MODULE:FUNCTION",
    )
    add_config_options(p)
    p.add_argument("--device", default="cpu",
                   help="torch device of the models in every worker: cpu, cuda or cuda:N (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--fresh-process", action="store_true",
                   help="run every trial in a new worker process, so no trial sees state another left behind "
                        "(OMPL's random generator takes one seed per process); costs a few seconds per trial")
    add_backend_arguments(p)
    p.set_defaults(func=run)


def _add_suite_parser(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser(
        "suite",
        help="generate a fixed, seeded test-scene suite",
        description="Write N cluttered scenes with seeds FIRST_SEED, FIRST_SEED+1, ... and a "
        "suite.json manifest with their checksums. The same arguments always give "
        "the same files.",
    )
    s.add_argument("--task", required=True, type=task_name, help=f"task name ({', '.join(task_names())})")
    s.add_argument(
        "--scenes", type=positive_int, default=FULL_SUITE_SIZE, help=f"number of scenes (default {FULL_SUITE_SIZE})"
    )
    s.add_argument("--first-seed", type=nonnegative_int, default=SUITE_FIRST_SEED,
                   help="seed of the first scene; scene i has seed FIRST_SEED + i")
    s.add_argument("--out", required=True, type=output_dir, help="suite folder to write")
    s.set_defaults(func=run_suite)


def run(args: argparse.Namespace) -> int:
    claim_output_folder(args.out, BENCHMARK_RUN)  # before the suite and models load (run_benchmark checks again)
    args.suite = resolve_suite(args.suite)
    suite = load_suite(args.suite)
    if args.task is not None and suite.task != args.task:
        raise RopePlanningError(f"suite {args.suite} holds {suite.task!r} scenes, not {args.task!r}; drop --task "
                                "(it defaults to the suite's task) or give a matching one")
    for name, why in suite.skipped:  # bad scene files: named, left out, listed in run.json
        print(f"rope-planning benchmark: skipping scene {name}: {why}", file=sys.stderr)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if args.max_scenes is not None and args.max_scenes < 1:
        raise RopePlanningError(f"--max-scenes must be at least 1, got {args.max_scenes}")
    config = resolve_planner_config(args)  # the planner settings every trial runs with (stored in run.json)
    if args.trial != "planner" and (args.config or args.overrides or args.budget_clock):
        raise RopePlanningError("--config, --set and --budget-clock set the planner; they apply to --trial planner "
                                "only")
    trial_fn = resolve_trial_function(args.trial, args.models and str(args.models), config, resolve_device(args.device))
    trial_fn.check_methods(methods)
    summary = run_benchmark(
        suite,
        methods,
        args.out,
        trial_fn,
        trial_function_name=args.trial,
        budget_s=args.budget,
        seed=args.seed,
        backend=backend_config(args),
        max_scenes=args.max_scenes,
        progress=not args.quiet,
    )
    done = summary.already_done + summary.finished
    print(
        f"{args.out}: {done}/{summary.total} trials finished ({summary.finished} now, "
        f"{summary.already_done} before) in {summary.wall_s:.1f} wall s; report: rope-planning report {args.out}"
    )
    if summary.errors:
        print(
            f"rope-planning benchmark: {summary.errors} trial(s) failed (raised, or their worker process died), "
            f"see {args.out / ERRORS_FILE}; "
            "rerun the same command to retry them",
            file=sys.stderr,
        )
        return 1
    return 0


def run_suite(args: argparse.Namespace) -> int:
    suite = make_suite(args.task, args.out, n_scenes=args.scenes, first_seed=args.first_seed)
    print(
        f"wrote {args.out}: {len(suite)} {suite.task} scenes (seeds {args.first_seed}-"
        f"{args.first_seed + len(suite) - 1}), suite id {suite.suite_id}"
    )
    return 0
