"""metrics.json is a run's commit mark, written last; an output that fails never costs the episode's
result: the other outputs are written, metrics.json keeps the episode's status and metrics and names the
failed output, stderr has one line for it, and a converged single run exits OUTPUT_FAILED (4).

Through the CLI entry point in this process, so a writer can be made to fail (monkeypatch of vsrun's own
writers)."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from cli_helpers import VSRUN, vsrun_env
from typer.testing import CliRunner

from vsrun.app.cli import OUTPUT_FAILED, app
from vsrun.app.job import FAILED_OUTPUTS
from vsrun.errors import EpisodeError

SHORT = ["scenario.duration_s=0.2", "record.figures=false"]
# ibvs converges at 2.13 s on case 1, before the obstacle arrives: a converged run in 2.4 s
CONVERGED = ["controller=ibvs", "scenario.duration_s=2.4"]


@pytest.fixture
def failing_recording(monkeypatch, tmp_path):
    """The recording (written after the timeseries) raises, as a full disk would."""
    import vsrun.outputs.record

    def boom(*args, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr(vsrun.outputs.record, "write_recording", boom)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _output_lines(res) -> list[str]:
    return [line for line in res.output.splitlines() if line.startswith("vsrun: output ")]


def test_writer_failing_in_a_sweep_keeps_the_results(failing_recording):
    sweep = failing_recording / "sweep"
    res = CliRunner().invoke(app, ["case1", "-m", "gains.gamma1=1,3", "record=save", *SHORT,
                                   f"hydra.sweep.dir={sweep}"])
    assert res.exit_code == 0, res.output  # every job has its result
    assert "Traceback" not in res.output
    assert len(_output_lines(res)) == 2  # one line per job
    table = pd.read_csv(sweep / "summary.csv")
    assert list(table["status"]) == ["timeout", "timeout"]
    assert all("recording.rrd: OSError: No space left on device" == r for r in table[FAILED_OUTPUTS])
    for job in ("0", "1"):
        d = sweep / job
        assert (d / "timeseries.parquet").is_file() and not (d / "recording.rrd").exists()
        assert json.loads((d / "metrics.json").read_text())["status"] == "timeout"


def test_single_run_with_a_failing_writer_keeps_the_episode(failing_recording):
    run = failing_recording / "run"
    res = CliRunner().invoke(app, ["case1", "record=save", *SHORT, f"hydra.run.dir={run}"])
    assert res.exit_code == 1, res.output  # the episode's own outcome (timeout) comes first
    assert _output_lines(res) == ["vsrun: output recording.rrd failed: OSError: No space left on device"]
    assert "Traceback" not in res.output
    assert (run / "timeseries.parquet").is_file() and not (run / "recording.rrd").exists()
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "timeout" and metrics["steps"] == 20
    assert metrics[FAILED_OUTPUTS] == "recording.rrd: OSError: No space left on device"


def test_converged_run_with_a_failing_figure_exits_output_failed(monkeypatch, tmp_path):
    """The snapshots fail (as without an OpenGL platform); the four plots, the table and the recording are
    written, metrics.json says converged, and the exit code is OUTPUT_FAILED."""
    import vsrun.outputs.figures

    def no_gl(*args, **kwargs):
        raise RuntimeError("an OpenGL platform library has not been loaded\ninto this process")

    monkeypatch.setattr(vsrun.outputs.figures, "render_snapshots", no_gl)
    monkeypatch.chdir(tmp_path)
    run, reference = tmp_path / "run", tmp_path / "reference"
    res = CliRunner().invoke(app, ["case1", *CONVERGED, f"hydra.run.dir={run}"])
    assert res.exit_code == OUTPUT_FAILED == 4, res.output
    assert _output_lines(res) == ["vsrun: output figures/snapshots.png failed: RuntimeError: an OpenGL platform "
                                  "library has not been loaded into this process"]
    assert "Traceback" not in res.output
    names = {p.name for p in (run / "figures").iterdir()}
    assert names == {"distance_nu.png", "centroid_variance.png", "paths.png", "features.png"}
    assert (run / "timeseries.parquet").is_file() and (run / "recording.rrd").is_file()
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "converged" and metrics[FAILED_OUTPUTS].startswith("figures/snapshots.png: ")
    # the episode's metrics are those of the same run without the failure
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    ok = CliRunner().invoke(app, ["case1", *CONVERGED, "record=off", "record.figures=false",
                                  f"hydra.run.dir={reference}"])
    assert ok.exit_code == 0, ok.output
    assert {k: v for k, v in metrics.items() if k != FAILED_OUTPUTS} == json.loads(
        (reference / "metrics.json").read_text())


@pytest.mark.parametrize(("error", "code", "line"), [
    (EpisodeError("step: the command must be 7 finite values"), 2,
     "vsrun: error: step: the command must be 7 finite values"),
    (RuntimeError("a bug"), 3, "vsrun: error: internal error: RuntimeError: a bug (rerun with --debug for the "
                               "traceback)"),
])
def test_an_episode_that_raises_is_one_line_and_its_directory_says_why(monkeypatch, tmp_path, error, code, line):
    """What only the running episode finds (it raises mid-run) is reported by the CLI in one line, Hydra's own
    "Error executing job" line never printed; metrics.json records status error; --debug raises it."""
    import vsrun.episode.loop

    def fails(*args, **kwargs):
        raise error

    monkeypatch.setattr(vsrun.episode.loop, "run_episode", fails)
    run = tmp_path / "run"
    res = CliRunner().invoke(app, ["case1", *SHORT, f"hydra.run.dir={run}"])
    assert res.exit_code == code, res.output
    assert res.stderr.splitlines() == [line]
    assert json.loads((run / "metrics.json").read_text()) == {"status": "error",
                                                               "reason": f"{type(error).__name__}: {error}"}
    res = CliRunner().invoke(app, ["case1", *SHORT, f"hydra.run.dir={tmp_path / 'debug'}", "--debug"])
    assert res.exception is error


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
