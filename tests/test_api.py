"""The flat public API of ``vsrun`` (``vsrun/__init__.py``): every name resolves, and an episode runs
without Hydra from a spec, returning its metrics and its time series as a DataFrame."""

import subprocess
import sys

import pandas as pd

import vsrun
from vsrun.outputs.tables import write_timeseries


def test_every_public_name_resolves():
    for name in vsrun.__all__:
        assert getattr(vsrun, name) is not None, name


def test_importing_vsrun_stays_cheap():
    code = "import sys, vsrun; print(any(m in sys.modules for m in ('mujoco', 'pinocchio', 'hydra', 'numba')))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip() == "False"


def test_run_episode_returns_metrics_and_a_frame_like_the_parquet_file(tmp_path):
    spec = vsrun.compose_spec("case1", ["scenario.duration_s=0.3", "record=off"])
    assert isinstance(spec, vsrun.EpisodeSpec)
    result = vsrun.run_episode(spec.with_(seed=1))
    assert result.metrics["steps"] == 30 and result.metrics["status"] in ("timeout", "converged")
    frame = result.frame()
    assert isinstance(frame, pd.DataFrame) and len(frame) == 30
    write_timeseries(result.timeseries, result.scene, tmp_path / "t.parquet")
    assert list(pd.read_parquet(tmp_path / "t.parquet").columns) == list(frame.columns)
