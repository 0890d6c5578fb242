"""Every option of every config group, and the documented combinations, end to end through the CLI entry
point (in process) with short episodes: the run ends as an episode outcome and its outputs are valid.

metrics.json must be strict JSON (no NaN or Infinity: a metric without a value is null), the parquet
table readable with one row per control step, the recording complete when one is saved.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import rerun as rr
from typer.testing import CliRunner

from vsrun.app.cli import app, config_groups
from vsrun.episode.metrics import METRIC_KEYS, STATUSES
from vsrun.outputs.view import verify_recording

SHORT = ["scenario.duration_s=0.2", "record=off", "record.figures=false"]
# record=spawn starts a Rerun viewer window: it needs a display, so it is not run here.
NEEDS_DISPLAY = {("record", "spawn")}
OPTIONS = [(g, o) for g, opts in sorted(config_groups().items()) for o in opts if (g, o) not in NEEDS_DISPLAY]
COMBINATIONS = {
    "quad-target-s-features": ["target=quad", "features=s"],
    "quad-target-tc-features": ["target=quad", "features=tc", "experiment=case1"],
    "quad-target-tc-points-features": ["target=quad", "features=tc_points", "planner=gradient", "experiment=case2"],
    "image-source": ["camera.source=image", "camera.width=320", "camera.height=240"],
    "free-camera-case1": ["robot=camera", "experiment=case1"],
    "free-camera-case2": ["robot=camera", "experiment=case2"],
    "planner-hold": ["planner=hold", "experiment=case1"],
    "planner-fuzzy": ["planner=fuzzy", "fuzzy=aggressive"],
    "planner-gradient": ["planner=gradient", "experiment=case2"],
    "depth-desired": ["estimator=current", "estimator.depth=desired"],
    "depth-plane": ["estimator.depth=plane"],
    "pixel-noise": ["camera.pixel_noise_std=0.5", "seed=3"],
    "obstacle-list": ["scenario.obstacles=[{radius:0.05,waypoints:[[0,0.6,-0.5,0.9],[0.2,0.6,0.5,0.9]]}]"],
    "ramp": ["task.ramp_s=0.1", "controller=extended"],
}


def _reject_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def strict_json(path: Path) -> dict:
    return json.loads(path.read_text(), parse_constant=_reject_constant)


def run(tmp_path: Path, *args: str, command: str = "run") -> tuple[Path, dict]:
    out = tmp_path / "run"
    res = CliRunner().invoke(app, [command, *SHORT, *args, f"hydra.run.dir={out}"])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert res.exit_code in (0, 1), res.output  # converged, or another episode outcome
    metrics = strict_json(out / "metrics.json")
    assert set(metrics) == set(METRIC_KEYS) and metrics["status"] in STATUSES, metrics
    assert res.exit_code == (0 if metrics["status"] == "converged" else 1)
    table = pd.read_parquet(out / "timeseries.parquet")
    assert len(table) == metrics["steps"] > 0
    strict_json(out / "timing.json")
    assert (out / "config.yaml").is_file()
    return out, metrics


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_group_option_runs(tmp_path, group, option):
    extra = [f"{group}={option}"]
    if (group, option) == ("record", "connect"):
        # A Rerun gRPC server in this process stands in for a running viewer.
        server = rr.RecordingStream("vsrun-test-server")
        extra.append(f"record.url={rr.serve_grpc(grpc_port=_free_port(), recording=server)}")
    out, _ = run(tmp_path, *extra)
    assert (out / "recording.rrd").is_file() == (option == "save" and group == "record")


@pytest.mark.parametrize("name", list(COMBINATIONS))
def test_documented_combination_runs(tmp_path, name):
    run(tmp_path, *COMBINATIONS[name])


@pytest.mark.parametrize("command", ["case1", "case2"])
def test_case_commands_run(tmp_path, command):
    _, metrics = run(tmp_path, command=command)
    assert metrics["min_distance_m"] is not None  # the case studies have an obstacle


def test_full_output_run(tmp_path):
    """Every writer on, with rendered frames: recording, figures, tables."""
    out, _ = run(tmp_path, "experiment=case1", "camera.source=image", "camera.width=160", "camera.height=120",
                 "record=save", "record.figures=true")
    verify_recording(out / "recording.rrd")
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"distance_nu.png", "centroid_variance.png", "paths.png", "features.png"} <= figures


def test_free_camera_losing_features_has_no_convergence_time(tmp_path):
    """Full-length case 2 with the free camera (the issue's example): whatever the outcome, a run that did
    not converge reports no convergence or resume time, and its metrics are strict JSON."""
    _, m = run(tmp_path, "robot=camera", "scenario.duration_s=15", command="case2")
    if m["status"] != "converged":
        assert m["convergence_time_s"] is None and m["resume_time_s"] is None, m


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
