"""The benchmark report as a typed object: `BenchmarkReport` (what `report` prints and `--json` writes)
with its run header (`RunHeader`, read from run.json). `to_dict` is the JSON view, the keys
report.json has always had (and, per comparison, `method_won` / `method_lost`: the won/lost column from the
row method's side, `won_lost_header`); `from_dict` reads it back."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from rope_planning.benchmark.plan_fidelity import MethodFidelity
from rope_planning.benchmark.statistics import PairedComparison


def won_lost_header(baseline: str) -> str:
    """The paired-success column's header, naming its side: won = scenes the row's method solved and `baseline`
    did not, lost = the other way round (the same side in docs/results.md)."""
    return f"won/lost (method vs {baseline})"


@dataclass
class MethodSummary:
    method: str
    n: int
    successes: int
    success_rate: float
    ci_low: float  # 95 % Wilson interval of the success rate
    ci_high: float
    median_final_distance: float  # m
    mean_time_s: float
    mean_attempts: float
    mean_recoveries: float
    drops: int = 0  # trials that ended because a gripper lost the rope (stop reason "dropped")


@dataclass
class RunHeader:
    """What a run was asked for (its run.json; all None for a trials file without one) and where it is."""

    path: str
    task: str | None = None
    suite_name: str | None = None
    suite_id: str | None = None
    budget_s: float | None = None  # s of the budget clock
    budget_clock: str | None = None  # robot, wall, extensions
    seed: int | None = None  # the run seed (trial seeds derive from it per scene)
    trial_function: str | None = None
    n_scenes: int | None = None
    planner_config: dict[str, Any] | None = None  # the resolved PlannerConfig (run.json trial_config)
    suite: str | None = None  # the suite folder
    methods: list[str] | None = None  # in the order the run lists them

    @classmethod
    def from_manifest(cls, path: Any, manifest: dict[str, Any]) -> RunHeader:
        names = [f.name for f in dataclasses.fields(cls) if f.name not in ("path", "planner_config")]
        return cls(path=str(path), **{k: manifest.get(k) for k in names},
                   planner_config=(manifest.get("trial_config") or {}).get("planner_config"))

    @property
    def has_header(self) -> bool:
        return self.task is not None

    def config_lines(self) -> list[str]:
        """The budget clock and the resolved planner config, as printable lines ([] when unknown)."""
        lines = [f"budget clock: {self.budget_clock}"] if self.budget_clock else []
        if isinstance(self.planner_config, dict):  # nested (run header format 4): one dotted key per setting
            pairs: list[tuple[str, Any]] = []
            for k, v in self.planner_config.items():
                pairs += [(f"{k}.{sk}", sv) for sk, sv in v.items()] if isinstance(v, dict) else [(k, v)]
            lines.append("planner config: " + ", ".join(f"{k}={json.dumps(v)}" for k, v in pairs))
        return lines


@dataclass
class SuccessCurve:
    thresholds_m: list[float]
    success: dict[str, list[float]]  # method -> success rate at each threshold


@dataclass
class SuccessTimes:
    n: int  # the method's trials
    times_s: list[float]  # sorted times (s of the budget clock) of its successful trials


@dataclass
class SceneTable:
    methods: list[str]
    rows: list[dict[str, Any]]  # {"scene", "solved_by", "results": {method: {success, final_distance_m, time_s}}}


@dataclass
class BenchmarkReport:
    threshold_m: float  # success: final distance <= this (m)
    baseline: str | None  # the method the paired tests compare against (None: not in the run)
    methods: list[MethodSummary]
    comparisons: list[PairedComparison]
    curve: SuccessCurve
    fidelity: list[MethodFidelity]
    time_to_success: dict[str, SuccessTimes]
    scenes: SceneTable
    run: RunHeader | None = None
    incomplete: dict[str, int] = field(default_factory=dict)  # method -> scenes finished, where fewer than n_scenes
    duplicates_dropped: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The JSON view (report.json): every field, nested dataclasses as dicts, in field order; each comparison
        also names its won/lost side (`method_won`: scenes only the method solved, `method_lost`: only the baseline)."""
        d = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}
        for c in d["comparisons"]:
            c.update(method_won=c["only_method"], method_lost=c["only_baseline"])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BenchmarkReport:
        return cls(
            threshold_m=d["threshold_m"], baseline=d["baseline"],
            methods=[MethodSummary(**m) for m in d["methods"]],
            comparisons=[PairedComparison(**{k: v for k, v in c.items() if k not in _SIDE_KEYS})
                         for c in d["comparisons"]],
            curve=SuccessCurve(**d["curve"]),
            fidelity=[MethodFidelity(**f) for f in d["fidelity"]],
            time_to_success={m: SuccessTimes(**t) for m, t in d["time_to_success"].items()},
            scenes=SceneTable(**d["scenes"]),
            run=None if d.get("run") is None else RunHeader(**d["run"]),
            incomplete=dict(d.get("incomplete") or {}), duplicates_dropped=int(d.get("duplicates_dropped", 0)),
        )


_SIDE_KEYS = ("method_won", "method_lost")  # to_dict's won/lost from the method's side (only_method/only_baseline)


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value
