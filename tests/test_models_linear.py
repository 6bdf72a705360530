"""The lecture's 2-D linear system x' = x + B u: the residual model learns it, and faster."""

import numpy as np
import torch

from rope_planning.learning.dynamics_training import fit_vector_dynamics
from rope_planning.models.config import load_config

B = np.array([[-0.2, 0.1], [0.15, 0.15]])


def linear_data(n: int, seed: int):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, 2))
    u = rng.uniform(-1, 1, (n, 2))
    return x, u, x + u @ B.T


def rmse(net, x, u, x_next) -> float:
    with torch.no_grad():
        pred, _ = net(torch.as_tensor(x, dtype=torch.float32)[None], torch.as_tensor(u, dtype=torch.float32))
    return float(np.sqrt(np.mean((pred[0].numpy() - x_next) ** 2)))


def train(residual: bool, epochs: int):
    torch.set_num_threads(1)
    cfg = load_config("dynamics", "dynamics_deterministic", [
        f"residual={str(residual).lower()}", "hidden=[64,64]", "train.horizon=1", "train.batch_size=32",
        f"train.max_epochs={epochs}", f"train.patience={epochs}", "train.lr=0.003"])
    x, u, xn = linear_data(2000, 0)
    net, _, _ = fit_vector_dynamics(x, u, xn, cfg)
    return rmse(net, *linear_data(1000, 1))


def test_residual_learns_linear_system_to_small_error_and_faster_than_non_residual():
    residual_short, plain_short = train(True, 2), train(False, 2)
    residual_long = train(True, 15)
    # measured: residual 2 epochs ~0.006, plain 2 epochs ~0.03, residual 15 epochs ~0.002 (m-free units)
    assert residual_long < 0.01
    assert residual_short < 0.5 * plain_short
