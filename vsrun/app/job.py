"""One Hydra job: validate the composed config, run the episode, write its outputs atomically.

``metrics.json`` is written last: it is the commit mark of a run, so a directory without it is a job that
did not finish (``vsrun summarize`` reports it as ``incomplete``). Every file is fsynced before it is
renamed into place; the directory is fsynced once, after ``metrics.json`` (which makes the earlier
renames in it durable too), not after each file (3-4 ms each, about 7 % of a case-1 episode).

Inside a sweep a failing job never raises (Hydra would stop the basic launcher and skip the summary):
whichever step failed, running the episode or any writer, its ``metrics.json`` records status ``error``
with the reason and the other jobs go on. A single run re-raises, so the CLI prints one line and exits non-zero.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode

from vsrun.app.progress import progress
from vsrun.outputs.io import atomic_write_json, atomic_write_text, container_yaml

__all__ = ["run_job", "write_outputs", "LAST_RESULT"]

# The last job's metrics in this process, read by the CLI to set its exit code (single runs).
LAST_RESULT: dict[str, Any] = {}


def write_outputs(result: Any, plain: dict[str, Any], out: Path, figures: bool = True) -> dict[str, float]:
    """config.yaml (``plain``: the job's resolved config, :func:`vsrun.app.config.plain_config`),
    timeseries.parquet, recording.rrd, figures/*.png (snapshots.png too) when ``figures``; not
    metrics.json, the commit mark, which the caller writes once everything else is in place. Returns
    timings (s).

    Each writer is imported only when it runs: a sweep worker with ``record=off`` and no figures never
    loads rerun or matplotlib (about a second of start-up per worker, issue 13).
    """
    from vsrun.outputs.tables import write_timeseries

    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    atomic_write_text(out / "config.yaml", container_yaml(plain), sync_dir=False)
    t0 = time.perf_counter()
    write_timeseries(result.timeseries, result.scene, out / "timeseries.parquet", sync_dir=False)
    timings["parquet_s"] = time.perf_counter() - t0
    record = plain["record"]
    if record["mode"] != "off":
        from vsrun.outputs.record import write_recording

        t0 = time.perf_counter()
        write_recording(result.timeseries, result.scene, out / "recording.rrd", decimate=record["decimate"],
                        mode=record["mode"], url=record["url"], frames=result.frames)
        timings["recording_s"] = time.perf_counter() - t0
    if figures:
        from vsrun.app.config import snapshot_settings
        from vsrun.outputs.figures import write_figures

        t0 = time.perf_counter()
        write_figures(result.timeseries, result.scene, out / "figures", spec=result.spec,
                      snapshots=snapshot_settings(plain))
        timings["figures_s"] = time.perf_counter() - t0
    return timings


def run_job(cfg: Any) -> dict[str, Any]:
    from vsrun.app.config import episode_spec, plain_config, validate
    from vsrun.episode.loop import run_episode
    from vsrun.vision.symmetry import feature_target_note, symmetry_order

    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    sweeping = hc.mode == RunMode.MULTIRUN
    LAST_RESULT.clear()
    try:
        plain = plain_config(cfg)  # once: validation, the episode's spec and config.yaml read it
        validate(plain)
        t0 = time.perf_counter()
        name = plain["experiment_name"]
        label = name if not sweeping else f"{name} #{hc.job.num}"
        spec = episode_spec(plain)
        note = feature_target_note(spec.features, symmetry_order(spec.scene.target.local_corners()))
        if note:
            print(note, file=sys.stderr)
        with progress(float(plain["scenario"]["duration_s"]), label) as tick:
            result = run_episode(spec, on_progress=tick)
        wall = time.perf_counter() - t0
        # record.figures unset (None): drawn for a single run, not per job of a sweep, where they cost
        # several times the episode (3.1 s against 0.62 s for case 1); the sweep draws one figure after.
        figures = plain["record"]["figures"] if plain["record"]["figures"] is not None else not sweeping
        timings = write_outputs(result, plain, out, figures=figures)
        timings["episode_s"] = wall
        timings["pid"] = os.getpid()  # which worker ran it: a sweep's per-worker job costs (vsrun bench)
        # Wall-clock numbers live apart from metrics.json, which must be bit-identical across reruns.
        atomic_write_json(out / "timing.json", timings, sync_dir=False)
        metrics = result.metrics
        atomic_write_json(out / "metrics.json", metrics)
    except Exception as e:  # a bad value or a bug must not cost the rest of a sweep; single runs see it
        if not sweeping:
            raise
        metrics = {"status": "error", "reason": f"{type(e).__name__}: {e}"}
        atomic_write_json(out / "metrics.json", metrics)
    LAST_RESULT.update(metrics)
    LAST_RESULT["output_dir"] = str(out)
    if not sweeping:
        _print_headline(out, metrics)
    return metrics


def _print_headline(out: Path, m: dict[str, Any]) -> None:
    keys = ("status", "final_error", "convergence_time_s", "min_distance_m", "relaxed_time_s", "resume_time_s")
    print(json.dumps({k: m.get(k) for k in keys}))
    print(f"outputs: {out}")
