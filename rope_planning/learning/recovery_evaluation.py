"""Escape-rate evaluation of recovery choosers on stuck states, with paired statistics.

From each stuck state three choosers pick one action, which is executed in the simulator; the
chooser "escaped" when the true next state is not stuck (its recovery probability, labelled with
the dynamics and classifier, exceeds the stuck threshold):
  network      best of `n` sampled valid actions by the recovery network;
  random       one random valid action;
  model_based  best of the same `n` candidates by the recovery probability of the dynamics'
               predicted next state (no network, no simulator).
Diagnostic (not a chooser, not run by default): any_candidate = whether any of the `n` candidates
escapes, the ceiling of every best-of-`n` chooser (each candidate simulated: n times the cost).
All choosers face the same states (and the network and model-based the same candidates), so the
comparisons are paired: exact one-sided McNemar test on the discordant states.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from rope_planning.learning.paired_tests import bootstrap_rate_ci, bootstrap_ratio_ci, discordant, mcnemar_exact
from rope_planning.learning.recovery_labels import WorldCache, true_recovery_probability
from rope_planning.scenes import Scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks import Task
from rope_planning.tasks.feasibility import sample_valid_action, sample_valid_actions

CHOOSERS = ("network", "random", "model_based")
DIAGNOSTICS = ("any_candidate",)


@dataclass(frozen=True)
class RecoveryLabeller:
    """A state's label: `true_recovery_probability` with these models, task, `n` sampled actions and world cache."""

    dynamics: Any
    classifier: Any
    task: Task
    n: int = 32
    worlds: WorldCache = field(default_factory=WorldCache)

    def __call__(self, states: np.ndarray, obstacles: Any, rng: np.random.Generator) -> np.ndarray:
        """Recovery probability of each state [B, S] in `obstacles` -> [B]."""
        return true_recovery_probability(self.dynamics, self.classifier, self.task, states, obstacles, rng, self.n,
                                         self.worlds)


@dataclass(frozen=True)
class EscapeOptions:
    """`seed`: state i's random streams are drawn from (seed, i); `n`: candidate actions per state and sampled
    actions per label; `stuck_threshold`: a next state whose recovery probability exceeds it escaped;
    `choosers`: of CHOOSERS + DIAGNOSTICS; `progress`: a bar per evaluated state (stderr)."""

    seed: int = 0
    n: int = 32
    stuck_threshold: float = 0.0
    choosers: tuple[str, ...] = CHOOSERS
    progress: bool = False


def _model_based_choice(label: RecoveryLabeller, state: np.ndarray, candidates: np.ndarray, obstacles: list[Any],
                        rng: np.random.Generator) -> int:
    rep = np.repeat(state[None].astype(np.float32), len(candidates), 0)
    predicted = label.dynamics.predict(rep, candidates, [obstacles] * len(candidates))
    return int(np.argmax(label(predicted, obstacles, rng)))


def escape_outcomes(model: Any, dynamics: Any, classifier: Any, task: Task, states: np.ndarray, scenes: list[Scene],
                    options: EscapeOptions | None = None, **keywords: Any) -> dict[str, np.ndarray]:
    """Per stuck state [N, S] (in `scenes` [N]): whether each chooser escaped in one simulated action
    -> {chooser: bool [N]}. `model` (the recovery network) is needed only for "network". `options` (or its
    fields as `keywords`): `EscapeOptions`. State i's random streams depend only on (seed, i), so every
    chooser and network sees the same draws."""
    if options is not None and keywords:
        raise TypeError("escape_outcomes takes options or EscapeOptions keywords, not both")
    o = options or EscapeOptions(**keywords)
    seed, n, choosers = o.seed, o.n, o.choosers
    unknown = set(choosers) - set(CHOOSERS + DIAGNOSTICS)
    if unknown:
        raise ValueError(f"unknown choosers {sorted(unknown)}; choose from {CHOOSERS + DIAGNOSTICS}")
    label = RecoveryLabeller(dynamics, classifier, task, n, WorldCache())
    worlds = label.worlds
    envs: dict[int, RopeEnv] = {}
    out: dict[str, list[bool]] = {c: [] for c in choosers}
    bar = tqdm(zip(np.asarray(states, dtype=float), scenes), total=len(scenes), desc="recovery: simulated escapes",
               unit="state", disable=not o.progress, leave=False)
    for i, (state, scene) in enumerate(bar):
        obs, world = scene.obstacles, worlds(scene.obstacles)
        candidates = sample_valid_actions(task, state, np.random.default_rng([seed, i, 0]), n, world)
        actions = {}
        if "network" in choosers:
            scores = model.recovery_probability(np.repeat(state[None], n, 0), candidates, obs)
            actions["network"] = candidates[int(np.argmax(scores))]
        if "random" in choosers:
            actions["random"] = sample_valid_action(task, state, np.random.default_rng([seed, i, 1]), world)
        if "model_based" in choosers:
            k = _model_based_choice(label, state, candidates, obs, np.random.default_rng([seed, i, 2]))
            actions["model_based"] = candidates[k]
        env = envs.setdefault(id(scene), RopeEnv(task, scene))
        if "any_candidate" in choosers:
            nexts = []
            for a in candidates:
                env.set_state(state)
                nexts.append(env.step(a)[0])
            p = label(np.asarray(nexts), obs, np.random.default_rng([seed, i, 3]))
            out["any_candidate"].append(bool(np.any(p > o.stuck_threshold)))
        for name in (c for c in choosers if c in actions):
            env.set_state(state)
            nxt = env.step(actions[name])[0]
            p = label(nxt[None], obs, np.random.default_rng([seed, i, 3]))[0]
            out[name].append(bool(p > o.stuck_threshold))
    return {c: np.asarray(v, dtype=bool) for c, v in out.items()}


def escape_figures(outcomes: dict[str, np.ndarray], baseline: str = "random", n_boot: int = 10000,
                   seed: int = 0) -> dict[str, float | int]:
    """Rates with bootstrap 95 % CIs and, for every other chooser against `baseline`, the ratio of
    rates (paired bootstrap CI) and the one-sided exact McNemar test (H1: chooser > baseline).
    Outcomes are bool [N] or [N, K] (K seeds on the same states: rows are resampled together; the
    McNemar counts then pool all N*K pairs). Flat dict of floats / ints."""
    fig: dict[str, float | int] = {}
    for name, x in outcomes.items():
        if len(x) == 0:
            fig[f"escape_rate_{name}"] = float("nan")
            continue
        lo, hi = bootstrap_rate_ci(x, n_boot, seed)
        fig.update({f"escape_rate_{name}": float(np.mean(x)), f"escape_rate_{name}_ci_low": lo,
                    f"escape_rate_{name}_ci_high": hi})
    base = outcomes[baseline]
    for name, x in outcomes.items():
        if name == baseline or len(x) == 0 or len(base) == 0:
            continue
        lo, hi = bootstrap_ratio_ci(x, base, n_boot, seed)
        b, c = discordant(np.ravel(x), np.ravel(base))
        rate_base = float(np.mean(base))
        fig.update({f"ratio_{name}_{baseline}": float(np.mean(x)) / rate_base if rate_base else float("inf"),
                    f"ratio_{name}_{baseline}_ci_low": lo, f"ratio_{name}_{baseline}_ci_high": hi,
                    f"pairs_{name}_not_{baseline}": b, f"pairs_{baseline}_not_{name}": c,
                    f"mcnemar_p_{name}_gt_{baseline}": mcnemar_exact(b, c)})
    return fig


def timed_escape_figures(model: Any, dynamics: Any, classifier: Any, task: Task, states: np.ndarray,
                         scenes: list[Scene], options: EscapeOptions = EscapeOptions()
                         ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """`escape_outcomes` then `escape_figures` (plus "evaluate_seconds"); returns (figures, outcomes)."""
    start = time.perf_counter()
    outcomes = escape_outcomes(model, dynamics, classifier, task, states, scenes, options)
    figures = escape_figures(outcomes, seed=options.seed)
    return {**figures, "evaluate_seconds": round(time.perf_counter() - start, 1)}, outcomes
