"""What the research experiments of this folder share on their command line: the classifier /
dynamics / held-out data arguments, and printing (and writing) their figures as JSON.

Imported as a plain module: `python scripts/experiments/X.py` puts this folder first on sys.path
(Python does so for the script's own folder), so `from experiment_cli import ...` finds it; tests put
the folder on sys.path once (tests/test_trust_diagnostics.py). Their statistics live in the package
(rope_planning/learning/stacked_auroc.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from rope_planning.atomic_files import atomic_write_text
from rope_planning.errors import RopePlanningError


def run_and_print(name: str, compute: Callable[[], dict], out: Path | None) -> int:
    """Print `compute()`'s figures as JSON (and write them to `out`); a one-line error and 2 on bad input."""
    try:
        fig = compute()
    except (RopePlanningError, FileNotFoundError, ValueError) as e:
        print(f"{name}: {e}", file=sys.stderr)
        return 2
    print(json.dumps(fig, indent=1))
    if out:
        atomic_write_text(out, json.dumps(fig, indent=1) + "\n")
    return 0


def parser(doc: str) -> argparse.ArgumentParser:
    """The arguments every diagnostic script takes: classifier, --dynamics, --data, --label-horizon,
    --bootstrap, --json."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("classifier", type=Path, help="classifier run (its label threshold and input features)")
    p.add_argument("--dynamics", required=True, type=Path, help="the dynamics run that labels the windows")
    p.add_argument("--data", required=True, type=Path, help="held-out cluttered dataset")
    p.add_argument("--label-horizon", type=int, default=3)
    p.add_argument("--bootstrap", type=int, default=1000, help="trajectory-bootstrap resamples")
    p.add_argument("--json", type=Path, help="also write the figures here")
    return p
