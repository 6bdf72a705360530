"""Torch devices for training, evaluation and planning: `--device cpu` (default) or `cuda[:N]`.

Models keep their weights on their device (`CheckpointedModel.to`); numpy inputs are moved there
and outputs come back as numpy. The planner's batch-1 numpy twins (fast_inference.py) always run on
the CPU, from a copy of the weights.
"""

from __future__ import annotations

import re

from rope_planning.errors import RopePlanningError

DEVICE_CHOICES = "cpu, cuda or cuda:N"


class NoCudaError(RopePlanningError):
    """A CUDA device was asked for on a machine without CUDA; the CPU device resolves it."""


def resolve_device(name: str) -> str:
    """Check a device name ("cpu", "cuda", "cuda:1") against this machine -> the name; a
    `RopePlanningError` (one line) for an unknown name, no CUDA, or a GPU index out of range."""
    name = str(name).strip().lower()
    if name == "cpu":
        return name
    if not re.fullmatch(r"cuda(:\d+)?", name):
        raise RopePlanningError(f"unknown device {name!r} (use {DEVICE_CHOICES})")
    import torch

    if not torch.cuda.is_available():
        raise NoCudaError(f"device {name!r}: CUDA is not available on this machine (torch {torch.__version__})")
    index = int(name.split(":")[1]) if ":" in name else 0
    if index >= torch.cuda.device_count():
        raise RopePlanningError(f"device {name!r}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    return name
