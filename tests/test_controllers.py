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
