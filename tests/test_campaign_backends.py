"""The same campaign bytes on every backend: the issue's command on joblib and on Ray, two workers each,
through the CLI. The passes below bring the obstacle into the fuzzy planner's range (``paper`` runs it), so
a worker that fell back to the numpy references (read-only arrays from Ray's zero-copy deserialisation,
which no compiled kernel takes) shows in the last bits of final_error, final_posture_error_rad and
max_camera_approach_m."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_helpers import run_vsrun

CAMPAIGN = ("campaign", "--n", "8", "--seed", "7331", "--controllers", "paper", "--workers", "2")
FILES = ("results.parquet", "results.csv", "summary.csv", "passes.parquet")


def _campaign(cwd: Path, backend: str) -> Path:
    cwd.mkdir()
    proc = run_vsrun(*CAMPAIGN, "--backend", backend, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    (directory,) = (cwd / "outputs" / "campaigns").glob("*/*")
    return directory


def test_ray_and_joblib_write_the_same_bytes(tmp_path):
    pytest.importorskip("ray")
    import pandas as pd

    joblib, ray = _campaign(tmp_path / "joblib", "joblib"), _campaign(tmp_path / "ray", "ray")
    results = pd.read_parquet(joblib / "results.parquet")
    assert (results["relaxed_time_s"] > 0).any()  # the task was relaxed on some pass: the planner ran
    for name in FILES:
        assert (joblib / name).read_bytes() == (ray / name).read_bytes(), name
    for part in sorted((joblib / "parts").glob("pass_*.json")):
        assert part.read_bytes() == (ray / "parts" / part.name).read_bytes(), part.name
