"""vsrun bench: the report's shape and sanity (no timing thresholds: the machine is shared and noisy)."""

from __future__ import annotations

import json
import math
import os

import numpy as np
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


@pytest.fixture(scope="module")
def spied_report():
    """A case-1 bench run with spies on the episodes it builds, their profiled runs and the bare stepping."""
    import mujoco

    import vsrun.app.bench as bench

    episodes, profiles, bare_calls = [], [], []

    class SpyEpisode(bench.Episode):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            episodes.append(self)

        def run(self, *args, profile=False, **kwargs):
            result = super().run(*args, profile=profile, **kwargs)
            if profile:
                profiles.append(np.array(result.phase_seconds))
            return result

    real_step = mujoco.mj_step

    def spy_step(model, data, *args, **kwargs):
        bare_calls.append((model, data, kwargs.get("nstep", args[0] if args else 1)))
        return real_step(model, data, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(bench, "Episode", SpyEpisode)
        mp.setattr(bench.mujoco, "mj_step", spy_step)
        case = bench.bench_case(bench_config(), repeats=2)
    return case, episodes, profiles, bare_calls


def bench_config():
    from vsrun.app.config import compose_config

    return compose_config("case1", [*SHORT, "record=off", "record.figures=false"])


def test_bare_run_steps_the_same_model_as_many_physics_steps(spied_report):
    case, [ep], _, calls = spied_report
    bare_calls = [(model, nstep) for model, data, nstep in calls if data is not ep.world.data]
    assert len(bare_calls) == case["repeats"] == 2
    for model, nstep in bare_calls:
        assert model is ep.world.model  # the episode's own compiled scene, not a bare robot
        assert nstep == case["control_steps"] * case["physics_substeps"] == 300


def test_ratio_to_bare_physics_is_at_least_one(spied_report):
    """The episode does the same physics plus the control step: it cannot be faster than bare stepping."""
    case = spied_report[0]
    assert case["episode_over_bare_physics"] >= 1.0
    assert case["episode_over_bare_physics"] == pytest.approx(case["episode_cpu_s"] / case["bare_physics_cpu_s"])
    assert case["episode_over_bare_physics_wall"] == pytest.approx(case["episode_wall_s"] / case["bare_physics_s"])


def test_control_median_is_the_median_of_the_summed_phases(spied_report):
    from vsrun.app.bench import CONTROL_PHASES

    case, _, profiles, _ = spied_report
    assert len(profiles) == case["repeats"] + 1  # the warm-up run is profiled too
    phases = np.concatenate(profiles) * 1e6
    control = phases[:, [PHASES.index(p) for p in CONTROL_PHASES]].sum(axis=1)
    assert case["control_step_median_us"] == pytest.approx(float(np.median(control)))
    kinematics = phases[:, PHASES.index("kinematics")]
    assert case["phase_median_us"]["kinematics"] == pytest.approx(float(np.median(kinematics)))


def test_tail_latency_and_the_visp_comparable_part_are_reported(report):
    from vsrun import jit

    for case in report["cases"].values():
        assert case["control_step_p99_us"] >= case["control_step_p90_us"] >= 0.0
        assert 0.0 < case["features_controller_median_us"]
    assert report["settings"]["jit"] is jit.ENABLED
    assert "p99" in format_report(report) and "kernels" in format_report(report)


def test_jit_load_is_measured_in_a_fresh_process():
    from vsrun import jit
    from vsrun.app.bench import bench_jit_load

    load = bench_jit_load()
    assert load["enabled"] is jit.ENABLED
    if jit.ENABLED:
        assert load["kernels"] >= 5 and _positive(load["load_s"]) and load["process_s"] >= load["load_s"]


def test_job_costs_are_per_worker_and_leave_out_each_workers_first_job():
    from vsrun.app.bench import job_costs

    # worker 1 finishes jobs at 1.0, 1.3, 1.6 (episodes 0.2 s); worker 2 at 1.1, 1.5 (episode 0.3 s)
    jobs = [(1, 1.0, 0.2), (2, 1.1, 0.3), (1, 1.3, 0.2), (2, 1.5, 0.3), (1, 1.6, 0.2)]
    costs = job_costs(jobs)
    assert costs["jobs_timed"] == 3
    assert costs["job_over_own_episode_median"] == pytest.approx(1.5)  # 0.3/0.2, 0.4/0.3, 0.3/0.2
    assert costs["job_over_own_episode_sum"] == pytest.approx(1.0 / 0.7)
    assert costs["job_overhead_median_ms"] == pytest.approx(100.0)
    assert job_costs([(1, 1.0, 0.2)]) == {}


def test_bench_sweep_through_the_cli(tmp_path):
    """``vsrun bench --sweep --sweep-jobs --sweep-workers`` end to end: the joblib sweep ran every job and
    its per-job costs are reported, in the JSON and in the text."""
    from cli_helpers import run_vsrun

    proc = run_vsrun("bench", "--json", "--sweep", "--sweep-jobs", "4", "--sweep-workers", "1", *SHORT, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    sweep = report["sweep"]
    assert sweep["launcher"] == "joblib" and "hydra/launcher=joblib" in sweep["command"]
    assert sweep["returncode"] == 0 and sweep["episodes_written"] == 4 and sweep["workers"] == 1
    assert sweep["jobs_timed"] == 3 and _positive(sweep["job_over_own_episode_median"])
    assert sweep["job_over_own_episode_sum"] >= 1.0
    assert report["memory"]["episodes"] > 0 and report["jit_load"]["kernels"] >= 0
    assert "over its own episode" in format_report(report)


@pytest.mark.parametrize(("option", "value"), [("--sweep-workers", "0"), ("--sweep-jobs", "2")])
def test_a_bad_sweep_option_is_refused_by_name(tmp_path, option, value):
    from cli_helpers import run_vsrun

    proc = run_vsrun("bench", "--sweep", option, value, cwd=tmp_path)
    assert proc.returncode == 2 and option in proc.stderr and "Traceback" not in proc.stderr
    assert not any(tmp_path.iterdir())  # nothing was measured or written
