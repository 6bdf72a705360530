"""`rope-planning shipped`: what the package ships (demo scenes, test-scene suites, default models), one line
each, with the name that the commands take in place of a path (`plan --scene demo_dragging`, `--models dragging`,
`benchmark --suite dragging_quick`)."""

from __future__ import annotations

import argparse

from rope_planning.shipped_files import SHIPPED_DIR, shipped_items

TAKEN_BY = {"scene": "plan/view --scene", "suite": "benchmark --suite",
            "models": "plan/benchmark --models, evaluate RUN (NAME/dynamics ...)"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("shipped", help="list the shipped scenes, suites and models, with the names commands take",
                       description="List what the package ships, one line each: name, kind, what it is, path. "
                                   "Every command that reads a scene, suite or models folder also takes its name "
                                   "(a path that exists wins); a suite's scene is SUITE/scene_NNN.")
    p.set_defaults(func=run)


def shipped_lines() -> list[str]:
    """The listing: a header, then one line per shipped item (name, kind, what, path), columns aligned."""
    items = shipped_items()
    rows = [("NAME", "KIND", "WHAT", "PATH")] + [(i.name, i.kind, i.what, str(i.path)) for i in items]
    widths = [max(len(r[c]) for r in rows) for c in range(3)]
    return ["  ".join(cell.ljust(w) for cell, w in zip(r[:3], widths)) + "  " + r[3] for r in rows]


def run(args: argparse.Namespace) -> int:
    items = shipped_items()
    if not items:
        print(f"nothing shipped in {SHIPPED_DIR} (a checkout builds it with scripts/build_models.py and "
              "scripts/make_suites.py)")
        return 0
    for line in shipped_lines():
        print(line)
    print("names are taken by " + "; ".join(f"{k}: {v}" for k, v in TAKEN_BY.items()))
    return 0
