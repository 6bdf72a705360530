"""Plan-fidelity figures of a benchmark run: does what a method predicts happen when it is executed?

From each trial record (`planning.trial.TrialRecord.to_dict()`; docs/benchmark.md, "Plan-fidelity
figures"):

- an **executed plan** is an attempt whose plan had actions and was executed in full
  (`executed == n_actions > 0`; a plan cut short by the budget or a dropped rope is not one, and
  recovery actions are not plans);
- it was **predicted to reach** the goal when its predicted final goal distance was within the goal
  tolerance (the record's `goal_tolerance`; records of format 1 lack it: the report's threshold),
  and it **missed** when the true distance after executing it was not (a lost rope is a miss);
- its **gap** is true minus predicted final distance (m; finite states only);
- an action is **in contact** when MuJoCo reported a rope-obstacle contact at any physics step of
  it or a gripper's straight path entered an obstacle (`obstacle_contacts`, record format 2);
- **overstretch** counts executed actions whose rope edges stretched beyond the sim's
  `max_stretch` at any physics step (`overstretch_steps`, format 2); **drops** count trials that
  stopped because a gripper lost the rope.

Figures a record does not hold (format 1) are None here and "—" in the tables.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

MISSING = "—"


@dataclasses.dataclass
class TrialFidelity:
    """What one trial record says about its plans and actions."""

    plans: list[tuple[float, float]]  # (predicted, true) final goal distance of each executed plan, m
    goal_tolerance: float | None  # m (None: format 1)
    actions: int  # executed actions, recoveries included
    contacts: int | None  # of them in contact with an obstacle (None: not recorded)
    overstretch: int | None  # of them overstretched (None: not recorded)


def _distance(value: Any) -> float:
    """A recorded distance (m); null (lost rope) or NaN -> inf."""
    return float("inf") if value is None or not math.isfinite(float(value)) else float(value)


def trial_fidelity(record: dict[str, Any]) -> TrialFidelity:
    """The fidelity facts of one record (a `TrialRecord.to_dict()`, any format)."""
    plans = []
    for a in record.get("attempts") or []:
        if isinstance(a, dict) and int(a.get("n_actions", 0)) > 0 and int(a.get("executed", 0)) == int(a["n_actions"]):
            plans.append((_distance(a.get("predicted_distance")), _distance(a.get("distance_after"))))
    contacts = record.get("obstacle_contacts")
    tolerance = record.get("goal_tolerance")
    overstretch = record.get("overstretch_steps")
    return TrialFidelity(plans=plans, goal_tolerance=None if tolerance is None else float(tolerance),
                         actions=len(record.get("executed_actions") or []),
                         contacts=None if contacts is None else int(sum(bool(c) for c in contacts)),
                         overstretch=None if overstretch is None else int(overstretch))


@dataclasses.dataclass
class MethodFidelity:
    method: str
    trials: int
    executed_plans: int
    predicted_reach: int  # executed plans predicted to end within the goal tolerance
    missed: int  # of those, plans whose true final distance was outside it
    miss_share: float | None  # missed / predicted_reach (None: no plan predicted to reach)
    gap_median: float | None  # m, true - predicted final distance over executed plans
    gap_p90: float | None  # m, its 90th percentile
    actions: int | None  # executed actions of the trials that record contacts (None: none do)
    contact_share: float | None  # share of those actions in contact with an obstacle
    overstretch_actions: int | None  # None: no trial records it
    overstretch_trials: int | None  # trials with at least one overstretched action
    drops: int  # trials stopped because a gripper lost the rope
    successes: int
    time_to_success_median: float | None  # s of the run's budget clock, over successful trials


def summarize_fidelity(method: str, fidelity: Sequence[TrialFidelity], dropped: Sequence[bool],
                       success: Sequence[bool], times: Sequence[float], threshold: float) -> MethodFidelity:
    """One method's figures from its trials (aligned sequences); `threshold`: the goal tolerance of
    records that do not store one (m)."""
    predicted = missed = 0
    gaps = []
    for f in fidelity:
        tol = f.goal_tolerance if f.goal_tolerance is not None else threshold
        for pred, true in f.plans:
            if pred <= tol:
                predicted += 1
                missed += not true <= tol
            if math.isfinite(pred) and math.isfinite(true):
                gaps.append(true - pred)
    with_contacts = [f for f in fidelity if f.contacts is not None]
    actions = sum(f.actions for f in with_contacts)
    stretched = [f.overstretch for f in fidelity if f.overstretch is not None]
    success_times = [t for t, ok in zip(times, success) if ok and math.isfinite(t)]
    return MethodFidelity(
        method=method, trials=len(fidelity), executed_plans=sum(len(f.plans) for f in fidelity),
        predicted_reach=predicted, missed=missed, miss_share=missed / predicted if predicted else None,
        gap_median=float(np.median(gaps)) if gaps else None,
        gap_p90=float(np.percentile(gaps, 90)) if gaps else None,
        actions=actions if with_contacts else None,
        contact_share=sum(f.contacts or 0 for f in with_contacts) / actions if actions else None,
        overstretch_actions=sum(stretched) if stretched else None,
        overstretch_trials=sum(s > 0 for s in stretched) if stretched else None,
        drops=int(sum(bool(d) for d in dropped)), successes=int(sum(bool(s) for s in success)),
        time_to_success_median=float(np.median(success_times)) if success_times else None,
    )


def _fmt(value: float | int | None, spec: str, scale: float = 1.0) -> str:
    return MISSING if value is None else format(scale * value, spec)


FIDELITY_HEAD = ("method", "executed plans", "predicted to reach", "of them missed", "true - predicted (m): median",
                 "90th pct", "actions in contact", "overstretched actions (trials)", "drops",
                 "median time to success (s)")


def fidelity_rows(report: dict[str, Any]) -> list[list[str]]:
    """One row of text cells (FIDELITY_HEAD) per method of `report["fidelity"]`."""
    rows = []
    for f in report.get("fidelity", []):
        missed = MISSING if f["miss_share"] is None else f"{f['missed']} ({100 * f['miss_share']:.0f} %)"
        stretched = MISSING if f["overstretch_actions"] is None else \
            f"{f['overstretch_actions']} ({f['overstretch_trials']})"
        contact = MISSING if f["contact_share"] is None else f"{100 * f['contact_share']:.0f} % of {f['actions']}"
        rows.append([f["method"], str(f["executed_plans"]), str(f["predicted_reach"]), missed,
                     _fmt(f["gap_median"], "+.3f"), _fmt(f["gap_p90"], "+.3f"), contact, stretched, str(f["drops"]),
                     _fmt(f["time_to_success_median"], ".1f")])
    return rows


def fidelity_table(report: dict[str, Any]) -> str:
    """The plan-fidelity table, one row per method, in GitHub markdown."""
    lines = ["| " + " | ".join(FIDELITY_HEAD) + " |", "|" + "---|" * len(FIDELITY_HEAD)]
    lines += ["| " + " | ".join(row) + " |" for row in fidelity_rows(report)]
    return "\n".join(lines)


def attempt_state_errors(record: dict[str, Any], task: Any) -> list[float]:
    """|goal distance of each attempt's recorded `state_after` - its recorded `distance_after`| (m), one
    per attempt with a state: a record of format 2 checked without its scene (0 when consistent)."""
    goal = np.asarray(record["goal"], dtype=float)
    return [abs(float(task.goal_distance(np.asarray(a["state_after"], dtype=float), goal)) - float(a["distance_after"]))
            for a in record.get("attempts") or [] if a.get("state_after") is not None]
