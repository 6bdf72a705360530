"""Train the recovery network at several training seeds and compare its escape rate with a random
valid action (and the model-based chooser) on the same held-out stuck states.

    python scripts/experiments/eval_recovery_seeds.py --dynamics runs/models/dual/runs/dynamics \\
        --classifier runs/models/dual/runs/classifier --train-data runs/models/dual/cluttered \\
        --heldout runs/models/dual/heldout_cluttered --out /tmp/rec/dual --states 200

Resumable: a seed whose run directory holds a model is not retrained, and every evaluation is
cached as JSON under --out (delete a file to redo it). Writes OUT/recovery_seeds.json and
OUT/recovery_seeds.md. Per seed: rates with bootstrap 95 % CIs, the ratio network / random with a
paired bootstrap CI and the exact one-sided McNemar p (network > random). Pooled over seeds: the
same states face every seed, so the per-state mean difference (network over seeds minus random) is
tested with a one-sided paired sign-flip permutation test, and CIs resample states with all seeds.
The random and model-based outcomes do not depend on the network, so they are computed once.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from rope_planning.atomic_files import atomic_write_text
from rope_planning.models.classifier import load_classifier
from rope_planning.models.dynamics import load_dynamics
from rope_planning.learning.paired_tests import bootstrap_rate_ci, sign_flip_test
from rope_planning.models.recovery import load_recovery
from rope_planning.learning.recovery_evaluation import EscapeOptions, escape_figures, escape_outcomes
from rope_planning.learning.recovery_training import held_out_stuck_states
from rope_planning.data.dataset import load_dataset

N_PERM = 100000  # sign flips of the pooled test


def train(args: argparse.Namespace, seed: int) -> Path:
    run = args.out / f"seed{seed}"
    if (run / "model.safetensors").exists():
        return run
    cmd = ["train", "recovery", "--data", str(args.train_data), "--out", str(run), "--quiet",
           "--dynamics", str(args.dynamics), "--classifier", str(args.classifier),
           f"train.seed={seed}", f"train.max_minutes={args.max_minutes}", *args.overrides]
    print("$ rope-planning " + " ".join(cmd), flush=True)
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "rope_planning.cli.main", *cmd], check=True)
    atomic_write_text(run / "train_seconds.txt", f"{time.perf_counter() - started:.1f}\n")
    return run


def cached(path: Path, compute) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    started = time.perf_counter()
    result = {k: np.asarray(v).astype(int).tolist() for k, v in compute().items()}
    result["seconds"] = round(time.perf_counter() - started, 1)
    atomic_write_text(path, json.dumps(result) + "\n")
    return result


class SeedEnsemble:
    """The networks of all seeds as one chooser: mean predicted recovery probability."""

    def __init__(self, models: list) -> None:
        self.models = models

    def recovery_probability(self, states: np.ndarray, actions: np.ndarray, obstacles: list) -> np.ndarray:
        return np.mean([m.recovery_probability(states, actions, obstacles) for m in self.models], axis=0)


def _p(p: float) -> str:
    return f"< {1 / (N_PERM + 1):.0e}" if p <= 1 / (N_PERM + 1) + 1e-15 else f"{p:.2g}"


def _ci(f: dict, key: str) -> str:
    return f"{f[key]:.3f} [{f[key + '_ci_low']:.3f}, {f[key + '_ci_high']:.3f}]"


def markdown(rows: dict[str, dict], pooled: dict, base: dict, extra: dict[str, dict], n: int) -> str:
    head = (f"Held-out stuck states: {n}. Test: exact one-sided McNemar (network > random) per seed; "
            "pooled: one-sided paired sign-flip permutation test on per-state differences.\n\n"
            "| chooser | escape rate [95 % CI] | random [95 % CI] | ratio [95 % CI] | discordant (b / c) | p |\n"
            "|---|---|---|---|---|---|\n")
    lines = []
    for name, f in rows.items():
        lines.append(f"| network, seed {name} | {_ci(f, 'escape_rate_network')} | {_ci(f, 'escape_rate_random')} | "
                     f"{_ci(f, 'ratio_network_random')} | {f['pairs_network_not_random']} / "
                     f"{f['pairs_random_not_network']} | {f['mcnemar_p_network_gt_random']:.2g} |")
    lines.append(f"| network, {len(rows)} seeds pooled | {_ci(pooled, 'escape_rate_network')} | "
                 f"{_ci(pooled, 'escape_rate_random')} | {_ci(pooled, 'ratio_network_random')} | - | "
                 f"{_p(pooled['sign_flip_p_network_gt_random'])} |")
    for name, f in extra.items():
        lines.append(f"| {name} | {_ci(f, 'escape_rate_network')} | {_ci(f, 'escape_rate_random')} | "
                     f"{_ci(f, 'ratio_network_random')} | {f['pairs_network_not_random']} / "
                     f"{f['pairs_random_not_network']} | {f['mcnemar_p_network_gt_random']:.2g} |")
    if "escape_rate_model_based" in base:
        lines.append(f"| model-based (dynamics + classifier) | {_ci(base, 'escape_rate_model_based')} | "
                     f"{_ci(base, 'escape_rate_random')} | {_ci(base, 'ratio_model_based_random')} | "
                     f"{base['pairs_model_based_not_random']} / {base['pairs_random_not_model_based']} | "
                     f"{base['mcnemar_p_model_based_gt_random']:.2g} |")
    return head + "\n".join(lines) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for name in ("dynamics", "classifier", "train-data", "heldout", "out"):
        p.add_argument(f"--{name}", type=Path, required=True)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--states", type=int, default=200, help="held-out stuck states (all of them when fewer)")
    p.add_argument("--eval-seed", type=int, default=0, help="seed of the state draw and the sampled actions")
    p.add_argument("--max-minutes", type=float, default=3.0, help="training cap per seed (train.max_minutes)")
    p.add_argument("--no-model-based", action="store_true", help="skip the model-based chooser")
    p.add_argument("--ceiling-states", type=int, default=0,
                   help="on the first M states, also simulate all candidates: ceiling of any best-of-n chooser")
    p.add_argument("overrides", nargs="*", help="more training overrides, e.g. extra_actions=16")
    args = p.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    runs = {k: train(args, k) for k in args.seeds}

    started = time.perf_counter()
    data = load_dataset(args.heldout)
    dynamics = load_dynamics(args.dynamics, data.task)
    classifier = load_classifier(args.classifier, data.task, dynamics)
    models = {k: load_recovery(r, data.task, dynamics, classifier) for k, r in runs.items()}
    first = models[args.seeds[0]]
    ex, order, data_eval, _ = held_out_stuck_states(first, dynamics, classifier, data, args.states, args.eval_seed)
    states = ex.states[order]
    scenes = [data_eval.scenes[t] for t in ex.trajectory[order]]
    n, stuck = first.config.n_samples, first.config.stuck_threshold
    print(f"{len(ex)} held-out stuck states, evaluating {len(order)} "
          f"(labelled in {time.perf_counter() - started:.0f} s)", flush=True)

    choosers = ("random",) if args.no_model_based else ("random", "model_based")
    tag = f"e{args.eval_seed}_n{len(order)}"
    base_out = cached(args.out / f"baselines_{tag}.json", lambda: escape_outcomes(
        None, dynamics, classifier, data.task, states, scenes, EscapeOptions(args.eval_seed, n, stuck, choosers)))
    random = np.asarray(base_out["random"], bool)
    nets, rows = {}, {}
    for k, model in models.items():
        out = cached(runs[k] / f"escape_{tag}.json", lambda m=model: escape_outcomes(
            m, dynamics, classifier, data.task, states, scenes, EscapeOptions(args.eval_seed, n, stuck, ("network",))))
        nets[k] = np.asarray(out["network"], bool)
        rows[str(k)] = escape_figures({"network": nets[k], "random": random}, seed=args.eval_seed)
        print(f"seed {k}: " + json.dumps({kk: round(v, 4) for kk, v in rows[str(k)].items()}), flush=True)
    net_all = np.stack([nets[k] for k in args.seeds], 1)
    rand_all = np.repeat(random[:, None], len(args.seeds), 1)
    pooled = escape_figures({"network": net_all, "random": rand_all}, seed=args.eval_seed)
    pooled["sign_flip_p_network_gt_random"] = sign_flip_test(net_all.mean(1) - random, N_PERM, args.eval_seed)
    extra = {}
    if len(models) > 1:
        ens = cached(args.out / f"ensemble_{'-'.join(map(str, args.seeds))}_{tag}.json", lambda: escape_outcomes(
            SeedEnsemble(list(models.values())), dynamics, classifier, data.task, states, scenes,
            EscapeOptions(args.eval_seed, n, stuck, ("network",))))
        extra["mean of the seeds' networks"] = escape_figures(
            {"network": np.asarray(ens["network"], bool), "random": random}, seed=args.eval_seed)
    base = escape_figures({c: np.asarray(base_out[c], bool) for c in choosers}, seed=args.eval_seed) \
        if "model_based" in choosers else {}
    if base:  # does the network beat the model-based chooser it replaces? (same candidates)
        mb = np.asarray(base_out["model_based"], bool)
        pooled["sign_flip_p_network_gt_model_based"] = sign_flip_test(net_all.mean(1) - mb, N_PERM, args.eval_seed)
    ceiling = {}
    if args.ceiling_states:
        m = min(args.ceiling_states, len(order))
        ceil = cached(args.out / f"ceiling_e{args.eval_seed}_m{m}.json", lambda: escape_outcomes(
            None, dynamics, classifier, data.task, states[:m], scenes[:m],
            EscapeOptions(args.eval_seed, n, stuck, ("any_candidate",))))
        lo, hi = bootstrap_rate_ci(np.asarray(ceil["any_candidate"], bool), seed=args.eval_seed)
        ceiling = {"states": m, "escape_rate_any_candidate": float(np.mean(ceil["any_candidate"])),
                   "ci_low": lo, "ci_high": hi, "escape_rate_random_same_states": float(random[:m].mean()),
                   "escape_rate_network_same_states": float(net_all[:m].mean())}
    result = {"dynamics": str(args.dynamics), "classifier": str(args.classifier), "heldout": str(args.heldout),
              "train_data": str(args.train_data), "overrides": args.overrides, "stuck_states": len(ex),
              "evaluated_states": len(order), "eval_seed": args.eval_seed, "per_seed": rows, "pooled": pooled,
              "model_based": base, "seed_ensemble": extra,
              "ceiling": ceiling, "evaluate_seconds": round(time.perf_counter() - started, 1),
              "train_seconds": {k: (r / "train_seconds.txt").read_text().strip()
                                for k, r in runs.items() if (r / "train_seconds.txt").exists()}}
    atomic_write_text(args.out / "recovery_seeds.json", json.dumps(result, indent=1, default=float) + "\n")
    table = markdown(rows, pooled, base, extra, len(order))
    if base:
        table += (f"\nNetwork (seeds pooled) vs model-based chooser: {net_all.mean():.3f} vs "
                  f"{base['escape_rate_model_based']:.3f}, one-sided sign-flip p = "
                  f"{_p(pooled['sign_flip_p_network_gt_model_based'])}.\n")
    if ceiling:
        table += (f"\nCeiling (any of the {n} candidates escapes), first {ceiling['states']} states: "
                  f"{ceiling['escape_rate_any_candidate']:.3f} [{ceiling['ci_low']:.3f}, {ceiling['ci_high']:.3f}]"
                  f" (network, seeds pooled: {ceiling['escape_rate_network_same_states']:.3f}; random: "
                  f"{ceiling['escape_rate_random_same_states']:.3f}).\n")
    atomic_write_text(args.out / "recovery_seeds.md", table)
    print(table + f"\nwrote {args.out / 'recovery_seeds.json'}, {args.out / 'recovery_seeds.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
