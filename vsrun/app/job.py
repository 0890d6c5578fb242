"""One Hydra job: validate the composed config, run the episode, write its outputs atomically.

``metrics.json`` is written last: it is the commit mark of a run, so a directory without it is a job that
did not finish (``vsrun summarize`` reports it as ``incomplete``). Every file is fsynced before it is
renamed into place; the directory is fsynced once, after ``metrics.json`` (which makes the earlier
renames in it durable too), not after each file.

An output that fails (a figure, the snapshots without an OpenGL platform, the recording, the table)
never costs the episode's result: the other outputs are still written, ``metrics.json`` keeps the
episode's status and metrics and names the failed outputs under ``failed_outputs``, stderr has one line
per failed output, and a single run that converged exits with :data:`vsrun.app.cli.OUTPUT_FAILED`.

A failing job never raises: Hydra would stop the basic launcher and skip a sweep's summary, and print a
line of its own for a single run. When the episode itself failed (or its config), its ``metrics.json``
records status ``error`` with the reason and a sweep's other jobs go on; a single run leaves the exception
in :data:`LAST_ERROR`, which the CLI reports in one line with a non-zero exit. A single run's bad input
never gets that far: :func:`check_run` refuses it before Hydra makes the run's directory.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import OmegaConf

from vsrun.app.progress import progress
from vsrun.outputs.io import atomic_write_json, atomic_write_text, failure_line

__all__ = ["FAILED_OUTPUTS", "check_run", "run_job", "write_outputs", "LAST_ERROR", "LAST_RESULT"]

# metrics.json key naming the outputs that failed ("name: reason; ..."), present only when one did.
FAILED_OUTPUTS = "failed_outputs"

# The last job's metrics in this process, read by the CLI to set its exit code (single runs).
LAST_RESULT: dict[str, Any] = {}
# What the last single run in this process raised (empty: nothing), read by the CLI to report it.
LAST_ERROR: list[Exception] = []


def write_outputs(result: Any, plain: dict[str, Any], out: Path,
                  figures: bool = True) -> tuple[dict[str, float], dict[str, str]]:
    """config.yaml (``plain``: the job's resolved config, :func:`vsrun.app.config.plain_config`),
    timeseries.parquet, recording.rrd, figures/*.png (snapshots.png too) when ``figures``; not
    metrics.json, the commit mark, which the caller writes once everything else is in place. Returns
    timings (s) and the outputs that failed, by name (``figures/snapshots.png``...), each with its reason
    on one line: a writer that raises costs its own output only, never the episode's result or the others.

    Each writer is imported only when it runs: a sweep worker with ``record=off`` and no figures never
    loads rerun or matplotlib.
    """
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    failed: dict[str, str] = {}

    def attempt(name: str, write: Callable[[], object], timing: str | None = None) -> None:
        t0 = time.perf_counter()
        try:
            write()
        except Exception as e:  # an output's failure is reported, the episode's result stays
            failed[name] = failure_line(e)
        else:
            if timing:
                timings[timing] = timings.get(timing, 0.0) + time.perf_counter() - t0

    attempt("config.yaml", lambda: atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(plain), sync_dir=False))

    def parquet() -> None:
        from vsrun.outputs.tables import write_timeseries

        write_timeseries(result.timeseries, result.scene, out / "timeseries.parquet", sync_dir=False)

    attempt("timeseries.parquet", parquet, "parquet_s")
    record = plain["record"]
    if record["mode"] != "off":
        def recording() -> None:
            from vsrun.app.config import params_of
            from vsrun.outputs.record import record_episode
            from vsrun.outputs.settings import RecordSettings

            record_episode(result, out / "recording.rrd", params_of(RecordSettings, record, "record"),
                           case=plain["experiment_name"])

        name = "recording.rrd" if record["mode"] == "save" else f"recording (record={record['mode']})"
        attempt(name, recording, "recording_s")
    if figures:
        writers: dict[str, Callable[[], object]] = {}

        def prepare() -> None:
            from vsrun.app.config import snapshot_settings
            from vsrun.outputs.figures import figure_writers

            writers.update(figure_writers(result.timeseries, result.scene, out / "figures", spec=result.spec,
                                          snapshots=snapshot_settings(plain)))

        attempt("figures", prepare, "figures_s")
        for file, write in writers.items():
            attempt(f"figures/{file}", write, "figures_s")
    return timings, failed


def check_run(cfg: Any) -> None:
    """Every check of a run's config that needs no episode to run, raising the first one's error (a
    :class:`vsrun.errors.ConfigError` naming the key): the config's own (:func:`vsrun.app.config.validate`),
    its conversion to the episode's spec (the planner, the model file, the poses solved by IK) and the
    episode's construction (the checks across what it builds: the camera's rate against the control rate,
    the barriers' gains against the control period, the sensing against the barriers...)."""
    from vsrun.app.config import episode_spec, plain_config, validate
    from vsrun.episode.loop import Episode

    plain = plain_config(cfg)
    validate(plain)
    Episode(episode_spec(plain)).close()


def run_job(cfg: Any) -> dict[str, Any]:
    from vsrun.app.config import episode_spec, plain_config, validate
    from vsrun.episode.loop import run_episode
    from vsrun.vision.symmetry import feature_target_note, symmetry_order

    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    sweeping = hc.mode == RunMode.MULTIRUN
    LAST_RESULT.clear()
    LAST_ERROR.clear()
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
        timings, failed = write_outputs(result, plain, out, figures=figures)
        timings["episode_s"] = wall
        timings["pid"] = os.getpid()  # which worker ran it: a sweep's per-worker job costs (vsrun bench)
        # Wall-clock numbers live apart from metrics.json, which must be bit-identical across reruns.
        atomic_write_json(out / "timing.json", timings, sync_dir=False)
        metrics = result.metrics
        if failed:  # the episode's own status and metrics stay; the failed outputs are named beside them
            metrics = {**metrics, FAILED_OUTPUTS: "; ".join(f"{k}: {v}" for k, v in failed.items())}
            for name, reason in failed.items():
                print(f"vsrun: output {name} failed: {reason}", file=sys.stderr, flush=True)
        atomic_write_json(out / "metrics.json", metrics)
    except Exception as e:  # a bad value or a bug must not cost the rest of a sweep; a single run's: the CLI's
        metrics = {"status": "error", "reason": f"{type(e).__name__}: {e}"}
        atomic_write_json(out / "metrics.json", metrics)
        if not sweeping:
            LAST_ERROR.append(e)
    LAST_RESULT.update(metrics)
    LAST_RESULT["output_dir"] = str(out)
    if not sweeping and not LAST_ERROR:
        _print_headline(out, metrics)
    return metrics


def _print_headline(out: Path, m: dict[str, Any]) -> None:
    keys = ("status", "final_error", "convergence_time_s", "min_distance_m", "relaxed_time_s", "resume_time_s")
    print(json.dumps({k: m.get(k) for k in keys}))
    print(f"outputs: {out}")
