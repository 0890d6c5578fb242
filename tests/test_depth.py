"""The depth camera in the loop (vsrun.episode.depth): self-filtering against the ground-truth segmentation,
distances never larger than the truth at a frame, the velocity from the sensed data, and sensing=depth end to
end through the CLI."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from vsrun.app.config import compose_config, episode_spec
from vsrun.episode.loop import Episode
from vsrun.sim.obstacles import ObstacleSpec


def _episode(waypoints, radius=0.06, *overrides):
    spec = episode_spec(compose_config("case1", ["sensing=depth", *overrides]))
    obstacle = ObstacleSpec(radius=radius, waypoints=np.array(waypoints, dtype=float))
    return Episode(spec.with_(scene=replace(spec.scene, obstacles=[obstacle])))


@pytest.fixture(scope="module")
def near_sphere():
    """A sphere held about 10 cm from the forearm, in view of the depth camera."""
    episode = _episode([[0.0, 0.25, -0.15, 0.85]])
    yield episode
    episode.close()


def test_self_filtering_keeps_only_the_obstacle(near_sphere):
    episode = near_sphere
    run = episode.start()
    sensor, ends = run.obstacle_sensor, run.state.ends
    episode.robot.update(episode.q_init, run.state.J, ends)
    obstacle = episode.world.model.geom("obstacle0").id
    robot = [episode.world.model.geom(f"link{i}").id for i in range(1, 8)]
    robot_read = kept = 0
    for _ in range(10):  # ten frames of fresh noise and dropouts
        pixels, depth = sensor.read(ends)
        truth = sensor.camera.geoms(pixels)  # ground-truth segmentation: the test's, never the pipeline's
        robot_read += np.isin(truth, robot).sum()
        left, _, _ = sensor.obstacle_points(pixels, depth, ends)
        seen = dict(zip(pixels.tolist(), truth.tolist(), strict=True))
        assert all(seen[p] == obstacle for p in left.tolist())  # no robot, table or floor pixel is left
        kept += left.size
    assert robot_read > 1000 and kept > 300


def test_a_frames_distance_is_never_larger_than_the_truth(near_sphere):
    episode = near_sphere
    run = episode.start()
    for k in range(30):  # 0.3 s: ten frames, the robot moving away
        if not episode.step(run, k):
            break
    frames = run.obstacle_sensor.frames
    sensed, true = np.array([f.sensed for f in frames]), np.array([f.true for f in frames])
    near = true < episode.spec.sensing.roi_m
    assert len(frames) >= 9 and near.sum() > 20
    error = sensed[near] - true[near]
    assert error.max() <= 0.0  # conservative: the noise sits within k sigma, the footprint covers the pixel
    assert np.median(error) > -0.08  # ... and not by more than the noise shift and the occluded space


def test_the_obstacle_velocity_comes_from_the_sensed_points():
    # across the arm's front at 0.5 m/s, inside the region of interest all along
    episode = _episode([[0.0, 0.3, -0.45, 0.85], [2.0, 0.3, 0.55, 0.85]], 0.08, "controller=ibvs")
    run = episode.start()
    for k in range(120):
        episode.step(run, k)
    estimate = run.obstacle_sensor.estimate(run.state.t)
    assert run.obstacle_sensor.tracking
    np.testing.assert_allclose(estimate.velocity[0], [0.0, 0.5, 0.0], atol=0.12)
    episode.close()


def test_depth_sensing_through_the_cli_reaches_the_obstacle_and_changes_the_run(tmp_path):
    import subprocess

    import pandas as pd
    from cli_helpers import run_vsrun

    from vsrun.outputs.view import rerun_executable

    runs = {}
    for sensing in ("oracle", "depth"):
        out = tmp_path / sensing
        proc = run_vsrun("case1", f"sensing={sensing}", "sensing.latency_s=0.06", "scenario.duration_s=5.5",
                         "record.figures=false", f"record={'save' if sensing == 'depth' else 'off'}",
                         f"hydra.run.dir={out}", cwd=tmp_path)
        assert proc.returncode == 0 or "status timeout" in proc.stderr, proc.stderr
        runs[sensing] = pd.read_parquet(out / "timeseries.parquet")
    depth, oracle = runs["depth"], runs["oracle"]
    metrics = json.loads((tmp_path / "depth" / "metrics.json").read_text())
    assert metrics["depth_frames"] >= 160 and metrics["depth_error_max_m"] <= 0.0  # 30 Hz over 5.5 s
    near = depth["distance_m"] < 0.3
    assert near.any() and np.isfinite(depth["sensed_distance_m"][near]).all()
    assert (depth["sensed_distance_m"][near] != depth["distance_m"][near]).all()
    assert not np.isfinite(depth["sensed_distance_m"].iloc[0])  # the sphere starts beyond the region of interest
    q = [c for c in depth.columns if c.startswith("q_")]
    assert np.abs(depth[q].to_numpy() - oracle[q].to_numpy()).max() > 1e-3  # the controller saw another obstacle
    import yaml

    assert yaml.safe_load((tmp_path / "depth" / "config.yaml").read_text())["sensing"]["latency_s"] == 0.06
    printed = subprocess.run([rerun_executable(), "rrd", "print", str(tmp_path / "depth" / "recording.rrd")],
                             capture_output=True, text=True, check=True).stdout
    assert "sensing/depth" in printed and "world/sensed/depth_points" in printed
