"""The per-scene table of a benchmark run: scene x method -> success, final distance, time, so a user
can see which scenes each method fails (`report --scene-csv FILE`, and a section of the HTML page)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_output

FIELDS = ("success", "final_distance_m", "time_s")


def scene_table(trials: Sequence[Any], methods: Sequence[str], threshold: float) -> dict[str, Any]:
    """{"methods", "rows": [{"scene", "solved_by", "results": {method: {FIELDS}}}]} from report
    `Trial`s (scene order: sorted names; a method without a trial on a scene has no entry there)."""
    rows: dict[str, dict[str, Any]] = {}
    for t in trials:
        done = math.isfinite(t.final_distance) and t.final_distance <= threshold
        rows.setdefault(t.scene, {})[t.method] = {
            "success": bool(done),
            "final_distance_m": t.final_distance if math.isfinite(t.final_distance) else None,
            "time_s": t.time_s if math.isfinite(t.time_s) else None,
        }
    return {"methods": list(methods),
            "rows": [{"scene": s, "solved_by": sum(r["success"] for r in rows[s].values()), "results": rows[s]}
                     for s in sorted(rows)]}


def scene_csv_columns(methods: Sequence[str]) -> list[str]:
    return ["scene", "solved_by"] + [f"{m} {f}" for m in methods for f in FIELDS]


def write_scene_csv(table: dict[str, Any], out: str | Path) -> None:
    """One line per scene: scene, number of methods that solved it, then per method its success,
    final distance (m) and time (s of the run's budget clock); empty: no trial, lost rope or no clock."""
    methods = table["methods"]
    with atomic_output(out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(scene_csv_columns(methods))
        for row in table["rows"]:
            cells: list[Any] = [row["scene"], row["solved_by"]]
            for m in methods:
                r = row["results"].get(m)
                cells += ["" if r is None or r[k] is None else r[k] for k in FIELDS]
            writer.writerow(cells)


def unsolved_scenes(table: dict[str, Any]) -> list[str]:
    """Scenes no method solved."""
    return [row["scene"] for row in table["rows"] if row["solved_by"] == 0]
