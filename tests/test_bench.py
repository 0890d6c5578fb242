"""vsrun bench: the report's shape and sanity (no timing thresholds: the machine is shared and noisy)."""

from __future__ import annotations

import json
import math
import os

import pytest

from vsrun.app.bench import CASES, format_report, run_bench
from vsrun.episode.loop import PHASES

SHORT = ["scenario.duration_s=0.3"]
HEADLESS_GL = os.environ.get("MUJOCO_GL", "").lower() in ("egl", "osmesa")


def _positive(x) -> bool:
    return isinstance(x, int | float) and math.isfinite(x) and x > 0


@pytest.fixture(scope="module")
def report():
    return run_bench(SHORT, repeats=1)


def test_headline_keys_are_case1_and_positive(report):
    keys = list(report)
    assert keys[:3] == ["control_step_median_us", "episode_over_bare_physics", "real_time_factor"]
    for key in keys[:3]:
        assert _positive(report[key]), key
        assert report[key] == report["cases"]["case1"][key]
    assert _positive(report["peak_rss_mb"])
    json.dumps(report, allow_nan=False)  # plain JSON: no numpy scalars, no NaN


def test_every_case_reports_every_phase(report):
    assert set(report["cases"]) == set(CASES)
    for case in report["cases"].values():
        assert set(case["phase_median_us"]) == set(PHASES)
        for value in case["phase_median_us"].values():
            assert math.isfinite(value) and value >= 0.0
        for key in ("episode_wall_s", "simulated_s", "real_time_factor", "control_steps_per_s", "bare_physics_s",
                    "control_step_median_us", "episode_over_bare_physics"):
            assert _positive(case[key]), key
        assert math.isclose(case["simulated_s"], 0.3, abs_tol=0.011)
        assert case["control_steps"] == 30
        assert "recording" not in case and "render" not in case  # record=off by default, model camera
    text = format_report(report)
    assert "case1" in text and "case2" in text and "peak RSS" in text


def test_record_save_reports_the_recording_overhead():
    report = run_bench([*SHORT, "record=save"], repeats=1)
    for case in report["cases"].values():
        rec = case["recording"]
        for key in ("recording_s", "parquet_s", "overhead_pct", "recording_mb", "parquet_mb"):
            assert _positive(rec[key]), key
    assert report["recording_overhead_pct"] == report["cases"]["case1"]["recording"]["overhead_pct"]
    assert "recording" in format_report(report)


@pytest.mark.skipif(not HEADLESS_GL, reason="rendering needs MUJOCO_GL=egl (or osmesa) at mujoco import")
def test_image_source_reports_the_render_cost():
    report = run_bench([*SHORT, "camera.source=image", "camera.width=160", "camera.height=120"], repeats=1)
    render = report["cases"]["case1"]["render"]
    assert (render["width"], render["height"]) == (160, 120)
    assert _positive(render["render_median_us"])
    assert report["render_median_us"] == render["render_median_us"]
