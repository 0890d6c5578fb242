"""Same config and seed in two separate processes: bit-identical metrics.json and timeseries.parquet.

Wall-clock numbers live in timing.json, which is the one file allowed to differ.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_helpers import SHORT, run_vsrun

FILES = ("metrics.json", "timeseries.parquet")


def _run(cwd: Path, extra: tuple[str, ...], name: str, seed: int = 7) -> Path:
    out = cwd / name
    proc = run_vsrun("case1", *SHORT, f"seed={seed}", *extra, f"hydra.run.dir={out}", cwd=cwd)
    assert proc.returncode in (0, 1), proc.stderr  # 1: the short episode does not converge
    assert "Traceback" not in proc.stderr
    return out


@pytest.mark.parametrize("extra", [(), ("camera.pixel_noise_std=0.5",)], ids=["noise-free", "pixel-noise"])
def test_two_processes_bit_identical(tmp_path, extra):
    a, b = _run(tmp_path, extra, "a"), _run(tmp_path, extra, "b")
    for name in FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_seed_matters_with_pixel_noise(tmp_path):
    """The noisy runs above are identical because of the seed, not because the noise is ignored."""
    a = _run(tmp_path, ("camera.pixel_noise_std=0.5",), "a")
    b = _run(tmp_path, ("camera.pixel_noise_std=0.5",), "b", seed=8)
    assert (a / "timeseries.parquet").read_bytes() != (b / "timeseries.parquet").read_bytes()


# An obstacle that arrives at 0.2 s and passes over the elbow: within a 1.2 s episode ν1 and ν2 reach 1,
# so the repulsion and the fuzzy planner act (the case studies' obstacle only moves from 3 s).
EARLY_OBSTACLE = "scenario.obstacles=[{radius:0.06,waypoints:[[0.2,0.16,-0.6,0.822],[1.2,0.16,0.4,0.822]]}]"
GRID = ("fuzzy=on,off",)


def _sweep(cwd: Path, n_jobs: int) -> Path:
    proc = run_vsrun("case1", "-m", *GRID, "hydra/launcher=joblib", f"hydra.launcher.n_jobs={n_jobs}",
                     "scenario.duration_s=1.2", "record=off", "record.figures=false", EARLY_OBSTACLE,
                     f"hydra.sweep.dir={cwd / f'jobs{n_jobs}'}", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return cwd / f"jobs{n_jobs}"


def test_interaction_sweep_is_identical_across_worker_counts_and_grid_points_differ(tmp_path):
    import pandas as pd

    one, two = _sweep(tmp_path, 1), _sweep(tmp_path, 2)
    for job in ("0", "1"):
        for name in FILES:
            assert (one / job / name).read_bytes() == (two / job / name).read_bytes(), (job, name)
    on, off = (pd.read_parquet(one / job / "timeseries.parquet") for job in ("0", "1"))
    # The interaction is reached: full relaxation and repulsion, from a start without interaction.
    assert on["nu2"].iloc[0] < 0.05 and on["nu2"].max() > 0.99 and on["nu1"].max() > 0.5
    # The fuzzy planner changes the desired area (s_des_a), so the two grid points differ.
    assert off["s_des_a"].nunique() == 1 and on["s_des_a"].nunique() > 1
    assert not on["q_4"].equals(off["q_4"])
    assert (one / "0" / "metrics.json").read_bytes() != (one / "1" / "metrics.json").read_bytes()
