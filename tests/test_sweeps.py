"""Sweeps through the installed ``vsrun`` script: joblib and Ray launchers, failed grid points, the
summary table, the exit-code policy (docs/sweeps.md) and never overwriting earlier output."""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path

import pandas as pd
import pytest
from cli_helpers import SHORT, run_vsrun, stderr_lines


def _sweep_dirs(cwd: Path) -> list[Path]:
    return sorted((cwd / "outputs" / "multirun").glob("*/*"))


def _job_dirs(sweep: Path) -> list[Path]:
    return sorted(p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit())


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _summary(sweep: Path) -> pd.DataFrame:
    table = pd.read_csv(sweep / "summary.csv", dtype=str)
    parquet = pd.read_parquet(sweep / "summary.parquet")
    assert len(parquet) == len(table) and set(parquet.columns) == set(table.columns)
    return table


@pytest.fixture(scope="module")
def joblib_sweep(tmp_path_factory):
    """A 2x2 grid on the joblib launcher with 2 worker processes."""
    cwd = tmp_path_factory.mktemp("sweep")
    proc = run_vsrun("case1", "-m", "gains.gamma1=1,3", "fuzzy=on,off", "hydra/launcher=joblib",
                     "hydra.launcher.n_jobs=2", *SHORT, cwd=cwd)
    return cwd, proc


def test_joblib_grid_lands_in_one_sweep_dir(joblib_sweep):
    cwd, proc = joblib_sweep
    # Every job ran (none converges in 0.5 s, which is an outcome, not a failure): exit code 0.
    assert proc.returncode == 0, proc.stderr
    [sweep] = _sweep_dirs(cwd)  # ${now:} in hydra.sweep.dir is resolved once, also for joblib workers
    jobs = _job_dirs(sweep)
    assert [p.name for p in jobs] == ["0", "1", "2", "3"]
    assert all((j / "metrics.json").is_file() and (j / "timeseries.parquet").is_file() for j in jobs)
    table = _summary(sweep)
    assert len(table) == 4
    assert {"override.gains.gamma1", "override.fuzzy", "status", "final_error"} <= set(table.columns)
    grid = set(zip(table["override.gains.gamma1"], table["override.fuzzy"], strict=True))
    assert grid == {("1", "on"), ("1", "off"), ("3", "on"), ("3", "off")}
    assert not set(table["status"]) & {"error", "incomplete"}  # episode outcomes, whatever they are
    # The table is printed at the end, with the swept keys as columns.
    assert "gains.gamma1" in proc.stdout and f"summary: {sweep.relative_to(cwd)}/summary.csv" in proc.stdout


def test_sweep_draws_one_figure_after_its_jobs_unless_asked_per_job(tmp_path):
    """record.figures unset: no figures per job (they cost several episodes each), one sweep.png after
    the jobs, and the CLI says so; record.figures=true still draws them in every job."""
    short = ["scenario.duration_s=0.3", "record=off"]
    proc = run_vsrun("case1", "-m", "gains.gamma1=1,3", *short, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    [sweep] = _sweep_dirs(tmp_path)
    assert (sweep / "figures" / "sweep.png").stat().st_size > 0
    assert not any((j / "figures").exists() for j in _job_dirs(sweep))
    line = next(x for x in proc.stdout.splitlines() if x.startswith("figures:"))
    assert "sweep.png" in line and "record.figures=true" in line
    (tmp_path / "per-job").mkdir()
    proc = run_vsrun("case1", "-m", "gains.gamma1=1", *short, "record.figures=true", cwd=tmp_path / "per-job")
    assert proc.returncode == 0, proc.stderr
    [sweep] = _sweep_dirs(tmp_path / "per-job")
    [job] = _job_dirs(sweep)
    assert {"distance_nu.png", "paths.png"} <= {p.name for p in (job / "figures").glob("*.png")}
    assert not (sweep / "figures").exists() and "figures:" not in proc.stdout


def test_a_value_that_cannot_be_composed_stops_the_sweep_before_any_job(tmp_path):
    """The sweep composes the covering jobs (every value of every swept key once) before launching: a
    bad value in the last grid point still stops it with exit 2 and nothing written."""
    proc = run_vsrun("case1", "-m", "gains.gamma1=1,3", "camera.fovy_deg=60,abc", *SHORT, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "camera.fovy_deg" in proc.stderr
    assert not list(tmp_path.glob("outputs/multirun/*/*/0"))


def test_a_job_whose_episode_refuses_its_value_is_a_plain_failed_row(tmp_path):
    """A grid point only the episode's construction refuses (γΔt > 1), on the joblib launcher (the basic one:
    ``failing_sweep``): the good job runs, the bad one is a row with status error naming the key, stdout says
    so in one line, stderr has the sweep's one line and nothing of Hydra's or of the workers'."""
    proc = run_vsrun("case1", "-m", "controller=qp", "controller.barriers.gamma=50,500", "hydra/launcher=joblib",
                     "hydra.launcher.n_jobs=2", *SHORT, cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    [sweep] = _sweep_dirs(tmp_path)
    assert stderr_lines(proc) == [f"vsrun: 1 of 2 jobs failed (status error in {sweep.relative_to(tmp_path)}"
                                  "/summary.csv)"], proc.stderr
    table = _summary(sweep).set_index("override.controller.barriers.gamma")
    assert table.loc["50", "status"] == "timeout" and table.loc["500", "status"] == "error"
    assert table.loc["500", "reason"].startswith("ConfigError: controller.barriers.gamma: ")
    [failed] = [line for line in proc.stdout.splitlines() if line.startswith("failed: ")]
    assert failed.startswith("failed: 1: error: ") and "controller.barriers.gamma" in failed


@pytest.fixture(scope="module")
def failing_sweep(joblib_sweep):
    """In the same working directory as the joblib sweep: one impossible value (rho2 > rho1) and one
    camera too narrow to see the target (lost_features), on the basic launcher."""
    cwd, _ = joblib_sweep
    [first] = _sweep_dirs(cwd)
    before = _digest(first)
    proc = run_vsrun("case1", "-m", "controller.nu1.rho2=0.05,0.5", "camera.fovy_deg=20,60", *SHORT, cwd=cwd)
    [sweep] = [d for d in _sweep_dirs(cwd) if d != first]
    return cwd, proc, sweep, first, before


def test_failed_grid_point_is_recorded_and_the_others_finish(failing_sweep):
    cwd, proc, sweep, _, _ = failing_sweep
    assert proc.returncode == 1  # a job errored
    rel = sweep.relative_to(cwd)
    assert stderr_lines(proc) == [f"vsrun: 2 of 4 jobs failed (status error in {rel}/summary.csv)"], proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    table = _summary(sweep).set_index(["override.controller.nu1.rho2", "override.camera.fovy_deg"])
    assert table.loc[("0.05", "20"), "status"] == "lost_features"
    assert table.loc[("0.05", "60"), "status"] not in ("error", "incomplete")
    for fov in ("20", "60"):
        assert table.loc[("0.5", fov), "status"] == "error"
        assert "rho2" in table.loc[("0.5", fov), "reason"]
    assert proc.stdout.count("failed: ") == 2


def test_a_later_sweep_leaves_earlier_output_untouched(failing_sweep):
    _, _, _, first, before = failing_sweep
    assert _digest(first) == before


def test_summarize_command_on_a_sweep(failing_sweep):
    cwd, _, sweep, _, _ = failing_sweep
    written = (sweep / "summary.csv").read_text()
    proc = run_vsrun("summarize", str(sweep), cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert "lost_features" in proc.stdout and "error" in proc.stdout and "summary:" in proc.stdout
    assert (sweep / "summary.csv").read_text() == written  # the same table, rebuilt from the files


def test_non_empty_sweep_dir_is_refused(failing_sweep):
    cwd, _, sweep, _, _ = failing_sweep
    before = _digest(sweep)
    proc = run_vsrun("case1", "-m", "gains.gamma1=1,3", f"hydra.sweep.dir={sweep}", *SHORT, cwd=cwd)
    assert proc.returncode == 2
    lines = stderr_lines(proc)
    assert len(lines) == 1 and "not empty" in lines[0], proc.stderr
    assert _digest(sweep) == before


def test_ray_sweep(tmp_path, monkeypatch):
    # `make test` installs .[dev], which pulls hydra-ray-launcher: this test must run in CI, not skip.
    assert importlib.util.find_spec("ray") is not None, "Ray missing: pip install -e '.[dev]' (or '.[ray]')"
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    # Sweeping the preset changes experiment_name, which the sweep dir template uses, from job to job:
    # the jobs must still land in the one directory resolved by the parent (callbacks._pin_sweep_dir).
    proc = run_vsrun("run", "-m", "experiment=case1,case2", "hydra/launcher=ray",
                     "+hydra.launcher.ray.init.num_cpus=2", *SHORT, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    [sweep] = _sweep_dirs(tmp_path)
    assert [p.name for p in _job_dirs(sweep)] == ["0", "1"]
    table = _summary(sweep)
    assert sorted(table["override.experiment"]) == ["case1", "case2"]
    assert not set(table["status"]) & {"error", "incomplete"}
