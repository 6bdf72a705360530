"""`rope-planning evaluate {dynamics,classifier,recovery}`: figures of a trained run on a dataset."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_write_text
from rope_planning.cli.arg_types import (add_mkdir, input_path, nonnegative_int, output_file_of, positive_float,
                                         positive_int)
from rope_planning.cli.scene_input import run_path
from rope_planning.models.devices import resolve_device
from rope_planning.learning.run_paths import dependency


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="evaluate a trained dynamics, classifier or recovery run",
                       description="Evaluate on the held-out part of DIR when DIR is the run's training "
                                   "dataset, else on all of it.")
    kinds = p.add_subparsers(dest="model", metavar="MODEL", required=True)

    d = kinds.add_parser("dynamics", help="1-step / multi-step error, NLL, calibration, OOD AUROC")
    d.add_argument("--constrained", type=input_path,
                   help="constrained dataset: AUROC of the model's uncertainty, free (0) vs constrained (1)")
    d.add_argument("--horizon", type=positive_int, default=10, help="open-loop steps of the multi-step error")
    d.set_defaults(func=run_dynamics)

    c = kinds.add_parser("classifier", help="accuracy, balanced accuracy, precision/recall, AUROC, ECE, "
                                            "baselines, cost per query")
    c.add_argument("--dynamics", type=run_path, help="dynamics run (default: the one it was trained with)")
    c.add_argument("--free-data", type=input_path,
                   help="the dynamics' training data, for the nearest-neighbour baseline (default: recorded)")
    c.add_argument("--bootstrap", type=nonnegative_int, default=1000,
                   help="trajectory-bootstrap resamples for the 95 %% intervals (0: none; default 1000)")
    c.add_argument("--label-horizon", type=positive_int,
                   help="open-loop steps per labelled window (default: the classifier's training horizon)")
    c.add_argument("--start-threshold", type=positive_float,
                   help="keep windows whose start agrees within this (m; default: the classifier's training value)")
    c.set_defaults(func=run_classifier)

    r = kinds.add_parser("recovery", help="escape rate of the network's action vs a random valid action and "
                                          "a model-based choice: bootstrap CIs, exact McNemar p")
    r.add_argument("--dynamics", type=run_path, help="dynamics run (default: the one it was trained with)")
    r.add_argument("--classifier", type=run_path, help="classifier run (default: the one it was trained with)")
    r.add_argument("--states", type=positive_int, default=100, help="held-out stuck states to simulate")
    r.add_argument("--seed", type=int, default=0, help="seed of the state draw and of the sampled actions")
    r.add_argument("--no-model-based", action="store_true",
                   help="skip the dynamics + classifier chooser baseline (32x32 predictions per state)")
    r.add_argument("--quiet", action="store_true", help="no progress bars (they go to stderr)")
    r.set_defaults(func=run_recovery)

    for k in (d, c, r):
        k.add_argument("run", type=run_path, help="run directory or checkpoint, or a shipped run by name "
                                                  "(dragging/classifier; rope-planning shipped)")
        k.add_argument("--data", required=True, type=input_path, help="dataset directory")
        k.add_argument("--json", type=output_file_of(".json"), help="also write the figures to this JSON file")
        add_mkdir(k)
        k.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads (default 1)")
        k.add_argument("--device", default="cpu", help="torch device: cpu, cuda or cuda:N (default cpu)")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _report(figures: dict[str, Any], path: Path | None) -> int:
    flat = {k: v for k, v in figures.items() if not isinstance(v, dict)}
    for k, v in flat.items():
        print(f"{k:32s} {_fmt(v)}")
    tables = {k: v for k, v in figures.items() if isinstance(v, dict)}
    if tables:
        columns = {"classifier": tables.get("classifier", {}), **tables.get("baselines", {})}
        if "classifier_uncalibrated" in tables:
            columns = {"classifier_uncalibrated": tables["classifier_uncalibrated"], **columns}
        metrics = ["accuracy", "balanced_accuracy", "precision", "recall", "auroc", "ece"]
        print(f"\n{'':22s}" + "".join(f"{m:>19s}" for m in metrics))
        for name, row in columns.items():
            print(f"{name:22s}" + "".join(f"{_fmt(row.get(m, float('nan'))):>19s}" for m in metrics))
        if "bootstrap" in tables:
            _print_bootstrap(tables["bootstrap"], metrics)
        for split in ("by_window_step", "by_clearance"):
            if split in tables:
                _print_split(split, tables[split])
    if path:
        atomic_write_text(path, json.dumps(figures, indent=1, default=float) + "\n")
        print(f"\nwrote {path}")
    return 0


def _print_split(name: str, rows: dict[str, Any]) -> None:
    print(f"\n{name}: n, share reliable, median error (m), AUROC of the classifier / of the disagreement")
    for part, r in rows.items():
        ci = r.get("classifier_auroc_ci")
        print(f"{part:22s}{r['n']:>8d}{_fmt(r['positive_fraction']):>10s}{_fmt(r['median_error_m']):>10s}"
              f"{_fmt(r['classifier_auroc']):>10s}" + (f" [{_fmt(ci[0])}, {_fmt(ci[1])}]" if ci else "")
              + f"  / {_fmt(r['disagreement_auroc'])}")


def _print_bootstrap(boot: dict[str, Any], metrics: list[str]) -> None:
    print(f"\n{100 * boot['level']:.0f} % intervals, {boot['resamples']} resamples of {boot['trajectories']} "
          "trajectories (with all their transitions)")
    for name, row in {"classifier": boot["classifier"], **boot["baselines"]}.items():
        print(f"{name:22s}" + "".join(f"{'[' + ', '.join(_fmt(v) for v in row[m]) + ']' if m in row else '':>19s}"
                                      for m in metrics))
    print("\nclassifier minus baseline (paired, same resamples)")
    for name, row in boot["paired_difference"].items():
        print(f"{name:22s}" + "".join(f"  {m} {row[m]['difference']:+.3f} [{row[m]['ci'][0]:+.3f}, "
                                      f"{row[m]['ci'][1]:+.3f}]" for m in row))


def run_dynamics(args: argparse.Namespace) -> int:
    import torch  # lazy: --help and the other commands start without torch

    from rope_planning.models.dynamics import load_dynamics
    from rope_planning.learning.dynamics_evaluation import evaluate_dynamics
    from rope_planning.data.dataset import load_dataset

    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    data = load_dataset(args.data)
    model = load_dynamics(args.run, data.task).to(device)
    constrained = load_dataset(args.constrained) if args.constrained else None
    return _report(evaluate_dynamics(model, data, constrained, args.horizon), args.json)


def run_classifier(args: argparse.Namespace) -> int:
    import torch  # lazy: --help and the other commands start without torch

    from rope_planning.models.classifier import load_classifier
    from rope_planning.learning.classifier_evaluation import evaluate_classifier, nearest_neighbour_data
    from rope_planning.models.dynamics import load_dynamics
    from rope_planning.data.dataset import load_dataset

    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    data = load_dataset(args.data)
    dynamics_run = dependency(args.run, "dynamics", args.dynamics)
    dynamics = load_dynamics(dynamics_run, data.task).to(device)
    clf = load_classifier(args.run, data.task, dynamics).to(device)
    free_path, skipped = nearest_neighbour_data(dynamics_run, args.free_data)
    if skipped:
        print(skipped, file=sys.stderr)
    free = load_dataset(free_path) if free_path else None
    return _report(evaluate_classifier(clf, dynamics, data, free, args.bootstrap,
                                       args.label_horizon, args.start_threshold), args.json)


def run_recovery(args: argparse.Namespace) -> int:
    import torch  # lazy: --help and the other commands start without torch

    from rope_planning.models.classifier import load_classifier
    from rope_planning.models.dynamics import load_dynamics
    from rope_planning.models.recovery import load_recovery
    from rope_planning.learning.recovery_training import evaluate_recovery
    from rope_planning.data.dataset import load_dataset

    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    data = load_dataset(args.data)
    dynamics = load_dynamics(dependency(args.run, "dynamics", args.dynamics), data.task).to(device)
    clf = load_classifier(dependency(args.run, "classifier", args.classifier), data.task, dynamics).to(device)
    model = load_recovery(args.run, data.task).to(device)
    return _report(evaluate_recovery(model, dynamics, clf, data, args.states, args.seed, not args.no_model_based,
                                     progress=not args.quiet), args.json)
