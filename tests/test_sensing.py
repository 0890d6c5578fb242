"""Obstacle sensors: the oracle hands the truth through; the tracked sensor samples at its rate, delivers each
reading after its latency (never before), loses the share of frames it is told to, and its filter predicts
the reading to the control instant. SensingParams refuses bad values by key."""

from __future__ import annotations

import re

import numpy as np
import pytest

from vsrun.errors import ConfigError
from vsrun.sensing import OracleSensor, SensingParams, TrackedSensor, make_sensor

DT = 0.01


def _run(params, truth_of, duration=2.0, seed=0):
    sensor = make_sensor(params, 2, seed)
    sensor.reset(truth_of(0.0))
    log = []
    for k in range(round(duration / DT)):
        t = k * DT
        taken = sensor.due(t)
        if taken:
            sensor.measure(t, truth_of(t))
        e = sensor.estimate(t)
        log.append((t, taken, e.points.copy(), None if e.velocity is None else e.velocity.copy(), e.position_std,
                    e.age_s))
    return sensor, log


V = np.array([[0.8, -0.3, 0.2], [0.0, 0.5, 0.0]])


def truth(t):
    return np.array([[0.2, 0.1, 0.9], [0.5, -0.4, 0.6]]) + V * t


def test_oracle_is_the_truth_itself():
    sensor = make_sensor(SensingParams(), 2, 0)
    assert isinstance(sensor, OracleSensor)
    x = truth(0.3)
    sensor.reset(x)
    assert sensor.due(0.0) and sensor.due(0.123)
    sensor.measure(0.3, x)
    e = sensor.estimate(0.3)
    assert e.points is x and e.velocity is None and e.position_std == 0.0
    assert isinstance(make_sensor(SensingParams(kind="tracked"), 0, 0), OracleSensor)  # nothing to track


@pytest.mark.parametrize("rate, latency", [(30.0, 0.05), (15.0, 0.1), (50.0, 0.0)])
def test_readings_at_the_rate_arrive_after_the_latency(rate, latency):
    params = SensingParams(kind="tracked", rate_hz=rate, latency_s=latency, noise_std_m=0.0)
    sensor, log = _run(params, truth)
    assert isinstance(sensor, TrackedSensor)
    taken = np.array([t for t, took, *_ in log if took])
    # the first control step at or after each sample instant k / rate
    want = np.array([np.ceil(k / rate / DT - 1e-6) * DT for k in range(1, 200) if k / rate < 2.0 - 1e-9])
    np.testing.assert_allclose(taken, want[: len(taken)], atol=1e-9)
    assert len(taken) == len(want)
    ages = np.array([age for t, *_, age in log if t > 0.3])  # past the reading of t = 0 that starts it
    assert ages.min() >= latency - 1e-9  # never a reading before its latency has passed
    assert ages.max() <= latency + 1.0 / rate + DT + 1e-9


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_prediction_to_now_covers_the_latency(model):
    """Noise-free readings of a constant-velocity motion: after the filter settles the estimate is the truth
    at the control instant, not at the reading's (a 100 ms latency at 0.87 m/s would be 8.7 cm)."""
    params = SensingParams(kind="tracked", latency_s=0.1, noise_std_m=1e-4, model=model)
    _, log = _run(params, truth)
    for t, _, points, velocity, *_ in log[150:]:
        np.testing.assert_allclose(points, truth(t), atol=2e-3 if model == "cv" else 6e-3)
        np.testing.assert_allclose(velocity, V, atol=2e-2 if model == "cv" else 6e-2)


def test_noise_is_filtered_and_the_covariance_covers_it():
    """1 cm noise, 50 ms latency: the position predicted to now is within its reported standard deviation (a
    constant-velocity motion is inside the model's), and the velocity far better than the difference of two
    readings (√2 · 1 cm · 30 Hz = 0.42 m/s rms)."""
    params = SensingParams(kind="tracked", noise_std_m=0.01, latency_s=0.05)
    errors, stds, speed_errors = [], [], []
    for seed in range(20):
        _, log = _run(params, truth, seed=seed)
        for t, _, points, velocity, std, _ in log[100:]:
            errors.append(points - truth(t))
            speed_errors.append(velocity - V)
            stds.append(std)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms < 0.025
    assert 0.4 < rms / float(np.sqrt(np.mean(np.square(stds)))) < 1.0
    assert float(np.sqrt(np.mean(np.square(speed_errors)))) < 0.25


def test_dropouts_lose_that_share_of_frames_and_seed_the_noise():
    lost = SensingParams(kind="tracked", dropout=0.3)
    sensor = make_sensor(lost, 2, 4)
    sensor.reset(truth(0.0))
    kept = 0
    for k in range(1, 3001):
        t = k / 30.0
        sensor.measure(t, truth(t))
        kept += len(sensor.pending)
        sensor.pending.clear()
    assert abs(kept / 3000 - 0.7) < 0.03
    a = _run(SensingParams(kind="tracked"), truth, seed=3)[1]
    b = _run(SensingParams(kind="tracked"), truth, seed=3)[1]
    c = _run(SensingParams(kind="tracked"), truth, seed=4)[1]
    np.testing.assert_array_equal(a[-1][2], b[-1][2])
    assert not np.array_equal(a[-1][2], c[-1][2])


@pytest.mark.parametrize("change, message", [
    (dict(kind="sonar"), "sensing.kind: unknown sensing 'sonar'"),
    (dict(model="cj"), "sensing.model: unknown filter model 'cj'"),
    (dict(rate_hz=0.0), "sensing.rate_hz: must be a positive number"),
    (dict(latency_s=-0.01), "sensing.latency_s: must be a number >= 0"),
    (dict(noise_std_m=float("nan")), "sensing.noise_std_m: must be a number >= 0"),
    (dict(dropout=1.0), "sensing.dropout: must be in [0, 1)"),
    (dict(process_noise="x"), "sensing.process_noise: must be a positive number"),
])
def test_params_refuse_bad_values_by_key(change, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        SensingParams(**change)
