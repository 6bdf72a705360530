"""Torch building blocks: a K-member batched MLP (one `baddbmm` per layer) and feature normalisation."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn


class EnsembleMLP(nn.Module):
    """K independent MLPs evaluated in one batched call.

    forward: x [K, B, in] -> [K, B, out]. ReLU between layers; optional dropout after each hidden
    layer (active only in train mode unless `mc_dropout` is set, for MC-dropout sampling).
    """

    def __init__(self, in_dim: int, out_dim: int, hidden: list[int], members: int = 1,
                 dropout: float = 0.0, seed: int = 0):
        super().__init__()
        sizes = [in_dim, *hidden, out_dim]
        gen = torch.Generator().manual_seed(seed)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for a, b in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(a)  # torch.nn.Linear's default init, drawn per member
            self.weights.append(nn.Parameter((torch.rand(members, a, b, generator=gen) * 2 - 1) * bound))
            self.biases.append(nn.Parameter((torch.rand(members, 1, b, generator=gen) * 2 - 1) * bound))
        self.members = members
        self.dropout = dropout
        self.mc_dropout = False
        # Plain references: iterating ParameterLists costs ~60 us per call at batch 1. load_state_dict
        # copies into these same tensors, so the references stay valid.
        self._layers = list(zip(self.weights, self.biases))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            if x.dtype != w.dtype:  # inference in float64 on the float32 weights (exact casts)
                w, b = w.to(x.dtype), b.to(x.dtype)
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = torch.relu(x)
                if self.dropout > 0.0 and (self.training or self.mc_dropout):
                    x = nn.functional.dropout(x, self.dropout, training=True)
        return x


class Normalizer(nn.Module):
    """Affine feature normalisation (x - mean) / std with statistics stored as buffers."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, x: np.ndarray, min_std: float = 1e-4) -> Normalizer:
        """Set statistics from data [M, dim]; `min_std` keeps constant features finite."""
        x = np.asarray(x, dtype=np.float64)
        self.mean.copy_(torch.as_tensor(x.mean(0), dtype=torch.float32))
        self.std.copy_(torch.as_tensor(np.maximum(x.std(0), min_std), dtype=torch.float32))
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean.to(x.dtype)) / self.std.to(x.dtype)

    def inverse(self, z: torch.Tensor) -> torch.Tensor:
        return z * self.std + self.mean

