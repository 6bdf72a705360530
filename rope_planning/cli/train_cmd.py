"""`rope-planning train {dynamics,classifier,recovery}`: train a network into a run directory."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

from rope_planning.cli.arg_types import input_path, output_dir, positive_int
from rope_planning.learning.run_paths import claim_run_dir, provenance, resolve_run, run_identity
from rope_planning.models.checkpoint_files import CHECKPOINT_NAME
from rope_planning.errors import RopePlanningError
from rope_planning.models.config import config_to_dict, load_config, preset_names
from rope_planning.models.devices import resolve_device
from rope_planning.run_folders import TRAINING_RUN, claim_output_folder

if TYPE_CHECKING:
    from rope_planning.data.dataset import Dataset


def _common(p: argparse.ArgumentParser, default_preset: str) -> None:
    p.add_argument("--data", required=True, type=input_path, help="dataset directory (rope-planning collect)")
    p.add_argument("--out", required=True, type=output_dir,
                   help="run directory to write; must be empty, or hold this same run (same data and config: "
                        "nothing to do, or retrained if it was killed), unless --overwrite")
    p.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    p.add_argument("--config", default=default_preset,
                   help=f"preset name or YAML file (default {default_preset}; presets: {', '.join(preset_names())})")
    p.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--device", default="cpu", help="torch device: cpu, cuda or cuda:N (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="config overrides, e.g. hidden=[512,512] train.horizon=10 variant=gaussian")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the dynamics, classifier or recovery network",
                       description="Train one network; writes RUN/config.yaml, RUN/metrics.jsonl and "
                                   f"RUN/{CHECKPOINT_NAME}.")
    kinds = p.add_subparsers(dest="model", metavar="MODEL", required=True)
    d = kinds.add_parser("dynamics", help="residual dynamics on unconstrained data (or --config full_dynamics "
                                          "on constrained data)")
    _common(d, "dynamics")
    d.set_defaults(func=run_dynamics)
    c = kinds.add_parser("classifier", help="reliability classifier on constrained data")
    _common(c, "classifier")
    c.add_argument("--dynamics", required=True, type=input_path, help="dynamics run (or checkpoint) to label with")
    _allow_free(c)
    c.set_defaults(func=run_classifier)
    r = kinds.add_parser("recovery", help="recovery network on constrained data")
    _common(r, "recovery")
    r.add_argument("--dynamics", required=True, type=input_path, help="dynamics run")
    r.add_argument("--classifier", required=True, type=input_path, help="classifier run")
    _allow_free(r)
    r.set_defaults(func=run_recovery)


def _allow_free(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-free", action="store_true",
                   help="train on data without obstacles all the same (refused by default: nothing there is "
                        "unreliable or stuck, so the network learns nothing about obstacles)")


def _refuse_free_data(args: argparse.Namespace, data: Dataset, kind: str) -> None:
    """One line, before any training, when `data` (a `Dataset`) holds no obstacles and --allow-free was not given:
    a classifier or recovery network learns about obstacles, so free data is almost surely the wrong --data."""
    if args.allow_free or data.constrained:
        return
    made = data.manifest.get("generator", {}).get("scenes")
    how = "collected with --scenes free" if made == "free" else "none of its scenes has an obstacle"
    raise RopePlanningError(f"--data {args.data} holds no obstacles ({how}): a {kind} trained on it learns "
                            "nothing about obstacles; give data collected with --scenes cluttered, or --allow-free "
                            "if you mean it")


def _load_config(kind: str, args: argparse.Namespace):
    """`load_config`, with YAML syntax errors in the preset file or a KEY=VALUE override as one line."""
    import yaml

    try:
        return load_config(kind, args.config, args.overrides)
    except yaml.YAMLError as e:
        where = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise RopePlanningError(f"config {args.config!r} with overrides {args.overrides}: not valid YAML "
                                f"({where})") from None


def _check_out(args: argparse.Namespace) -> None:
    """Refuse an unusable --out (run_folders) before the data and models are loaded; whether it holds
    this same run is decided once they are (`_claim`)."""
    claim_output_folder(args.out, TRAINING_RUN, args.overwrite)


def _done(kind: str, out: Path, result, started: float) -> int:
    size = (out / CHECKPOINT_NAME).stat().st_size / 1e6
    print(f"trained {kind}: best epoch {result.best_epoch} of {result.epochs}, validation loss "
          f"{result.best_val_loss:.4g}, {time.perf_counter() - started:.1f} s; wrote {out / CHECKPOINT_NAME} "
          f"({size:.2f} MB)")
    return 0


def _claim(args: argparse.Namespace, kind: str, data, config, **dependencies) -> bool:
    """True when --out already holds this finished run (then nothing is trained)."""
    identity = run_identity(kind, data.task.name, data.dataset_id, config_to_dict(config), **dependencies)
    if claim_run_dir(args.out, identity, args.overwrite) != "finished":
        return False
    print(f"{args.out}: already holds this {kind} run (dataset {data.dataset_id}, same config), nothing to do; "
          "--overwrite retrains")
    return True


def run_dynamics(args: argparse.Namespace) -> int:
    _check_out(args)
    import torch  # lazy: --help and the other commands start without torch

    from rope_planning.learning.dynamics_training import train_dynamics
    from rope_planning.data.dataset import load_dataset

    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    started = time.perf_counter()
    config = _load_config("dynamics", args)
    data = load_dataset(args.data)
    if _claim(args, "dynamics", data, config):
        return 0
    _, result = train_dynamics(data, config, args.out, progress=not args.quiet,
                               sources=provenance(args.out, data=args.data), device=device)
    return _done("dynamics", args.out, result, started)


def run_classifier(args: argparse.Namespace) -> int:
    _check_out(args)
    import torch  # lazy: --help and the other commands start without torch

    from rope_planning.learning.classifier_training import train_classifier
    from rope_planning.models.dynamics import load_dynamics
    from rope_planning.data.dataset import load_dataset

    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    started = time.perf_counter()
    config = _load_config("classifier", args)
    data = load_dataset(args.data)
    _refuse_free_data(args, data, "classifier")
    dynamics = load_dynamics(args.dynamics, data.task).to(device)
    if _claim(args, "classifier", data, config, dynamics=dynamics.checksum):
        return 0
    _, result, stats = train_classifier(dynamics, data, config, args.out, progress=not args.quiet,
                                        sources=provenance(args.out, data=args.data,
                                                           dynamics=resolve_run(args.dynamics)), device=device)
    print(f"labels: {stats['labelled']} transitions, {100 * stats['positive_fraction']:.1f} % reliable at "
          f"{stats['threshold']} m; {stats['train_examples']} balanced training examples")
    return _done("classifier", args.out, result, started)


def run_recovery(args: argparse.Namespace) -> int:
    _check_out(args)
    import torch  # lazy: --help and the other commands start without torch

    from rope_planning.models.classifier import load_classifier
    from rope_planning.models.dynamics import load_dynamics
    from rope_planning.learning.recovery_training import train_recovery
    from rope_planning.data.dataset import load_dataset

    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    started = time.perf_counter()
    config = _load_config("recovery", args)
    data = load_dataset(args.data)
    _refuse_free_data(args, data, "recovery network")
    dynamics = load_dynamics(args.dynamics, data.task).to(device)
    classifier = load_classifier(args.classifier, data.task, dynamics).to(device)
    if _claim(args, "recovery", data, config, dynamics=dynamics.checksum, classifier=classifier.checksum):
        return 0
    _, result, stats = train_recovery(dynamics, classifier, data, config, args.out, progress=not args.quiet,
                                      sources=provenance(args.out, data=args.data, dynamics=resolve_run(args.dynamics),
                                                         classifier=resolve_run(args.classifier)), device=device)
    print(f"labels: {stats['states']} states, {100 * stats['stuck_fraction']:.1f} % stuck; "
          f"{stats['train_examples']} training examples, {100 * stats['positive_fraction']:.1f} % positive")
    return _done("recovery", args.out, result, started)
