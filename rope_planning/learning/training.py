"""The one training loop: minibatches, validation, early stopping, progress bar, metrics log, run dir."""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import yaml
from torch import nn
from tqdm import tqdm

from rope_planning.atomic_files import atomic_write_text
from rope_planning.errors import RopePlanningError
from rope_planning.learning.run_paths import provenance
from rope_planning.models.config import TrainConfig

LossFn = Callable[[np.ndarray], torch.Tensor]


class TrainingError(RopePlanningError):
    """Training that cannot go on (a non-finite loss); no checkpoint is written."""


@dataclass
class FitResult:
    best_epoch: int
    best_val_loss: float
    epochs: int
    seconds: float
    history: list[dict[str, float]] = field(default_factory=list)


@dataclass(frozen=True)
class FitReport:
    """Where `fit` reports: `desc` names the run in the progress bar and in errors, `log_path` gets one JSON
    line per epoch (None: no log), `progress` shows the bar."""

    desc: str = "train"
    log_path: Path | None = None
    progress: bool = True


def fit(module: nn.Module, loss_fn: LossFn, n_train: int, n_val: int, cfg: TrainConfig,
        val_loss_fn: LossFn | None = None, report: FitReport = FitReport()) -> FitResult:
    """Minimise `loss_fn(batch indices into the training set) -> scalar` with Adam.

    After each epoch the validation loss (`val_loss_fn` over index chunks of the validation set,
    weighted by chunk size) decides early stopping; the best weights are restored at the end.
    Each epoch appends one JSON line to `report.log_path`. A non-finite training or validation loss stops
    with `TrainingError` (the caller then writes no checkpoint).
    """
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    opt = torch.optim.Adam(module.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    best = (float("inf"), -1, copy.deepcopy(module.state_dict()))
    history: list[dict[str, float]] = []
    t0 = time.perf_counter()
    val_fn = val_loss_fn or loss_fn
    bar = tqdm(range(cfg.max_epochs), desc=report.desc, unit="epoch", disable=not report.progress, leave=False)
    log = report.log_path.open("a") if report.log_path else None
    try:
        for epoch in bar:
            module.train()
            total, count = _train_epoch(module, opt, loss_fn, rng.permutation(n_train), cfg, epoch, bar, report)
            module.eval()
            val = evaluate_loss(val_fn, n_val, max(256, cfg.batch_size)) if n_val else total / count
            if not np.isfinite(val):
                raise TrainingError(f"{report.desc}: non-finite validation loss ({val}) at epoch {epoch}; no "
                                    "checkpoint written (lower train.lr, or check the data)")
            row = {"epoch": epoch, "train_loss": total / max(count, 1), "val_loss": val,
                   "seconds": time.perf_counter() - t0}
            history.append(row)
            if log:
                log.write(json.dumps(row) + "\n")
                log.flush()
            bar.set_postfix(train=f"{row['train_loss']:.4g}", val=f"{val:.4g}")
            if val < best[0]:
                best = (val, epoch, copy.deepcopy(module.state_dict()))
            if epoch - best[1] >= cfg.patience:
                break
            if cfg.max_minutes and time.perf_counter() - t0 > 60 * cfg.max_minutes:
                break
    finally:
        if log:
            log.close()
    module.load_state_dict(best[2])
    module.eval()
    return FitResult(best[1], best[0], len(history), time.perf_counter() - t0, history)


def _train_epoch(module: nn.Module, opt: torch.optim.Optimizer, loss_fn: LossFn, order: np.ndarray,
                 cfg: TrainConfig, epoch: int, bar: tqdm, report: FitReport) -> tuple[float, int]:
    """One pass over the training set in minibatches of `order` -> (summed loss x batch size, samples)."""
    total, count = 0.0, 0
    n_train = len(order)
    n_batches, shown = -(-n_train // cfg.batch_size), time.perf_counter()
    for i in range(0, n_train, cfg.batch_size):
        if report.progress and time.perf_counter() - shown > 1.0:  # a long epoch shows where it is
            bar.set_postfix_str(f"epoch {epoch}: batch {i // cfg.batch_size}/{n_batches}")
            shown = time.perf_counter()
        idx = order[i:i + cfg.batch_size]
        loss = loss_fn(idx)
        if not bool(torch.isfinite(loss)):
            raise TrainingError(f"{report.desc}: non-finite training loss ({float(loss)}) at epoch {epoch}, "
                                f"batch {i // cfg.batch_size}; no checkpoint written (lower train.lr, "
                                "or check the data)")
        opt.zero_grad()
        loss.backward()
        if cfg.grad_clip:
            nn.utils.clip_grad_norm_(module.parameters(), cfg.grad_clip)
        opt.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
    return total, count


@torch.no_grad()
def evaluate_loss(loss_fn: LossFn, n: int, chunk: int) -> float:
    total = 0.0
    for i in range(0, n, chunk):
        idx = np.arange(i, min(n, i + chunk))
        total += float(loss_fn(idx)) * len(idx)
    return total / max(n, 1)


PROVENANCE_PATHS = ("data", "dynamics", "classifier")


def prepare_run_dir(out: str | Path, config: dict[str, Any], info: dict[str, Any]) -> Path:
    """Create the run directory with `config.yaml` (resolved config + provenance); clears an old log.
    Absolute paths among the provenance (`PROVENANCE_PATHS`) are recorded relative to the run folder."""
    run = Path(out)
    run.mkdir(parents=True, exist_ok=True)
    absolute = {k: v for k in PROVENANCE_PATHS if isinstance(v := info.get(k), str) and Path(v).is_absolute()}
    info = {**info, **provenance(run, **absolute)}
    atomic_write_text(run / "config.yaml", yaml.safe_dump({"config": config, **info}, sort_keys=False))
    (run / "metrics.jsonl").unlink(missing_ok=True)
    return run
