"""Reliability diagram of the reliability classifier from `rope-planning evaluate classifier --json`
output: observed frequency of "reliable" per bin of predicted p, before and after the Platt
calibration, with the bin counts below.

    python scripts/experiments/plot_reliability.py runs/models/dragging/eval/classifier.json \
        --out docs/images/reliability_dragging.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rope_planning.atomic_files import atomic_save  # noqa: E402


def plot(figures: dict, out: Path) -> None:
    fig, (ax, hist) = plt.subplots(2, 1, figsize=(4.8, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfect calibration")
    edges = np.asarray(figures["reliability_diagram"]["edges"])
    centres = (edges[:-1] + edges[1:]) / 2
    width = edges[1] - edges[0]
    series = (("reliability_diagram_uncalibrated", "classifier_uncalibrated", "before calibration", "tab:orange"),
              ("reliability_diagram", "classifier", "after calibration (Platt)", "tab:blue"))
    for i, (key, report, label, colour) in enumerate(series):
        bins = figures.get(key)
        if bins is None:
            continue
        mean_p, observed = np.asarray(bins["mean_predicted"], float), np.asarray(bins["observed"], float)
        ece = figures[report]["ece"]
        ax.plot(mean_p, observed, "o-", color=colour, label=f"{label}: ECE {ece:.3f}")
        hist.bar(centres + (i - 0.5) * width / 2, bins["count"], width / 2, color=colour)
    ax.set_ylabel("observed frequency of reliable")
    ax.set_title(f"{figures['task']}: held-out classifier reliability ({figures['trajectories']} trajectories)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    hist.set_xlabel("predicted p(reliable)")
    hist.set_ylabel("transitions")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("json", type=Path, help="evaluate classifier --json output")
    p.add_argument("--out", type=Path, required=True, help="PNG to write")
    args = p.parse_args()
    try:
        figures = json.loads(args.json.read_text())
        figures["reliability_diagram"]
    except (OSError, ValueError, KeyError) as e:
        print(f"plot_reliability: {args.json}: not an evaluate classifier json with reliability bins "
              f"({type(e).__name__})", file=sys.stderr)
        return 2
    plot(figures, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
