"""The camera in the loop (camera.source=image): frames at the camera's rate, features held or predicted
between frames, occlusion by the obstacle detected and bridged, through the episode as users run it."""

from __future__ import annotations

import os

import numpy as np
import pytest

from vsrun.app.config import compose_spec
from vsrun.episode.loop import Episode, run_episode
from vsrun.errors import ConfigError

pytestmark = pytest.mark.skipif(os.environ.get("MUJOCO_GL", "").lower() not in ("egl", "osmesa"),
                                reason="rendering needs MUJOCO_GL=egl (the Makefile sets it)")

IMAGE = ["camera.source=image", "camera.width=160", "camera.height=120", "record=off"]
Q_DES = "[0.55,0.0,0.5422,0.0,3.141592654,0.0]"  # the free camera over the target (conf/robot/camera.yaml)
# a sphere crossing the camera-target line of sight 12 cm under the lens, at 0.4 m/s, from t = 0.2 s to 1.4 s
CROSSING = "scenario.obstacles=[{radius:0.03,waypoints:[[0.2,0.55,-0.24,0.42],[1.4,0.55,0.24,0.42]]}]"


def _crossing(*extra: str):
    """The free camera at rest at its goal (controller ibvs: no avoidance), the sphere crossing its view."""
    spec = compose_spec(None, ["robot=camera", f"robot.q_init={Q_DES}", "controller=ibvs", "scenario.duration_s=2.0",
                               CROSSING, *IMAGE, "camera.rate_hz=30", *extra])
    return run_episode(spec).metrics


def test_frames_are_rendered_at_the_camera_rate_only():
    spec = compose_spec("case1", [*IMAGE, "scenario.duration_s=1.0", "camera.rate_hz=30", "camera.latency_frames=1"])
    episode = Episode(spec)
    m = episode.run().metrics
    renders = int(episode.sensor.schedule.renders.sum())
    episode.close()
    assert m["camera_frames"] == renders == 30  # frames 0 .. 29 of the first second, of 100 control steps
    assert m["status"] == "timeout" and m["final_error"] < 0.5  # it servoed on them


def test_desired_features_are_the_region_of_the_desired_view():
    spec = compose_spec("case1", [*IMAGE])
    episode = Episode(spec)
    exact = episode.feature_set.evaluate(polygon=episode.camera.view(episode.robot.camera_pose(),
                                                                     episode.corners)[0],
                                         plane=[0, 0, 1 / 0.2422])
    episode.close()
    # the rendered desired view at 160 x 120 (the target 69 x 43 px): near the exact dense moments. features
    np.testing.assert_allclose(episode.desired.s[[0, 1, 5]], exact.s[[0, 1, 5]], atol=5e-3)
    assert episode.desired.s[2] == pytest.approx(exact.s[2], rel=0.08)  # half a pixel on each side: 5 %
    # the area row of dense moments: 4/Z against the 2/Z of eq. (30)'s discrete corners (docs/derivations.md)
    assert episode.desired.L[2, 2] * 0.2422 / episode.desired.s[2] == pytest.approx(4.0, rel=0.03)


def test_an_occluding_pass_is_detected_and_bridged_by_prediction():
    m = _crossing()
    assert m["occlusions"] >= 1 and 0.1 < m["occluded_s"] < 1.0, m
    assert m["occlusion_recovered"] is True and m["status"] == "converged", m
    # the features stayed those of the target: no jump from a half-hidden region
    assert m["max_feature_jump"] < 1e-3, m


def test_without_the_occlusion_rule_the_features_jump():
    m = _crossing("camera.occlusion_check=false")  # takes every frame in which the region is found
    assert m["max_feature_jump"] > 1e-2 and m["occluded_s"] < 0.1, m


def test_an_occlusion_longer_than_allowed_loses_the_target():
    m = _crossing("camera.occlusion_max_s=0.05")
    assert m["status"] == "lost_features" and "occluded" in m["reason"], m


@pytest.mark.parametrize("extra", [["camera.between_frames=predict"], ["camera.between_frames=hold"],
                                   ["camera.exposure_s=0.02"]], ids=["predict", "hold", "exposure-blur"])
def test_a_latency_converges_on_the_region(extra):
    spec = compose_spec("case1", [*IMAGE, "scenario=free", "scenario.duration_s=10", "camera.rate_hz=30",
                                  "camera.latency_frames=1", *extra])
    m = run_episode(spec).metrics
    assert m["status"] == "converged", m


def test_an_intrinsics_error_still_converges():
    spec = compose_spec("case1", [*IMAGE, "scenario=free", "scenario.duration_s=10", "camera.rate_hz=30",
                                  "camera.focal_scale=1.15", "camera.principal_offset_px=[4,-3]"])
    m = run_episode(spec).metrics
    assert m["status"] == "converged", m


@pytest.mark.parametrize(("override", "key"), [
    ("camera.features=edges", "camera.features"),
    ("camera.rate_hz=250", "camera.rate_hz"),
    ("camera.exposure_s=0.5", "camera.exposure_s"),
    ("camera.between_frames=guess", "camera.between_frames"),
    ("features=points", "camera.features=region"),
])
def test_bad_camera_settings_are_refused_by_name(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        Episode(compose_spec("case1", [*IMAGE, "camera.rate_hz=30", override]))


def test_an_intrinsics_error_needs_the_image_source():
    with pytest.raises(ConfigError, match="camera.focal_scale"):
        compose_spec("case1", ["camera.focal_scale=1.1"])


def _cli_metrics(tmp_path, *args: str) -> dict:
    import json

    from cli_helpers import run_vsrun

    out = tmp_path / "run"
    proc = run_vsrun(*args, "record=off", "record.figures=false", f"hydra.run.dir={out}", cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads((out / "metrics.json").read_text())


def test_cli_image30_servos_on_the_region_through_the_obstacle_pass(tmp_path):
    m = _cli_metrics(tmp_path, "case1", "camera=image30", "camera.width=160", "camera.height=120",
                     "scenario.duration_s=6")
    assert m["camera_frames"] == 180  # 30 Hz for 6 s, not 600
    assert m["relaxed_time_s"] > 0.1 and m["min_distance_m"] > 0.05, m  # it reached the obstacle, and kept away
    assert m["status"] == "timeout" and m["occluded_s"] == 0.0, m  # still relaxed at 6 s; the view stayed clear


def test_cli_occlusion_scenario_is_bridged_and_recovers(tmp_path):
    m = _cli_metrics(tmp_path, "case1", "camera=image30", "scenario=occlusion", "camera.width=160",
                     "camera.height=120")
    assert m["occlusions"] >= 1 and m["occluded_s"] > 0.1, m
    assert m["status"] == "converged" and m["occlusion_recovered"] is True, m


def test_recorded_frames_show_the_segmented_region():
    import io

    from PIL import Image

    spec = compose_spec("case1", [*IMAGE[:-1], "scenario.duration_s=1.0", "camera.rate_hz=30", "record.decimate=10"])
    result = run_episode(spec)
    times, jpegs = result.frames
    assert len(jpegs) == len(times) >= 9 and np.all(np.diff(times) >= 0.1 - 1e-9)  # at most one per 10 steps
    image = np.asarray(Image.open(io.BytesIO(jpegs[0]))).astype(int)
    tinted = (image[..., 0] > image[..., 2] + 30) & (image[..., 0] > 120)  # the region, tinted orange
    plain = (image[..., 2] > image[..., 0] + 60)  # target blue left untinted
    assert tinted.sum() > 500 and plain.sum() < 20, (tinted.sum(), plain.sum())


def test_region_edge_noise_converges_under_the_noise_rule():
    """camera.pixel_noise_std with the region: its edge is noisy, the fixed tolerance cannot be met, the
    windowed median under the bound from the noise's covariance says converged, and the pose is reached."""
    spec = compose_spec("case1", ["camera=image30", "record=off", "scenario=free", "scenario.duration_s=4",
                                  "camera.pixel_noise_std=0.5"])
    m = run_episode(spec).metrics
    assert m["convergence_rule"] == "noise" and m["status"] == "converged", m
    assert m["converged_fixed_tol"] is False and m["final_error"] > 1e-3 and m["pose_reached"], m
