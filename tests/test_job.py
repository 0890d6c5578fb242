"""metrics.json is a run's commit mark: written last, so a writer that fails leaves an ``error`` row in a
sweep (the summary is still written) and a single run without it reads as ``incomplete``.

Through the CLI entry point in this process, so the writer can be made to fail (monkeypatch)."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from cli_helpers import VSRUN, vsrun_env
from typer.testing import CliRunner

from vsrun.app.cli import app

SHORT = ["scenario.duration_s=0.2", "record.figures=false"]


@pytest.fixture
def failing_recording(monkeypatch, tmp_path):
    """The recording (written after the timeseries) raises, as a full disk would."""
    import vsrun.outputs.record

    def boom(*args, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr(vsrun.outputs.record, "write_recording", boom)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_writer_failing_in_a_sweep_is_an_error_row(failing_recording):
    sweep = failing_recording / "sweep"
    res = CliRunner().invoke(app, ["case1", "-m", "gains.gamma1=1,3", "record=save", *SHORT,
                                   f"hydra.sweep.dir={sweep}"])
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    table = pd.read_csv(sweep / "summary.csv")
    assert list(table["status"]) == ["error", "error"]
    assert all("No space left on device" in r for r in table["reason"])
    for job in ("0", "1"):
        d = sweep / job
        assert (d / "timeseries.parquet").is_file()  # written before the failing writer
        assert json.loads((d / "metrics.json").read_text())["status"] == "error"


def test_single_run_with_a_failing_writer_is_an_error(failing_recording):
    run = failing_recording / "run"
    res = CliRunner().invoke(app, ["case1", "record=save", *SHORT, f"hydra.run.dir={run}"])
    assert res.exit_code == 3 and "No space left on device" in res.output, res.output
    assert (run / "timeseries.parquet").is_file() and not (run / "recording.rrd").exists()
    # Hydra's job-end callback records the failure; it never claims the run finished.
    assert json.loads((run / "metrics.json").read_text())["status"] == "error"


def test_killed_run_is_incomplete(tmp_path):
    """A job killed mid-episode leaves a run directory without metrics.json: summarize says incomplete."""
    run = tmp_path / "run"
    proc = subprocess.Popen([str(VSRUN), "case1", "scenario.duration_s=60", "record=off", f"hydra.run.dir={run}"],
                            cwd=tmp_path, env=vsrun_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(600):  # Hydra writes .hydra/ before the episode starts
            if (run / ".hydra" / "config.yaml").is_file():
                break
            time.sleep(0.1)
        time.sleep(1.0)
    finally:
        proc.kill()
        proc.wait()
    assert not (run / "metrics.json").exists()
    res = CliRunner().invoke(app, ["summarize", str(run)])
    assert res.exit_code == 0, res.output
    assert "incomplete" in res.output
    assert pd.read_csv(run / "summary.csv")["status"].tolist() == ["incomplete"]


def test_metrics_json_is_the_last_file_written(tmp_path, monkeypatch):
    """Every other output is in place when metrics.json appears."""
    import vsrun.app.job as job

    seen: list[set[str]] = []
    real = job.atomic_write_json

    def spy(path, obj, **kwargs):
        if Path(path).name == "metrics.json":
            seen.append({p.name for p in Path(path).parent.iterdir()})
        return real(path, obj, **kwargs)

    monkeypatch.setattr(job, "atomic_write_json", spy)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["case1", "record=save", *SHORT, f"hydra.run.dir={tmp_path / 'run'}"])
    assert res.exit_code in (0, 1), res.output
    assert len(seen) == 1 and {"config.yaml", "timeseries.parquet", "recording.rrd", "timing.json"} <= seen[0]


def test_every_file_is_fsynced_and_the_directory_once_after_metrics_json(tmp_path, monkeypatch):
    """The job's files are each fsynced before their rename; the job directory is fsynced after
    metrics.json only (that fsync makes the earlier renames in it durable too)."""
    import vsrun.outputs.io as io

    synced: list[str] = []
    real_file, real_dir = io._fsync_file, io._fsync_dir
    monkeypatch.setattr(io, "_fsync_file", lambda p: (synced.append(f"file {Path(p).suffix}"), real_file(p)))
    monkeypatch.setattr(io, "_fsync_dir", lambda d: (synced.append(f"dir {Path(d).name}"), real_dir(d)))
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["case1", "record=off", *SHORT, f"hydra.run.dir={tmp_path / 'run'}"])
    assert res.exit_code in (0, 1), res.output
    # config.yaml, timeseries.parquet, timing.json, metrics.json (temporary names keep the suffix)
    assert synced == ["file .yaml", "file .parquet", "file .json", "file .json", "dir run"]
