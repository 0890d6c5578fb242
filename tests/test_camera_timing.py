from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vsrun.errors import ConfigError
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.camera_timing import CameraTiming, FrameSchedule, camera_displacement, predict
from vsrun.vision.estimator import target_plane
from vsrun.vision.features import get_feature_set

DT = 0.01  # 100 Hz control


def test_every_control_step_by_default():
    s = FrameSchedule(CameraTiming(), DT, 50)
    assert s.renders.all() and s.captures.all()
    np.testing.assert_array_equal(s.ready_steps, np.arange(50))


def test_30_hz_frames_at_the_first_step_after_each_due_instant_with_one_frame_of_latency():
    s = FrameSchedule(CameraTiming(rate_hz=30.0, latency_frames=1), DT, 150)  # 1.5 s
    assert len(s.capture_steps) == 45  # 0, 1/30, ..., 44/30 s
    due = np.arange(45) / 30.0
    t_cap = s.capture_steps * DT
    assert np.all(t_cap >= due - 1e-12) and np.all(t_cap - due < DT)
    t_ready = s.ready_steps * DT
    inside = s.ready_steps < 150  # the others are ready after the episode (marked 150)
    assert inside.sum() == 44 and s.ready_steps[-1] == 150
    assert np.all(t_ready[inside] >= t_cap[inside] + 1 / 30.0 - 1e-12)
    assert np.all(t_ready[inside] - t_cap[inside] - 1 / 30.0 < DT)
    assert s.renders.sum() == 45  # no exposure: one render per frame


def test_exposure_renders_the_steps_that_end_at_the_capture():
    s = FrameSchedule(CameraTiming(rate_hz=20.0, exposure_s=0.02), DT, 100)
    assert s.exposure_steps == 2
    for k in s.capture_steps[1:]:
        assert s.renders[k - 1] and s.renders[k] and not s.renders[k - 2]


@pytest.mark.parametrize("bad", [dict(rate_hz=-1.0), dict(latency_frames=-1), dict(latency_frames=0.5),
                                 dict(exposure_s=-0.1), dict(between_frames="guess")])
def test_bad_timing_is_refused_by_name(bad):
    with pytest.raises(ConfigError, match="camera." + next(iter(bad))):
        CameraTiming(**bad)


def test_a_camera_faster_than_the_control_loop_is_refused():
    with pytest.raises(ConfigError, match="camera.rate_hz"):
        FrameSchedule(CameraTiming(rate_hz=200.0), DT, 10)


def _pose(xi: np.ndarray) -> np.ndarray:
    return pin.exp6(pin.Motion(xi)).homogeneous


def test_displacement_is_the_twist_between_the_poses():
    T0 = _pose(np.array([0.1, -0.2, 0.5, 0.3, -0.1, 0.2]))
    xi = np.array([0.01, -0.02, 0.005, 0.03, 0.01, -0.04])
    np.testing.assert_allclose(camera_displacement(T0, T0 @ _pose(xi)), xi, atol=1e-12)


def test_prediction_is_first_order_in_the_real_motion():
    """s + L ξ against the features of the polygon actually seen after the camera moves by ξ: the error is
    second order (halving ξ quarters it), where holding s errs to first order."""
    fs = get_feature_set("s_prime")
    corners = np.array([[-0.08, -0.05, 0.0], [0.08, -0.05, 0.0], [0.08, 0.05, 0.0], [-0.08, 0.05, 0.0]])
    T0 = np.diag([1.0, -1.0, -1.0, 1.0])  # looking down at the target plane z = 0 from 0.25 m
    T0[:3, 3] = (0.01, -0.02, 0.25)
    cam = PinholeCamera.from_fovy(60.0, 640, 480)

    def features(T):
        xy, _ = cam.view(T, corners)
        return fs.evaluate(polygon=xy, plane=target_plane(T, corners))

    v0 = features(T0)
    xi = np.array([0.01, 0.005, -0.01, 0.02, -0.03, 0.05])
    errors, held = [], []
    for scale in (1.0, 0.5):
        truth = features(T0 @ _pose(scale * xi)).s
        errors.append(np.abs(predict(v0.s, v0.L, scale * xi, np.empty(6)) - truth).max())
        held.append(np.abs(v0.s - truth).max())
    assert errors[1] < errors[0] / 3.0  # second order
    assert errors[0] < held[0] / 10.0
