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
