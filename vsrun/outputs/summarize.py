"""One metrics table for a run or a whole sweep: a row per episode, its overrides as columns.

Rows come from files only (``metrics.json`` and Hydra's ``.hydra/overrides.yaml`` in each run
directory), so the table is the same whether the jobs ran in this process, in joblib workers or on Ray.
``metrics.json`` is the last file a job writes (its commit mark): a run directory without a readable one
(interrupted, killed, crashed while writing) is a row with status ``incomplete``, never a crash.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import yaml

from vsrun.errors import EpisodeError
from vsrun.outputs.campaign import format_summary, is_campaign_dir, write_tables
from vsrun.outputs.io import atomic_path

__all__ = ["collect_runs", "summarize", "format_table", "failed_rows", "SUMMARY_COLUMNS", "FAILED_STATUSES"]

# Shown first in the printed table; every metric is in the files.
SUMMARY_COLUMNS = ("status", "final_error", "convergence_time_s", "pose_error_m", "pose_error_deg", "pose_reached",
                   "min_distance_m", "safety_violated", "relaxed_time_s", "resume_time_s", "min_fov_margin_px",
                   "peak_speed_ratio")

# A job with one of these statuses did not run to the end (an exception, or no readable metrics.json);
# every other status (converged, timeout, lost_features, collision, diverged) is an episode outcome.
FAILED_STATUSES = ("error", "incomplete")


def _run_dirs(root: Path) -> list[Path]:
    """Directories holding one episode: Hydra's ``.hydra`` folder or a ``metrics.json``."""
    dirs = {p.parent for p in root.rglob("metrics.json")} | {p.parent for p in root.rglob(".hydra")}
    return sorted(dirs, key=lambda p: (len(p.relative_to(root).parts), str(p)))


def _overrides(run: Path) -> dict[str, str]:
    f = run / ".hydra" / "overrides.yaml"
    if not f.is_file():
        return {}
    try:
        items = yaml.safe_load(f.read_text()) or []
    except yaml.YAMLError:
        return {}
    out = {}
    for item in items:
        key, _, value = str(item).partition("=")
        out[key.lstrip("+~")] = value
    return out


def collect_runs(root: str | Path) -> pd.DataFrame:
    root = Path(root)
    if not root.is_dir():
        raise EpisodeError(f"summarize: no such directory: {root}")
    rows = []
    for run in _run_dirs(root):
        row: dict = {"run": str(run.relative_to(root)) or "."}
        row.update({f"override.{k}": v for k, v in _overrides(run).items()})
        try:
            metrics = json.loads((run / "metrics.json").read_text())
        except FileNotFoundError:
            metrics = {"status": "incomplete", "reason": "no metrics.json: the job did not finish"}
        except (OSError, ValueError) as e:
            metrics = {"status": "incomplete", "reason": f"metrics.json unreadable: {type(e).__name__}"}
        row.update(metrics)
        rows.append(row)
    if not rows:
        raise EpisodeError(f"summarize: no runs found under {root}")
    return pd.DataFrame(rows)


def summarize(root: str | Path) -> tuple[pd.DataFrame, Path, Path]:
    """Collect the runs under ``root`` and write ``summary.csv`` and ``summary.parquet`` there.

    A campaign directory (``vsrun campaign``) is summarised per controller instead: its results tables
    are rebuilt from the finished passes (also of an interrupted campaign) and the summary is the
    per-controller rates table (``table.attrs["campaign"]`` is set).
    """
    root = Path(root)
    csv, parquet = root / "summary.csv", root / "summary.parquet"
    if is_campaign_dir(root):
        _, table = write_tables(root)
        table.attrs["campaign"] = True
        with atomic_path(parquet, overwrite=True) as tmp:
            table.to_parquet(tmp, index=False)
        return table, csv, parquet
    table = collect_runs(root)
    with atomic_path(csv, overwrite=True) as tmp:
        table.to_csv(tmp, index=False)
    with atomic_path(parquet, overwrite=True) as tmp:
        # Mixed-type object columns (None next to floats) are stored as strings, not rejected.
        table.astype({c: str for c in table.columns if table[c].dtype == object}).to_parquet(tmp, index=False)
    return table, csv, parquet


def failed_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of jobs that did not run to the end (status ``error`` or ``incomplete``)."""
    return table[table["status"].isin(FAILED_STATUSES)] if "status" in table.columns else table.iloc[:0]


def format_table(table: pd.DataFrame) -> str:
    if table.attrs.get("campaign"):
        return format_summary(table)
    cols = ["run"] + [c for c in table.columns if c.startswith("override.")]
    cols += [c for c in SUMMARY_COLUMNS if c in table.columns]
    shown = table[cols].rename(columns=lambda c: c.removeprefix("override."))
    return shown.to_string(index=False, float_format=lambda x: f"{x:.4g}")
