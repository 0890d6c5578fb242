"""Hydra callbacks: check a single run's values, never reuse an output directory, and write the
metrics table when a sweep ends.

Hydra swallows exceptions raised in callbacks (they become warnings), so:

- the value check and the directory guard refuse by printing one line and raising ``SystemExit`` (not an
  ``Exception``), before Hydra writes anything into the directory;
- the sweep outcome is left in :data:`LAST_SWEEP` for the CLI, which sets the exit code from it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import OmegaConf, read_write

__all__ = ["SummaryCallback", "LAST_SWEEP"]

# The sweep that ran last in this process: {"dir", "rows", "failed", "summary"} (``summary`` is False
# when the table could not be written). Empty when no sweep started here. Read by the CLI.
LAST_SWEEP: dict[str, Any] = {}


def _refuse(message: str) -> None:
    print(f"vsrun: error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2)


def _select(config: Any, key: str) -> Path | None:
    try:
        value = OmegaConf.select(config, key, throw_on_missing=True)
    except Exception:  # an interpolation that cannot resolve here: let Hydra report it
        return None
    return None if value is None else Path(str(value))


def _holds_runs(directory: Path) -> bool:
    """True if ``directory`` already holds an episode or a sweep (anything but hidden dot files)."""
    return directory.is_dir() and any(not p.name.startswith(".") or p.name == ".hydra"
                                      for p in directory.iterdir())


def _pin_sweep_dir(config: Any, sweep_dir: Path) -> None:
    """Make every job use the sweep directory resolved here, in the parent.

    Launchers recompose each job's config from ``hydra.overrides.hydra`` plus the job's own overrides
    (``load_sweep_config``); only resolver caches such as ``${now:}`` are copied over. A value that
    differs between jobs (``experiment_name`` when sweeping ``experiment=case1,case2``) would scatter the
    jobs over several directories and leave the summary with none. Pinning the resolved path as a
    Hydra override keeps them all in one place whatever the template or the launcher.
    """
    text = str(sweep_dir).replace("\\", "\\\\").replace("'", "\\'")
    with read_write(config.hydra.overrides):
        kept = [o for o in config.hydra.overrides.hydra if not str(o).lstrip("+~").startswith("hydra.sweep.dir=")]
        config.hydra.overrides.hydra = kept + [f"hydra.sweep.dir='{text}'"]


class SummaryCallback(Callback):
    """Guards output directories and builds ``summary.csv``/``summary.parquet`` from the job files
    (joblib and Ray workers share no memory with the parent, so the table is read back from disk)."""

    def on_run_start(self, config: Any, **kwargs: Any) -> None:
        from omegaconf.errors import MissingMandatoryValue

        from vsrun.app.job import check_run
        from vsrun.errors import VsrunError

        # A single run checks its values before Hydra creates the run directory: a bad value costs one
        # line on stderr and leaves no empty directory (in a sweep the job records it as a failed row).
        try:
            check_run(config)
        except MissingMandatoryValue as e:  # a key without default (``???``) that no option or override gave
            _refuse(f"{e.full_key}: missing (the config must give it)")
        except (VsrunError, ValueError) as e:
            _refuse(" ".join(str(e).split()) or type(e).__name__)
        except Exception:  # a bug, not bad input: the job meets it again and the CLI reports it
            pass
        run_dir = _select(config, "hydra.run.dir")
        if run_dir is not None and _holds_runs(run_dir):
            _refuse(f"hydra.run.dir {run_dir} is not empty; nothing was written (pick a new directory)")

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        LAST_SWEEP.clear()
        sweep_dir = _select(config, "hydra.sweep.dir")  # resolves ${now:} once; the launcher reuses it
        if sweep_dir is not None and _holds_runs(sweep_dir):
            _refuse(f"hydra.sweep.dir {sweep_dir} is not empty; nothing was written (pick a new directory)")
        if sweep_dir is not None:
            _pin_sweep_dir(config, sweep_dir)
        LAST_SWEEP.update({"dir": str(sweep_dir), "rows": 0, "failed": 0, "summary": False})

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        # imported here: the summary runs in the parent only, and workers unpickle this callback
        from vsrun.outputs.summarize import failed_rows, format_table, summarize

        sweep_dir = Path(str(config.hydra.sweep.dir))
        LAST_SWEEP["dir"] = str(sweep_dir)
        table, csv, parquet = summarize(sweep_dir)
        failed = failed_rows(table)
        LAST_SWEEP.update({"rows": len(table), "failed": len(failed), "summary": True})
        print(format_table(table))
        for _, row in failed.iterrows():
            print(f"failed: {row['run']}: {row['status']}: {json.dumps(str(row.get('reason', '')))}")
        print(f"summary: {csv} {parquet}", flush=True)
        if config.record.figures is None:
            _sweep_figure(sweep_dir, table)


def _sweep_figure(sweep_dir: Path, table: Any) -> None:
    """``figures/sweep.png`` of the sweep directory, and a line saying where the per-job figures went
    (record.figures unset: not drawn per job, see docs/sweeps.md)."""
    from vsrun.outputs.figures import write_sweep_figure

    swept = [c for c in table.columns if c.startswith("override.") and table[c].nunique(dropna=False) > 1]
    runs = [(" ".join([row["run"] + ":"] + [f"{c.removeprefix('override.')}={row[c]}" for c in swept]),
             sweep_dir / row["run"] / "timeseries.parquet") for _, row in table.iterrows()]
    path = write_sweep_figure(runs, sweep_dir / "figures" / "sweep.png")
    drawn = f"{path} (every job); " if path is not None else ""
    print(f"figures: {drawn}per-job figures are not drawn in a sweep unless record.figures=true", flush=True)
