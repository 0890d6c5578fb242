"""The registered controllers as users run them: `qp`, `evade` and `extended` through the library and the CLI,
and the episode metrics they add (environment contact, first ρ2 violation, QP infeasibility)."""

import json

import numpy as np
import pandas as pd
import pytest
from cli_helpers import SHORT, run_vsrun

import vsrun
from vsrun.episode.loop import environment_of


@pytest.fixture(scope="module")
def case1():
    return {name: vsrun.run_episode(vsrun.compose_spec("case1", [f"controller={name}"]))
            for name in ("qp", "ibvs")}


def test_qp_converges_and_keeps_the_barrier_distance_in_case1(case1):
    r = case1["qp"]
    m = r.metrics
    assert m["status"] == "converged"
    spec = vsrun.compose_spec("case1", ["controller=qp"]).controller
    d_s = spec.nu1.rho2 + spec.barriers.margin_m
    assert m["min_distance_m"] >= d_s - 1e-3  # the damper keeps d_s (to its discretisation)
    assert m["first_violation_time_s"] is None and not m["safety_violated"]
    assert m["qp_infeasible_steps"] == 0 and m["qp_first_infeasible_s"] is None
    assert m["environment_contact"] is None
    ts = r.timeseries.trimmed()
    assert ts.active_barriers.max() >= 1  # the obstacle damper was active during the pass


def test_first_violation_time_is_the_first_step_below_rho2(case1):
    r = case1["ibvs"]  # blind to the obstacle: it goes through ρ2
    ts = r.timeseries.trimmed()
    below = np.flatnonzero(ts.distance < r.scene.rho2)
    assert below.size and r.metrics["safety_violated"]
    assert r.metrics["first_violation_time_s"] == pytest.approx(ts.t[below[0]])
    assert r.metrics["qp_infeasible_steps"] == 0  # no QP at all


def test_environment_of_contacts():
    assert environment_of([("link7", "table")]) == "table"
    assert environment_of([("floor", "link2"), ("link3", "link5")]) == "floor"
    assert environment_of([("link3", "link5")]) == "self"


@pytest.mark.parametrize("controller", ["qp", "evade", "extended"])
def test_cli_runs_the_controller_and_writes_the_qp_columns(tmp_path, controller):
    proc = run_vsrun("case1", f"controller={controller}", *SHORT, cwd=tmp_path)
    assert "Traceback" not in proc.stderr, proc.stderr
    out = proc.stdout.strip().splitlines()[-1].removeprefix("outputs: ")
    metrics = json.loads(open(f"{out}/metrics.json").read())
    for key in ("environment_contact", "first_violation_time_s", "qp_infeasible_steps", "qp_first_infeasible_s"):
        assert key in metrics
    frame = pd.read_parquet(f"{out}/timeseries.parquet")
    assert {"active_barriers", "max_slack_px", "qp_infeasible"} <= set(frame.columns)


def test_unknown_controller_is_a_one_line_error(tmp_path):
    proc = run_vsrun("case1", "controller.kind=nope", *SHORT, cwd=tmp_path)
    assert proc.returncode == 2
    assert "controller.kind" in proc.stderr and "evade" in proc.stderr and "Traceback" not in proc.stderr


def test_undefined_features_never_count_as_converged():
    from vsrun.episode.metrics import convergence_time

    t = np.arange(4.0)
    assert convergence_time(t, np.array([1.0, 1e-4, 1e-4, np.nan]), 1e-3) is None  # target lost at the end
    assert convergence_time(t, np.array([1.0, np.nan, 1e-4, 1e-4]), 1e-3) == 2.0


# Fast straight passes (tests/passes.py, seeds 16, 66, 71, 41 and 33 on case 1), stored so that the test
# does not pay the generator's dry run: (speed m/s, time of the closest approach s, radius m, waypoints).
FAST_PASSES = {
    16: (0.919, 7.23, 0.04232182786916863, [
        [5.989528829228058, 0.5449659685021372, -0.865246584970187, 1.3929843519912706],
        [8.475143345703378, 0.06488210776628131, 0.7117946690836996, -0.18839631532900314],
    ]),
    66: (0.907, 1.10, 0.05006973063492317, [
        [0.024605057681892584, -0.7320288165391914, 0.12824164756703507, 0.6250152739859508],
        [2.1764349449593663, 1.2147502151608107, 0.1326376671486075, 0.7477943486632442],
    ]),
    71: (0.974, 6.95, 0.05906313379027839, [
        [6.176906800360909, 0.1882489287268724, 0.2025674132007575, -0.06245090319311619],
        [7.724577994880269, 0.21502937535225822, 0.08167292955387413, 1.4403916660568759],
    ]),
    41: (0.821, 3.04, 0.06996926204212744, [
        [2.063987038452316, -0.03487611180141115, -0.15050391175492975, 1.2864623936957096],
        [4.017866352969664, 1.0134928942534966, 0.42344483279139555, 0.21776229270972347],
    ]),
}
# Two links squeezed (elbow and wrist side, 0.87 m/s): no command within the speed limits keeps every
# barrier, the QP is infeasible on some steps.
SQUEEZE = (0.865, 4.51, 0.07768921023384881, [
    [3.7316629451288668, 0.9017419648539374, -0.12121812635629739, 0.9322230184667508],
    [5.29250784420065, -0.38115686529964654, 0.2610146238179869, 0.7583355268551233],
])


def _on_pass(controller: str, p) -> vsrun.EpisodeResult:
    from dataclasses import replace

    from vsrun.sim.obstacles import ObstacleSpec

    speed, t_pass, radius, waypoints = p
    spec = vsrun.compose_spec("case1", [f"controller={controller}", "record=off"])
    spec = spec.with_(scene=replace(spec.scene, obstacles=[ObstacleSpec(radius=radius, waypoints=waypoints)]),
                      duration_s=round(t_pass + 1.0, 2))  # one second past the closest approach
    return vsrun.run_episode(spec)


@pytest.mark.parametrize("seed", list(FAST_PASSES))
def test_qp_keeps_its_barrier_on_fast_passes(seed):
    """At 0.8-1 m/s the oracle's velocity is one control period old: the separation distance's v̂ T term
    (T = Δt + the robot's reaction) covers that, so the distance never undershoots ρ2 + margin; without it
    (every sp_* term 0) it undershot by up to one period of the obstacle's travel. The QP stays feasible."""
    speed, *_ = FAST_PASSES[seed]
    r = _on_pass("qp", FAST_PASSES[seed])
    m, c = r.metrics, r.spec.controller
    assert speed >= 0.8
    assert m["qp_infeasible_steps"] == 0 and not r.timeseries.trimmed().qp_infeasible.any()
    p = c.barriers
    T = p.sp_periods / r.spec.control_rate_hz + p.sp_reaction_s
    assert T > 0.0
    d_0 = c.nu1.rho2 + p.margin_m
    assert d_0 - 1e-3 <= m["min_distance_m"] < d_0 + speed * T + 0.02, m["min_distance_m"]
    assert m["status"] != "collision" and not m["safety_violated"]


def test_qp_barrier_is_what_keeps_the_fast_pass_away():
    """The same fast pass without the barrier: ibvs comes well inside d_s (the test above is not vacuous)."""
    m = _on_pass("ibvs", FAST_PASSES[71]).metrics
    assert m["min_distance_m"] < 0.03


def test_qp_infeasible_step_relaxes_the_dampers_and_keeps_the_table():
    """Where no command keeps every barrier the step goes to the relaxed fallback: counted and timed in the
    metrics, flagged in the time series; it keeps the joint speed limits and the environment barriers and
    relaxes only the obstacle dampers, as little as the joints allow, so the obstacle never touches the arm
    and ρ2 holds."""
    from vsrun.episode.loop import build_robot

    speed, t_pass, *_ = SQUEEZE
    r = _on_pass("qp", SQUEEZE)
    m, ts = r.metrics, r.timeseries.trimmed()
    fallback = np.flatnonzero(ts.qp_infeasible)
    assert fallback.size > 0 and m["qp_infeasible_steps"] == fallback.size
    assert m["qp_first_infeasible_s"] == pytest.approx(ts.t[fallback[0]]) and abs(ts.t[fallback[0]] - t_pass) < 0.5
    qd_max = build_robot(r.spec).qd_max
    assert (np.abs(ts.qd[fallback]) <= qd_max * (1 + 1e-9)).all()  # the bounds hold on the fallback steps
    assert m["environment_contact"] in ("", None) and m["status"] != "collision"
    assert m["min_distance_m"] >= r.spec.controller.nu1.rho2 and not m["safety_violated"]
