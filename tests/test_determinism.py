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
