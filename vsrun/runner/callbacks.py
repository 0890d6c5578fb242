"""Hydra callbacks: the metrics table of a sweep, written when the sweep ends."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

from vsrun.runner.summarize import format_table, summarize

__all__ = ["SummaryCallback"]


class SummaryCallback(Callback):
    """Builds ``summary.csv``/``summary.parquet`` from the job files (joblib/Ray workers share no memory)."""

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        table, csv, _ = summarize(sweep_dir)
        print(format_table(table))
        print(f"summary: {csv}")
