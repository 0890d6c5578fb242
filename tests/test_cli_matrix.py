"""Every option of every config group, the documented keys and combinations, end to end through the CLI
entry point (in process): the run ends as an episode outcome, its outputs are valid, and the option took
effect. An option that changes the composed config must change the run (metrics or time series) against
the default run; the default option must leave it identical.

The runs last 6 s of case 1: the obstacle comes within ρ1 of the elbow from 4.4 s, closest at 5.4 s, so
the controller, planner, fuzzy, feature, estimator and camera options act during the interaction.

metrics.json must be strict JSON (no NaN or Infinity: a metric without a value is null), the parquet
table readable with one row per control step, the recording complete when one is saved.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rerun as rr
import yaml
from typer.testing import CliRunner

from vsrun.app.cli import app, config_groups
from vsrun.episode.metrics import METRIC_KEYS, STATUSES
from vsrun.outputs.view import verify_recording

QUIET = ["record=off", "record.figures=false"]
REACH = ["experiment=case1", "scenario.duration_s=6", *QUIET]  # through the closest approach
RHO1 = 0.3  # nu1's rho1 in case 1
# record=spawn starts a Rerun viewer window: it needs a display, so it is not run here.
NEEDS_DISPLAY = {("record", "spawn")}
OPTIONS = [(g, o) for g, opts in sorted(config_groups().items()) for o in opts if (g, o) not in NEEDS_DISPLAY]
# Documented keys (README) beside the groups: each against the default run.
KEYS = {
    "planner-hold": ["planner=hold"],
    "planner-gradient": ["planner=gradient"],
    "planner-fuzzy-aggressive": ["planner=fuzzy", "fuzzy=aggressive"],
    "depth-desired": ["estimator.depth=desired"],
    "quad-target-tc-features": ["target=quad", "features=tc"],
    "quad-target-tc-points-features": ["target=quad", "features=tc_points"],
    "depth-plane": ["estimator.depth=plane"],
    "image-source": ["camera.source=image", "camera.width=160", "camera.height=120"],
    "pixel-noise": ["camera.pixel_noise_std=0.5"],
    "fovy": ["camera.fovy_deg=70"],
    "gains": ["gains.gamma1=5"],
    "nu1": ["controller.nu1.rho1=0.4"],
    "convergence-tol": ["metrics.convergence_tol=0.5"],
    "control-rate": ["sim.control_rate_hz=50"],
    "ramp": ["task.ramp_s=1", "controller=extended"],
    "quad-target-s-features": ["target=quad", "features=s"],
    "obstacle-list": ["scenario.obstacles=[{radius:0.05,waypoints:[[0,0.6,-0.5,0.9],[6,0.6,0.5,0.9]]}]"],
}


def _reject_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def strict_json(path: Path) -> dict:
    return json.loads(path.read_text(), parse_constant=_reject_constant)


class Run:
    def __init__(self, out: Path, metrics: dict, table: pd.DataFrame) -> None:
        self.out, self.metrics, self.table = out, metrics, table
        self.config = yaml.safe_load((out / "config.yaml").read_text())

    def same_as(self, other: Run) -> bool:
        return self.metrics == other.metrics and self.table.equals(other.table)


def run(out: Path, *args: str, command: str = "run") -> Run:
    res = CliRunner().invoke(app, [command, *args, f"hydra.run.dir={out}"])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert res.exit_code in (0, 1), res.output  # converged, or another episode outcome
    metrics = strict_json(out / "metrics.json")
    assert set(metrics) == set(METRIC_KEYS) and metrics["status"] in STATUSES, metrics
    assert res.exit_code == (0 if metrics["status"] == "converged" else 1)
    table = pd.read_parquet(out / "timeseries.parquet")
    assert len(table) == metrics["steps"] > 0
    strict_json(out / "timing.json")
    return Run(out, metrics, table)


@pytest.fixture(scope="module")
def default(tmp_path_factory) -> Run:
    """The default run every option is compared with; it reaches the obstacle."""
    r = run(tmp_path_factory.mktemp("default") / "run", *REACH)
    assert r.metrics["min_distance_m"] < RHO1 and r.table["nu2"].max() > 0.5
    return r


def _config_without(run_: Run, *keys: str) -> dict:
    return {k: v for k, v in run_.config.items() if k not in keys}


def assert_took_effect(r: Run, default: Run) -> None:
    """A changed config changes the run; an unchanged one (the default option) leaves it bit-identical."""
    if _config_without(r, "experiment_name") == _config_without(default, "experiment_name"):
        assert r.same_as(default), "the default option changed the run"
    else:
        assert not r.same_as(default), "the option changed the config but not the run"


def _specific(group: str, option: str, r: Run, default: Run) -> None:
    """What each option is for, where one number shows it."""
    m, d = r.metrics, default.metrics
    if group == "features":
        names = {"points": "s_x_1", "s": "s_mu02", "s_prime": "s_a", "tc": "s_P_x", "tc_points": "s_x_1",
                 "tc_region": "s_P_x", "tc_plus": "s_beta"}
        assert any(c.startswith(names[option]) for c in r.table.columns), list(r.table.columns)
    elif (group, option) == ("controller", "ibvs"):
        assert m["min_distance_m"] < d["min_distance_m"]  # eq. 27 only: no repulsion
    elif (group, option) == ("controller", "qp"):
        assert r.table["active_barriers"].max() > 0 and d["qp_infeasible_steps"] in (None, 0)
    elif (group, option) == ("controller", "evade"):
        assert m["final_error"] > d["final_error"]  # no visual task
    elif group == "fuzzy" and option != "on":
        assert not np.array_equal(r.table["s_des_a"], default.table["s_des_a"])  # another desired area
    elif group == "scenario":
        assert (m["min_distance_m"] is None) == (option == "free")
    elif group == "record":
        assert (r.out / "recording.rrd").is_file() == (option == "save")


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_group_option_takes_effect(tmp_path, default, group, option):
    extra = [f"{group}={option}"]
    if (group, option) == ("record", "connect"):
        # A Rerun gRPC server in this process stands in for a running viewer.
        server = rr.RecordingStream("vsrun-test-server")
        extra.append(f"record.url={rr.serve_grpc(grpc_port=_free_port(), recording=server)}")
    r = run(tmp_path / "run", *REACH, *extra)
    if group != "record":  # the recording modes change the outputs, not the episode
        assert_took_effect(r, default)
    else:
        assert r.metrics == default.metrics
    _specific(group, option, r, default)


@pytest.mark.parametrize("name", list(KEYS))
def test_documented_key_takes_effect(tmp_path, default, name):
    r = run(tmp_path / "run", *REACH, *KEYS[name])
    assert not r.same_as(default), KEYS[name]
    if name == "convergence-tol":
        assert r.metrics["convergence_time_s"] is not None and default.metrics["convergence_time_s"] is None


@pytest.mark.parametrize("preset", ["case1", "case2"])
def test_free_camera_takes_effect(tmp_path, preset):
    base = run(tmp_path / "arm", f"experiment={preset}", "scenario.duration_s=6", *QUIET)
    free = run(tmp_path / "free", f"experiment={preset}", "scenario.duration_s=6", "robot=camera", *QUIET)
    assert not free.same_as(base)
    assert free.table["camera_x_m"].iloc[-1] != base.table["camera_x_m"].iloc[-1]


def test_seed_changes_the_pixel_noise(tmp_path):
    a = run(tmp_path / "a", *REACH, "camera.pixel_noise_std=0.5", "seed=3")
    b = run(tmp_path / "b", *REACH, "camera.pixel_noise_std=0.5", "seed=4")
    again = run(tmp_path / "c", *REACH, "camera.pixel_noise_std=0.5", "seed=3")
    assert not a.same_as(b) and a.same_as(again)


@pytest.mark.parametrize("command", ["case1", "case2"])
def test_case_commands_run(tmp_path, command):
    r = run(tmp_path / "run", "scenario.duration_s=0.2", *QUIET, command=command)
    assert r.metrics["min_distance_m"] is not None  # the case studies have an obstacle
    assert r.config["scenario"]["name"] == command


def test_full_output_run(tmp_path):
    """Every writer on, with rendered frames: recording, figures, tables."""
    r = run(tmp_path / "run", "experiment=case1", "scenario.duration_s=0.2", "camera.source=image",
            "camera.width=160", "camera.height=120", "record=save", "record.figures=true")
    verify_recording(r.out / "recording.rrd")
    figures = {p.name for p in (r.out / "figures").glob("*.png")}
    assert {"distance_nu.png", "centroid_variance.png", "paths.png", "features.png"} <= figures


def test_free_camera_losing_features_has_no_convergence_time(tmp_path):
    """Full-length case 2 with the free camera (the issue's example): whatever the outcome, a run that did
    not converge reports no convergence or resume time, and its metrics are strict JSON."""
    m = run(tmp_path / "run", "robot=camera", "scenario.duration_s=15", *QUIET, command="case2").metrics
    if m["status"] != "converged":
        assert m["convergence_time_s"] is None and m["resume_time_s"] is None, m


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
