"""One campaign pass in a worker: every controller's episode on the same obstacles, as result rows.

Workers get typed specs (no Hydra is imported here: a worker starts with the episode core only). The
reference controller runs first; its ρ2 outcome labels the pass ``avoidable`` or ``unavoidable``. An
episode that raises is a row with status ``error`` and the reason; the pass goes on.
"""

from __future__ import annotations

import pickle
import re
from dataclasses import dataclass, replace

import numpy as np

from vsrun.episode.loop import run_episode
from vsrun.episode.spec import EpisodeSpec
from vsrun.sim.obstacles import HumanArmSpec, ObstacleSpec

__all__ = ["PassTask", "run_pass", "run_pass_pickled", "episode_of", "outcome_row", "environment_contact",
           "warm_worker"]

_ENVIRONMENT = ("table", "floor")


@dataclass(frozen=True, slots=True)
class PassTask:
    index: int
    duration_s: float
    obstacles: tuple[ObstacleSpec, ...]
    arms: tuple[HumanArmSpec, ...] = ()


def episode_of(spec: EpisodeSpec, task: PassTask) -> EpisodeSpec:
    return spec.with_(scene=replace(spec.scene, obstacles=list(task.obstacles), arms=list(task.arms)),
                      duration_s=task.duration_s)


def environment_contact(metrics: dict) -> str:
    """``table``, ``floor``, ``self`` or "" from the metrics (the key itself when the episode reports it)."""
    if "environment_contact" in metrics:
        return metrics.get("environment_contact") or ""
    if metrics.get("status") != "collision":
        return ""
    # the loop's reason: "contact link6/table, link7/table at t = ..." (geom pairs)
    pairs = re.findall(r"(\w+)/(\w+)", str(metrics.get("reason", "")).split(" at t")[0])
    names = {name for pair in pairs for name in pair}
    hit = [e for e in _ENVIRONMENT if e in names]
    return hit[0] if hit else ("self" if pairs else "")


def outcome_row(result, rho2: float) -> dict:
    """The metrics of an episode plus the campaign's own columns (JSON-ready)."""
    m = dict(result.metrics)
    row = {k: (v if not isinstance(v, np.generic) else v.item()) for k, v in m.items()}
    row["environment_contact"] = environment_contact(m)
    if "first_violation_time_s" not in m:
        ts = result.timeseries
        below = np.flatnonzero(ts.distance[: ts.n] < rho2)
        row["first_violation_time_s"] = float(ts.t[below[0]]) if below.size else None
    d = m.get("min_distance_m")
    row["obstacle_collision"] = bool(d is not None and d < 0.0)
    return row


def run_pass(task: PassTask, specs: dict[str, EpisodeSpec], reference: str) -> list[dict]:
    """Rows (one per controller, the reference first) of one pass; the pass label on every row."""
    rows = []
    for name in [reference] + [c for c in specs if c != reference]:
        spec = specs[name]
        try:
            row = outcome_row(run_episode(episode_of(spec, task)), spec.controller.nu1.rho2)
        except Exception as e:  # one broken episode must not cost the campaign: a row says why
            row = {"status": "error", "reason": f"{type(e).__name__}: {e}"}
        rows.append({"pass": task.index, "controller": name, "sensing": spec.sensing.kind, **row})
    ref = rows[0]
    label = ("unknown" if ref["status"] == "error" else
             "unavoidable" if ref.get("safety_violated") else "avoidable")
    for row in rows:
        row["label"] = label
    return rows


def run_pass_pickled(task: PassTask, specs: bytes, reference: str) -> list[dict]:
    """:func:`run_pass` with the specs as pickle bytes (the Ray backend). Ray's zero-copy deserialisation
    gives read-only arrays, which no compiled kernel's signature takes (the fuzzy planner's tables): the
    numpy references would run instead and give other last bits than a joblib worker. Unpickled here,
    the arrays are ordinary writeable ones, as in a joblib worker."""
    return run_pass(task, pickle.loads(specs), reference)


def warm_worker() -> None:
    """What a worker's first pass would pay before its first step: this module's imports (done by
    unpickling this function) and loading the compiled kernels."""
    import gc

    from vsrun import jit

    if jit.ENABLED:
        jit.warm()
    gc.freeze()  # the worker's collections (and its exit's) then skip the modules and kernels it keeps
