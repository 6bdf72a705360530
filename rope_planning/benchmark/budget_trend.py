"""Success versus trial budget: the same suite and methods run at several budgets, side by side.

Where the reference budget (180 s per trial) does not fit a machine, runs at smaller budgets show
which way the comparison is heading.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.atomic_files import atomic_save
from rope_planning.errors import RopePlanningError


def budget_trend(reports: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per method, success rate and 95 % interval at each run's budget (runs sorted by budget).

    Each report is `build_report`'s dict with ``report["run"]["budget_s"]`` and ``["task"]`` set.
    """
    tasks = {r["run"].get("task") for r in reports}
    if len(tasks) > 1:
        raise RopePlanningError(f"runs of different tasks ({', '.join(sorted(map(str, tasks)))}) in one trend")
    budgets = [r["run"].get("budget_s") for r in reports]
    if any(b is None for b in budgets):
        raise RopePlanningError("a run without a budget in its run.json cannot be placed in a budget trend")
    if len(set(budgets)) != len(budgets):
        raise RopePlanningError(f"two runs with the same budget ({budgets}); give one run per budget")
    order = np.argsort(budgets)
    methods: dict[str, list[dict[str, Any]]] = {}
    for i in order:
        for s in reports[i]["methods"]:
            methods.setdefault(s["method"], []).append(
                {"budget_s": budgets[i], "n": s["n"], "success_rate": s["success_rate"], "ci_low": s["ci_low"],
                 "ci_high": s["ci_high"], "median_final_distance": s["median_final_distance"]})
    return {"task": tasks.pop(), "budgets_s": sorted(budgets), "methods": methods}


def trend_table(trend: dict[str, Any]) -> str:
    """Markdown: one row per method, one column per budget, 'success % (n)'."""
    budgets = trend["budgets_s"]
    lines = ["| method | " + " | ".join(f"{b:g} s" for b in budgets) + " |", "|" + "---|" * (len(budgets) + 1)]
    for method, points in trend["methods"].items():
        by_budget = {p["budget_s"]: p for p in points}
        cells = [f"{100 * by_budget[b]['success_rate']:.0f} % ({by_budget[b]['n']})" if b in by_budget else "—"
                 for b in budgets]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_trend(trend: dict[str, Any], path: str | Path) -> None:
    """Success rate with its 95 % interval versus budget, one line per method (.png, .svg, .pdf)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise RopePlanningError(f"plot file must end in .png, .svg or .pdf, got {path.name}")
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for method, points in trend["methods"].items():
        b = np.array([p["budget_s"] for p in points])
        rate = 100 * np.array([p["success_rate"] for p in points])
        err = 100 * np.array([[p["success_rate"] - p["ci_low"], p["ci_high"] - p["success_rate"]] for p in points]).T
        ax.errorbar(b, rate, yerr=err, label=method, marker="o", ms=3, lw=1.4, capsize=3)
    ax.set(xlabel="budget per trial (s)", ylabel="success (%)", ylim=(0, 101),
           title=f"{trend['task']} success versus budget (95 % intervals)")
    ax.set_xscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(path, fig.savefig)
    plt.close(fig)
