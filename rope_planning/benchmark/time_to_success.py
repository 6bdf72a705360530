"""Time to success per method: the times (s of the run's budget clock, robot time by default) at
which trials reached the goal, and their CDF plot (share of all the method's trials solved by t)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.atomic_files import atomic_save
from rope_planning.errors import RopePlanningError


def success_times(trials: Sequence[Any], threshold: float) -> dict[str, Any]:
    """{"n": trials, "times_s": sorted times of the successful ones} of one method's report `Trial`s
    (a success without a time, under an extensions budget, is left out)."""
    times = sorted(t.time_s for t in trials
                   if math.isfinite(t.final_distance) and t.final_distance <= threshold and math.isfinite(t.time_s))
    return {"n": len(trials), "times_s": times}


def plot_time_to_success(report: dict[str, Any], path: str | Path, title: str = "",
                         clock: str | None = None, budget_s: float | None = None) -> None:
    """Share of each method's trials solved by time t (a step per success), t from 0 to the budget;
    format from the suffix (.png, .svg, .pdf)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise RopePlanningError(f"plot file must end in .png, .svg or .pdf, got {path.name}")
    curves = report.get("time_to_success", {})
    longest = max((c["times_s"][-1] for c in curves.values() if c["times_s"]), default=1.0)
    end = float(budget_s) if budget_s else longest
    fig, ax = plt.subplots(figsize=(7.5, 4), dpi=120)
    for method, c in curves.items():
        t = np.concatenate([[0.0], c["times_s"], [end]])
        share = np.concatenate([[0.0], np.arange(1, len(c["times_s"]) + 1), [len(c["times_s"])]]) / max(c["n"], 1)
        ax.step(t, 100 * share, where="post", label=method, lw=1.6)
    ax.set(xlabel=f"time ({clock or 'budget clock'}, s)", ylabel="trials solved (%)", xlim=(0, end), ylim=(0, 101),
           title=title or "time to success")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(path, fig.savefig)
    plt.close(fig)
