"""Whole episodes: convergence rates in free space, and the paper's case studies (section IV.B)."""

import numpy as np
import pytest

from vsrun.app.config import compose_config, episode_spec
from vsrun.episode.loop import run_episode


def episode(*overrides, preset=None):
    return run_episode(episode_spec(compose_config(preset, ["record=off", *overrides])))


def target_for(features):
    # s (p_x, p_y) is for non-symmetric objects: on the rectangle its last two rows vanish at the goal.
    return "target=quad" if features == "s" else "target=rectangle"


def decay_rate(ts, lo=1e-5, hi=1e-2):
    """Slope of log ||e|| while the error is between ``lo`` and ``hi`` (after the speed-limited start)."""
    sel = (ts.feature_error > lo) & (ts.feature_error < hi)
    t, e = ts.t[: ts.n][sel[: ts.n]], ts.feature_error[: ts.n][sel[: ts.n]]
    assert t.size > 20
    return -np.polyfit(t, np.log(e), 1)[0]


@pytest.mark.parametrize("features", ["s", "s_prime", "points"])
def test_free_scenario_converges_exponentially_at_gamma(features):
    # With the current interaction matrix (eq. 29, "current"), eq. (27) gives ds/dt = -gamma (s - s_des).
    r = episode(f"features={features}", target_for(features), "estimator=current", "gains.gamma1=2",
                "gains.gamma2=2")
    m = r.metrics
    assert m["status"] == "converged", m["reason"]
    assert m["final_error"] < 1e-6
    assert decay_rate(r.timeseries.trimmed()) == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize("features", ["s", "s_prime", "points"])
@pytest.mark.parametrize("estimator", ["mean", "desired"])
def test_free_scenario_converges_with_every_estimate(features, estimator):
    m = episode(f"features={features}", target_for(features), f"estimator={estimator}").metrics
    assert m["status"] == "converged", m["reason"]
    assert not m["features_left_fov"]


def test_free_camera_converges():
    m = episode("robot=camera").metrics
    assert m["status"] == "converged", m["reason"]


@pytest.mark.parametrize("preset", ["case1", "case2"])
def test_paper_law_keeps_safety_and_view_then_resumes(preset):
    r = episode(preset=preset)
    m = r.metrics
    assert m["status"] == "converged", m["reason"]
    assert not m["safety_violated"] and m["min_distance_m"] > 0.05
    assert not m["features_left_fov"]
    assert m["relaxed_time_s"] > 0.5 and m["resume_time_s"] is not None
    ts = r.timeseries.trimmed()
    assert ts.nu2.max() > 0.99 and ts.nu2[-1] < 1e-3  # relaxed fully, then the full task is back
    link = {"case1": {3, 4}, "case2": {6, 7, 8}}[preset]
    assert m["min_distance_link"] in link


@pytest.mark.parametrize("preset", ["case1", "case2"])
def test_plain_ibvs_violates_the_safety_distance(preset):
    # The baseline that ignores the obstacle: what the paper's method buys.
    m = episode("controller=ibvs", preset=preset).metrics
    assert m["safety_violated"]


def test_relaxation_frees_the_kept_task_only():
    # During interaction eq. (24) still regulates the centroid: it stays near the desired value.
    r = episode(preset="case1")
    ts = r.timeseries.trimmed()
    relaxed = ts.nu2 > 0.99
    assert relaxed.any()
    centroid_err = np.abs(ts.s[relaxed, :2] - ts.s_des[relaxed, :2]).max()
    assert centroid_err < 0.02


def fast_pass(speed):
    """Case 1's elbow pass at another obstacle speed (m/s), centred on the same instant."""
    T = 1.8 / speed
    t0 = 5.5 - T / 2
    return f"scenario.obstacles=[{{radius:0.06,waypoints:[[{t0},0.16,-0.9,0.822],[{t0 + T},0.16,0.9,0.822]]}}]"


def test_fast_pass_breaks_the_published_law_not_the_anticipating_one():
    # The limit the feasibility study reported: at 0.7 m/s eq. (24) as published crosses rho2 ...
    assert episode(fast_pass(0.7), preset="case1").metrics["safety_violated"]
    # ... while the `extended` controller (anticipation 0.4 s, pivot, posture) keeps it and still converges.
    m = episode(fast_pass(0.7), "controller=extended", preset="case1").metrics
    assert not m["safety_violated"] and m["status"] == "converged"


def test_desired_trajectory_is_tracked_with_feed_forward():
    # eq. (25) with ṡ_des: the features follow a moving reference closely, and the speed peak of the step
    # response disappears.
    step = episode("record=off").metrics
    r = episode("task.ramp_s=2.0")
    ts = r.timeseries.trimmed()
    assert r.metrics["status"] == "converged"
    assert r.metrics["peak_speed_ratio"] < 0.5 * step["peak_speed_ratio"]
    during = ts.t < 2.0
    tracking = np.linalg.norm(ts.s[during] - ts.s_des[during], axis=1)
    assert tracking.max() < 0.05 * np.linalg.norm(ts.s[0] - ts.s_des[-1])


TWO_PASSES = ("scenario.obstacles=[{radius:0.06,waypoints:[[3.0,0.16,-0.9,0.822],[8.0,0.16,0.9,0.822]]},"
              "{radius:0.05,waypoints:[[5.0,0.67,0.9,0.57],[10.0,0.67,-0.9,0.57]]}]")


def test_two_obstacles_published_law_drives_the_wrist_into_the_table():
    # Elbow pass, then an end-effector pass the other way: every obstacle repels, the closest relaxes.
    # Eq. (24) keeps both obstacles away but its free null-space motion puts link 6 on the table; the
    # episode reports that contact instead of servoing on with a blocked arm.
    m = episode(TWO_PASSES, preset="case1").metrics
    assert m["status"] == "collision" and "link6/table" in m["reason"]
    assert not m["safety_violated"]
    m = episode(TWO_PASSES, "controller=extended", preset="case1").metrics
    assert m["status"] == "converged" and not m["safety_violated"] and not m["features_left_fov"]


def _arm_run(sensing, controller="qp", extra=()):
    spec = episode_spec(compose_config("case1", ["scenario=arm_reach", f"controller={controller}",
                                                 f"sensing={sensing}", *extra]))
    return spec, run_episode(spec)


def _true_distances(spec, ts):
    """The robot–arm surface distance of every logged step, from the logged capsules and the arm's own motion
    (independent of the loop's distance code)."""
    from vsrun.campaign.passes import segment_distances

    robot = run_episode.__globals__["build_robot"](spec)
    arm = spec.scene.arms[0]
    out = []
    for k in range(ts.n):
        segs = arm.segments(ts.t[k])
        # sample each arm capsule's axis densely: the min over samples converges to the segment distance
        u = np.linspace(0.0, 1.0, 401)[:, None]
        best = np.inf
        for (a, b), r in zip(segs, arm.radii, strict=True):
            pts = a + u * (b - a)
            best = min(best, float((segment_distances(pts, ts.capsules[k]) - robot.capsule_radii - r).min()))
        out.append(best)
    return np.array(out)


def test_arm_reach_is_judged_on_the_true_geometry_under_every_sensing():
    """An arm reaching for the target: under oracle the controller's distance is the true one; under tracked
    sensing (30 Hz, 50 ms, 1 cm) it is not, and the logged distance, the metrics and the stop on contact read
    the true one, recomputed here from the arm's motion and the logged capsules."""
    spec, oracle = _arm_run("oracle")
    ts = oracle.timeseries
    np.testing.assert_array_equal(ts.sensed_distance[: ts.n], ts.distance[: ts.n])
    assert ts.distance[: ts.n].min() < 0.2  # the reach came close
    spec, tracked = _arm_run("tracked")
    ts = tracked.timeseries
    true = _true_distances(spec, ts)
    np.testing.assert_allclose(ts.distance[: ts.n], true, atol=2e-5)
    assert tracked.metrics["min_distance_m"] == pytest.approx(true.min(), abs=2e-5)
    gap = np.abs(ts.sensed_distance[: ts.n] - ts.distance[: ts.n])
    near = ts.distance[: ts.n] < ts.distance[: ts.n].min() + 0.15  # around the closest approach (the separation
    assert near.sum() > 10  # distance keeps qp farther under tracked sensing than the 0.3 m of the oracle run)
    assert 0.003 < np.median(gap[near]) < 0.05  # noisy, late, but a reading of the arm


def test_tracked_sensing_through_the_cli_logs_both_distances(tmp_path):
    import pandas as pd
    from cli_helpers import run_vsrun

    proc = run_vsrun("case1", "scenario=arm_reach", "sensing=tracked", "sensing.latency_s=0.1",
                     "sensing.model=ca", "scenario.duration_s=5", "record=off", "record.figures=false",
                     f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0 or "status timeout" in proc.stderr, proc.stderr  # 5 s: the task may not converge
    frame = pd.read_parquet(tmp_path / "timeseries.parquet")
    near = frame["distance_m"] < 0.3
    assert near.any() and (frame["sensed_distance_m"][near] != frame["distance_m"][near]).all()
    import yaml

    sensing = yaml.safe_load((tmp_path / "config.yaml").read_text())["sensing"]
    assert sensing["latency_s"] == 0.1 and sensing["model"] == "ca" and sensing["kind"] == "tracked"
    bad = run_vsrun("case1", "sensing=tracked", "sensing.dropout=1.5", "record=off", cwd=tmp_path)
    assert bad.returncode != 0 and "sensing.dropout: must be in [0, 1)" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_planner_offset_is_released_as_the_interaction_fades():
    """DesiredFeatures: while planning, the kept values are pulled to the nominal at (1 − ν2) γ1 on top of the
    planner's own rate: held at ν2 = 1, decaying as exp(−(1 − ν2) γ1 t) below it, so an obstacle resting at the
    edge of ν2's reach (ν2 ~ 10⁻³) does not hold the planner's offset for ever."""
    from types import SimpleNamespace

    from vsrun.episode.loop import DesiredFeatures
    from vsrun.planning.base import PlanResult
    from vsrun.planning.reference import FeatureReference

    class Holding:  # a planner that keeps whatever it is given
        name = "hold"

        def reset(self, s1_des):
            pass

        def update(self, ctx):
            return PlanResult(s1_des=np.array(ctx), s1_des_dot=np.zeros(len(ctx)))

    nominal = np.array([0.0, 0.0, 0.6])
    gamma1, dt, steps = 3.0, 0.01, 100
    for nu2 in (1.0, 0.5, 1e-3):
        desired = DesiredFeatures(FeatureReference(nominal, nominal, 0.0), FeatureReference(nominal, nominal, 0.0),
                                  gamma1, dt, partitioned=True)
        desired.s1_des[2] = 0.7  # where a planner left the variance
        state = SimpleNamespace(t=0.0, interaction=SimpleNamespace(nu2=nu2))
        for k in range(steps):
            state.t = k * dt
            desired.update(state, Holding(), lambda s1: s1.copy())
        want = 0.1 * (1.0 - (1.0 - nu2) * gamma1 * dt) ** steps
        assert np.isclose(desired.s1_des[2] - 0.6, want, rtol=1e-12)
        assert np.isclose(state.s1_des_dot[2], -(1.0 - nu2) * gamma1 * (desired.s1_des[2] - 0.6)
                          / (1.0 - (1.0 - nu2) * gamma1 * dt), rtol=1e-9)
