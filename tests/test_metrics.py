import numpy as np
import pytest

from vsrun.episode.metrics import METRIC_KEYS, MetricSettings, convergence_time, episode_metrics
from vsrun.episode.timeseries import Timeseries


def test_convergence_time_is_last_entry_into_tolerance():
    t = np.arange(6) * 0.1
    err = np.array([1.0, 1e-4, 1.0, 1e-4, 1e-5, 1e-6])
    assert convergence_time(t, err, 1e-3) == pytest.approx(0.3)
    assert convergence_time(t, np.ones(6), 1e-3) is None
    assert convergence_time(t, np.zeros(6), 1e-3) == 0.0


def episode(n=100):
    ts = Timeseries.allocate(n, 7, 6, 4, 1, 9)
    ts.t[:] = np.arange(n) * 0.01
    ts.feature_error[:] = np.exp(-3.0 * ts.t)
    ts.nu2[40:60] = 0.9
    ts.distance[:] = 0.2
    ts.distance[50] = 0.04
    ts.control_link[:] = 4
    ts.fov_margin_px[:] = 30.0
    ts.qd[:, 0] = 0.5
    ts.n = n
    return ts


def test_keys_and_values():
    ts = episode()
    lim = np.full(7, 2.0)
    m = episode_metrics(ts, q_min=-lim, q_max=lim, qd_max=np.ones(7), q_posture=np.zeros(7),
                        camera_depth=np.linspace(0.3, 0.25, 100), settings=MetricSettings(convergence_tol=0.1))
    assert set(METRIC_KEYS) == set(m)
    assert m["status"] == "converged" and m["converged"]
    assert m["relaxed_time_s"] == pytest.approx(0.2)
    assert m["interaction_start_s"] == pytest.approx(0.4) and m["interaction_end_s"] == pytest.approx(0.59)
    assert m["safety_violated"] and m["min_distance_m"] == pytest.approx(0.04) and m["min_distance_link"] == 4
    assert m["peak_speed_ratio"] == pytest.approx(0.5)
    assert m["min_joint_limit_margin_rad"] == pytest.approx(2.0)
    assert not m["features_left_fov"]
    t_conv = m["convergence_time_s"]
    assert t_conv == pytest.approx(np.ceil(np.log(10) / 3 / 0.01) * 0.01)
    assert m["resume_time_s"] == pytest.approx(max(0.0, t_conv - 0.59))


def test_early_status_wins():
    ts = episode()
    lim = np.full(7, 2.0)
    m = episode_metrics(ts, q_min=-lim, q_max=lim, qd_max=np.ones(7), q_posture=np.zeros(7),
                        camera_depth=np.zeros(100), settings=MetricSettings(), early_status="collision",
                        early_reason="distance < 0")
    assert m["status"] == "collision" and not m["converged"]


def test_non_finite_error_is_not_converged():
    """Features lost at the end (NaN error): no convergence time and no resume time."""
    t = np.arange(6) * 0.1
    assert convergence_time(t, np.array([1.0, 1e-4, 1e-5, 1e-6, 1e-6, np.nan]), 1e-3) is None
    assert convergence_time(t, np.array([1.0, 1e-4, np.nan, 1e-6, 1e-6, 1e-6]), 1e-3) == pytest.approx(0.3)
    ts = episode()
    ts.feature_error[-5:] = np.nan
    lim = np.full(7, 2.0)
    m = episode_metrics(ts, q_min=-lim, q_max=lim, qd_max=np.ones(7), q_posture=np.zeros(7),
                        camera_depth=np.zeros(100), settings=MetricSettings(convergence_tol=0.1),
                        early_status="lost_features", early_reason="corners left the image")
    assert m["convergence_time_s"] is None and m["resume_time_s"] is None and m["final_error"] is None
    assert m["status"] == "lost_features" and not m["converged"]


def test_metrics_without_a_value_are_null_in_strict_json():
    """Unbounded joints (the free camera) and no obstacle: null, never inf or NaN."""
    import json

    ts = episode()
    ts.distance[:] = np.inf
    inf = np.full(7, np.inf)
    m = episode_metrics(ts, q_min=-inf, q_max=inf, qd_max=inf, q_posture=np.zeros(7),
                        camera_depth=np.zeros(100), settings=MetricSettings(convergence_tol=0.1))
    assert m["min_joint_limit_margin_rad"] is None and m["min_distance_m"] is None
    assert m["peak_speed_ratio"] == 0.0
    json.dumps(m, allow_nan=False)


def test_median_convergence_time_ignores_single_noisy_samples():
    """Under noise the windowed median decides: isolated samples above the bound neither end convergence nor
    fake it, a sustained excursion does."""
    from vsrun.episode.metrics import median_convergence_time

    t = np.arange(200) * 0.01
    err = np.full(200, 0.5)
    err[60:] = 0.001
    err[100:200:7] = err[199] = 1.0  # spikes: 1 in 7 samples, and the last
    assert median_convergence_time(t, err, 0.01, 10) == pytest.approx(t[65])  # 6 of the 10 within
    assert convergence_time(t, err, 0.01) is None  # the fixed rule never holds to the end
    err[150:160] = 1.0  # ten samples in a row: the median of a window of 10 is out
    assert median_convergence_time(t, err, 0.01, 10) == pytest.approx(t[166])  # 157..166: 4 out (with a spike)
    assert median_convergence_time(t, np.full(200, np.nan), 0.01, 10) is None
    assert median_convergence_time(t[:5], err[:5], 0.01, 10) is None


def _noisy_metrics(noise_tolerance):
    ts = episode()
    ts.feature_error[:] = 0.004 + 0.003 * np.cos(np.arange(100) * 2.1)  # noise around 4e-3, never below 1e-3
    lim = np.full(7, 2.0)
    return episode_metrics(ts, q_min=-lim, q_max=lim, qd_max=np.ones(7), q_posture=np.zeros(7),
                           camera_depth=np.zeros(100), settings=MetricSettings(noise_window_s=0.2),
                           noise_tolerance=noise_tolerance)


def test_noise_rule_decides_beside_the_fixed_one():
    m = _noisy_metrics(0.0067)
    assert m["status"] == "converged" and m["converged"] and m["convergence_rule"] == "noise"
    assert m["convergence_time_s"] == pytest.approx(0.19) and "(noise)" in m["reason"]
    assert m["converged_fixed_tol"] is False and m["convergence_time_fixed_tol_s"] is None
    assert m["noise_tolerance"] == 0.0067
    m = _noisy_metrics(0.002)
    assert m["status"] == "timeout" and "(noise)" in m["reason"] and m["convergence_time_s"] is None
    m = _noisy_metrics(None)
    assert m["convergence_rule"] == "fixed" and m["status"] == "timeout" and m["noise_tolerance"] is None


def test_pose_metrics():
    from vsrun.vision.symmetry import symmetry_rotations

    ts = episode()
    des = np.diag([1.0, -1.0, -1.0, 1.0])
    des[:3, 3] = [0.55, 0.0, 0.54]
    ts.camera_pose[:] = des
    ts.camera_pose[:, 0, 3] += 0.004  # 4 mm off
    corners = np.array([[0.47, -0.05, 0.3], [0.63, -0.05, 0.3], [0.63, 0.05, 0.3], [0.47, 0.05, 0.3]])
    lim = np.full(7, 2.0)
    kw = dict(q_min=-lim, q_max=lim, qd_max=np.ones(7), q_posture=np.zeros(7), camera_depth=np.zeros(100))
    m = episode_metrics(ts, settings=MetricSettings(), goals=symmetry_rotations(corners, 2) @ des, **kw)
    assert m["pose_error_m"] == pytest.approx(0.004) and m["pose_error_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["pose_reached"] and m["target_symmetry_order"] == 2
    m = episode_metrics(ts, settings=MetricSettings(pose_tol_m=0.003), goals=symmetry_rotations(corners, 2) @ des, **kw)
    assert not m["pose_reached"]
    m = episode_metrics(ts, settings=MetricSettings(), **kw)
    assert m["pose_error_m"] is None and m["pose_reached"] is False and m["target_symmetry_order"] is None
