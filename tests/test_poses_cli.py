"""End to end through the installed ``vsrun``: the pose metrics and the tc set from Chaumette's 180° turn,
the one-line note on a feature set that does not suit the target, and convergence under pixel noise."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_vsrun

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
from large_displacements import BASE, start_q  # noqa: E402

Q_DES = np.array([0.55, 0.0, 0.5422, 0.0, np.pi, 0.0])  # conf/robot/camera.yaml
Z_STAR = 0.2422


def _metrics(proc) -> dict:
    out = proc.stdout.strip().splitlines()[-1].removeprefix("outputs: ")
    return json.loads((Path(out) / "metrics.json").read_text())


@pytest.mark.parametrize(("features", "reached"), [("tc", True), ("s", False)])
def test_half_turn_about_the_optical_axis(tmp_path, features, reached):
    """From a 180° turn the tc set reaches the pose (≤ 5 mm, ≤ 1°); the paper's s, with no orientation feature,
    does not, and the metrics say how far off it ended."""
    q0 = start_q("turn 180", Z_STAR, Q_DES)
    q = "robot.q_init=[" + ",".join(f"{v:.12f}" for v in q0) + "]"
    proc = run_vsrun("run", *BASE, f"features={features}", q, "scenario.duration_s=8", cwd=tmp_path)
    m = _metrics(proc)
    assert m["target_symmetry_order"] == 1 and m["pose_reached"] is reached, m
    if reached:
        assert proc.returncode == 0 and m["converged"] and m["pose_error_m"] < 1e-4 and m["pose_error_deg"] < 1e-2
    else:
        assert m["pose_error_deg"] > 90.0
    assert not [line for line in proc.stderr.splitlines() if line.startswith("warning:")]


@pytest.mark.parametrize(("args", "features"), [(["target=quad"], "s_prime"), (["features=tc"], "tc")])
def test_feature_set_that_does_not_suit_the_target_says_so_in_one_line(tmp_path, args, features):
    proc = run_vsrun("case1", *args, "scenario.duration_s=0.3", "record=off", "record.figures=false", cwd=tmp_path)
    notes = [line for line in proc.stderr.splitlines() if line.startswith("warning:")]
    assert len(notes) == 1 and f"features={features}" in notes[0], proc.stderr
    assert (Path(proc.stdout.strip().splitlines()[-1].removeprefix("outputs: ")) / "metrics.json").is_file()


def test_case1_with_pixel_noise_reads_converged(tmp_path):
    """σ = 0.5 px: the fixed 1e-3 tolerance is below the noise (the error at rest is ~4.7e-3), the windowed
    median under the propagated bound says converged, and the noise-free verdict is reported beside it."""
    proc = run_vsrun("case1", "camera.pixel_noise_std=0.5", "record=off", "record.figures=false", cwd=tmp_path)
    m = _metrics(proc)
    assert proc.returncode == 0 and m["status"] == "converged" and m["convergence_rule"] == "noise", m
    assert m["converged_fixed_tol"] is False and m["final_error"] > 1e-3
    assert 1e-3 < m["noise_tolerance"] < 1e-2 and m["pose_reached"]
