"""The campaign end to end: bit-identical with 1 or 2 workers (and on Ray), resume after an interruption
(also after kill -9 of a 2-worker run), the pass labels, error rows, the CLI with a tiny campaign,
summarize of a campaign dir, Wilson intervals.

The fixture's passes interact: aimed within 5 cm of the robot's surface, so the controllers differ and
evade (the default reference) labels some of them unavoidable."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_helpers import VSRUN, run_vsrun, stderr_lines, vsrun_env

from vsrun import compose_spec
from vsrun.app.campaign import resume_campaign, run_campaign
from vsrun.campaign.worker import PassTask, environment_contact, run_pass, warm_worker
from vsrun.errors import ConfigError
from vsrun.outputs.campaign import finished_passes, part_path, summary_table, wilson
from vsrun.outputs.summarize import format_table, summarize

# short passes (and a short dry run) keep each episode well under a second; every pass aimed at most 5 cm
# off the robot's surface. Seed 7 gives two avoidable passes and an unavoidable one.
TINY = ["campaign.worst=1", "campaign.generator.max_duration_s=5", "campaign.generator.after_window_s=1.5",
        "campaign.generator.resume_window_s=1", "campaign.generator.gap_max_m=0.05"]
N, SEED, CONTROLLERS = 3, 7, ["abandon", "ibvs"]
RHO1 = 0.3  # nu1's rho1 (conf/controller): beyond it no controller reacts


def _files(root: Path) -> dict[str, bytes]:
    names = ["results.parquet", "results.csv", "summary.csv", "passes.parquet"]
    return {**{n: (root / n).read_bytes() for n in names},
            **{p.name: p.read_bytes() for p in sorted((root / "parts").glob("pass_*.json"))}}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    root = tmp_path_factory.mktemp("serial")
    return run_campaign(TINY, n=N, seed=SEED, controllers=CONTROLLERS, workers=1, root=root)


def test_serial_outputs(serial):
    results = pd.read_parquet(serial.directory / "results.parquet")
    assert list(results["controller"]) == ["evade", "abandon", "ibvs"] * N  # the default reference first
    assert set(results["label"]) == {"avoidable", "unavoidable"}
    for col in ("environment_contact", "first_violation_time_s", "min_distance_link", "o1_speed_mps",
                "status", "safety_violated", "resume_time_s"):
        assert col in results.columns
    assert sorted(p.name for p in (serial.directory / "worst").glob("*.rrd"))  # worst passes recorded
    assert len(list((serial.directory / "figures").glob("*.png"))) == 3


def test_fixture_passes_interact(serial):
    """The passes come within reach of the controllers, and the controllers answer them differently: a
    campaign whose controllers all give the same rows would compare nothing."""
    results = pd.read_parquet(serial.directory / "results.parquet")
    assert (results["min_distance_m"] < RHO1).all()
    by = results.pivot(index="pass", columns="controller", values="min_distance_m")
    avoidable = results.loc[results["label"] == "avoidable", "pass"].unique()
    assert (by["abandon"] != by["ibvs"])[avoidable].all() and (by["evade"] != by["ibvs"])[avoidable].all()
    assert results["relaxed_time_s"].gt(0).any()  # ν2 relaxed the task


def test_labels_follow_the_reference(serial):
    """A pass is unavoidable exactly where the reference (evade) broke ρ2; the avoidable rates leave those
    passes out."""
    results = pd.read_parquet(serial.directory / "results.parquet")
    ref = results[results["controller"] == "evade"].set_index("pass")
    labels = results.groupby("pass")["label"].agg(set)
    assert labels.map(len).eq(1).all()  # one label per pass, on every row
    assert {p: lab.pop() for p, lab in labels.items()} == \
        {p: "unavoidable" if v else "avoidable" for p, v in ref["safety_violated"].items()}
    summary = pd.read_csv(serial.directory / "summary.csv")
    avoidable = int((ref["safety_violated"] == False).sum())  # noqa: E712 - a column of bools
    assert summary.set_index(["controller", "passes"]).loc[("ibvs", "avoidable"), "n"] == avoidable < N
    assert (summary["unavoidable"] == N - avoidable).all()


def test_reference_error_labels_the_pass_unknown():
    """An episode of the reference that fails (here: it cannot start) leaves the pass unknown, on every
    row: it is neither avoidable nor unavoidable, and the summary of avoidable passes leaves it out."""
    good = compose_spec("case1", ["record=off"])
    bad = good.with_(q_init=np.full(7, 10.0))  # outside the joint limits
    rows = run_pass(PassTask(index=0, duration_s=0.3, obstacles=()), {"evade": bad, "ibvs": good}, "evade")
    assert [r["controller"] for r in rows] == ["evade", "ibvs"]
    assert rows[0]["status"] == "error" and rows[1]["status"] != "error"
    assert {r["label"] for r in rows} == {"unknown"}
    table = pd.DataFrame([{**r, "pass": 0} for r in rows])
    summary = summary_table(table).set_index(["controller", "passes"])
    assert summary.loc[("ibvs", "all"), "n"] == 1 and summary.loc[("ibvs", "avoidable"), "n"] == 0


def test_resume_after_kill_9_is_byte_identical(serial, tmp_path):
    """kill -9 of a running 2-worker campaign (every process of it, as a lost machine), then --resume: the
    same files as the uninterrupted run, byte for byte."""
    args = ["campaign", "--n", str(N), "--seed", str(SEED), "--workers", "2", "--controllers", ",".join(CONTROLLERS),
            *TINY]
    proc = subprocess.Popen([str(VSRUN), *args], cwd=tmp_path, env=vsrun_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 600
        while not list(tmp_path.glob("outputs/campaigns/*/*/parts/pass_*.json")):
            assert proc.poll() is None and time.monotonic() < deadline, "the campaign ended before a pass finished"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    (d,) = tmp_path.glob("outputs/campaigns/*/*")
    assert 1 <= len(finished_passes(d)) < N and not (d / "results.parquet").exists()  # killed mid-campaign
    resumed = run_vsrun("campaign", "--resume", str(d), cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert _files(d) == _files(serial.directory)


def test_resume_runs_only_the_missing_passes(serial, tmp_path):
    d = tmp_path / "camp"
    shutil.copytree(serial.directory, d)
    part_path(d, 1).unlink()  # pass 1 never finished ...
    (d / "parts" / ".pass_000001.abc.tmp.json").write_text("[{")  # ... its write was cut short
    for name in ("results.parquet", "results.csv", "summary.csv"):
        (d / name).unlink()
    outcome = resume_campaign(d)
    assert outcome.episodes_run == 3  # one pass × (reference + abandon + ibvs)
    assert finished_passes(d) == {0, 1, 2}
    assert _files(d) == _files(serial.directory)


def test_failing_episode_is_an_error_row():
    good = compose_spec("case1", ["record=off"])
    bad = good.with_(q_init=np.full(7, 10.0))  # outside the joint limits: the episode cannot start
    rows = run_pass(PassTask(index=0, duration_s=0.3, obstacles=()), {"abandon": good, "broken": bad}, "abandon")
    assert [r["controller"] for r in rows] == ["abandon", "broken"]
    assert rows[0]["status"] in ("timeout", "converged")
    assert rows[1]["status"] == "error" and "ConfigError" in rows[1]["reason"] and "q_init" in rows[1]["reason"]
    assert rows[1]["label"] == rows[0]["label"] == "avoidable"


def test_environment_contact_from_status():
    assert environment_contact({"status": "collision", "reason": "contact link6/table, link7/table at t = 3.2 s"}) \
        == "table"
    assert environment_contact({"status": "collision", "reason": "contact link2/link6 at t = 1 s"}) == "self"
    assert environment_contact({"status": "collision", "reason": "robot link 4 touched obstacle 0 at t = 1 s"}) == ""
    assert environment_contact({"status": "converged", "reason": ""}) == ""
    assert environment_contact({"environment_contact": "floor"}) == "floor"


def test_wilson_known_values():
    # Wilson (1927) score interval, z = 1.96: textbook values (e.g. Newcombe 1998, Table I)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert all(np.isnan(wilson(0, 0)))
    assert wilson(0, 172)[0] == 0.0 and wilson(172, 172)[1] == 1.0  # exact ends (error bars never negative)


def test_ray_backend_matches_joblib(serial, tmp_path):
    pytest.importorskip("ray")
    on_ray = run_campaign(TINY, n=N, seed=SEED, controllers=CONTROLLERS, workers=1, backend="ray", root=tmp_path)
    assert _files(on_ray.directory) == _files(serial.directory)


def test_cli_two_workers_bit_identical_and_summarize(serial, tmp_path):
    proc = run_vsrun("campaign", "--n", str(N), "--seed", str(SEED), "--workers", "2", "--controllers",
                     ",".join(CONTROLLERS), *TINY, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "obstacle collision" in proc.stdout and "ibvs" in proc.stdout
    line = next(s for s in proc.stdout.splitlines() if s.startswith("campaign: "))
    d = tmp_path / line.split()[1]
    assert d.parent.parent == tmp_path / "outputs" / "campaigns"
    assert _files(d) == _files(serial.directory)  # 2 worker processes = 1 in-process worker, bit for bit
    stored = json.loads((d / "parts" / "pass_000002.json").read_text())
    assert [r["controller"] for r in stored] == ["evade", "abandon", "ibvs"]
    summary = pd.read_csv(d / "summary.csv")
    assert list(summary["controller"]) == ["evade", "evade", "abandon", "abandon", "ibvs", "ibvs"]
    assert {"obstacle_collision_lo", "converged_hi", "min_distance_p5_m", "resume_time_median_s"} <= set(summary)

    table, csv, _ = summarize(d)  # the library call the CLI makes
    assert "obstacle collision" in format_table(table)
    pd.testing.assert_frame_equal(pd.read_csv(csv), summary)
    again = run_vsrun("summarize", str(d), cwd=tmp_path)
    assert again.returncode == 0 and "obstacle collision" in again.stdout


@pytest.mark.parametrize("kwargs, key", [
    ({"workers": 0}, "--workers"),
    ({"backend": "dask"}, "--backend"),
    ({"overrides": ["campaign.reference=nope"]}, "campaign.reference"),
    ({"overrides": ["controller=extended"]}, "controller=extended"),
    ({"overrides": ["campaign.generator.speed_mps=[1.0,0.1]"]}, "campaign.generator.speed_mps"),
    ({"controllers": ["paper", "nope"]}, "--controllers"),
    ({"sensing": ["oracle", "lidar"]}, "--sensing"),
])
def test_bad_input_names_the_key(tmp_path, kwargs, key):
    overrides = kwargs.pop("overrides", [])
    if not any(o.startswith("campaign.reference=") for o in overrides):
        overrides.append("campaign.reference=abandon")  # evade is not in the registry on every branch
    with pytest.raises(ConfigError, match=key):
        run_campaign(overrides, n=2, root=tmp_path, **kwargs)
    assert not any(tmp_path.iterdir())  # nothing written


def test_cli_bad_input_is_one_line(tmp_path):
    proc = run_vsrun("campaign", "--n", "2", "campaign.reference=nope", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = stderr_lines(proc)
    assert len(lines) == 1 and "campaign.reference" in lines[0], lines
    assert not (tmp_path / "outputs").exists()


def test_workers_import_no_hydra(tmp_path):
    """What a worker unpickles (the task functions, the specs) pulls in no Hydra (OmegaConf is still
    imported by vsrun.planning.fuzzy, for its config loader)."""
    import pickle
    import subprocess
    import sys

    specs = {"paper": compose_spec("case1", ["record=off"])}  # with the fuzzy planner
    blob = tmp_path / "job.pkl"
    blob.write_bytes(pickle.dumps((run_pass, warm_worker, specs)))
    code = (f"import pickle, sys; pickle.loads(open({str(blob)!r}, 'rb').read()); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('hydra', 'typer')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_passes_do_not_depend_on_the_jit_setting(tmp_path):
    """The dry run the generator aims at runs on the numpy path: the 1000 passes of the default campaign are
    the same with and without the compiled kernels (with the kernels in the dry run, 8 of them differed)."""
    import os
    import subprocess
    import sys

    code = ("import hashlib; from vsrun.app.campaign import compose_campaign, make_plan\n"
            "from vsrun.campaign.passes import passes_frame\n"
            "cfg = compose_campaign('default', ['n=1000'])\n"
            "plan = make_plan(cfg, [])\n"
            "print(hashlib.sha256(passes_frame(plan.passes).to_csv().encode()).hexdigest())\n")
    digests = []
    for jit_setting in ("1", "0"):
        env = {**os.environ, "VSRUN_JIT": jit_setting}
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path,
                              timeout=600)
        assert proc.returncode == 0, proc.stderr
        digests.append(proc.stdout.strip().splitlines()[-1])
    assert digests[0] == digests[1]


def test_campaign_across_sensing(tmp_path):
    """--sensing oracle,tracked: every controller under each; the reference under oracle labels the pass (its
    label on every row), the summary has a sensing column, and the tracked runs see another world."""
    out = run_campaign([*TINY, "campaign.reference=abandon", "campaign.generator.gap_max_m=0.0"], n=3, seed=5,
                       controllers=["ibvs"], sensing=["oracle", "tracked"], workers=1,
                       root=tmp_path)  # passes aimed into the links
    results = pd.read_parquet(out.directory / "results.parquet")
    assert list(results["controller"][:4]) == ["abandon", "ibvs", "abandon@tracked", "ibvs@tracked"]
    assert list(results["sensing"][:4]) == ["oracle", "oracle", "tracked", "tracked"]
    for _, rows in results.groupby("pass"):
        assert rows["label"].nunique() == 1
        ref = rows[rows["controller"] == "abandon"].iloc[0]
        assert ref["label"] == ("unavoidable" if ref["safety_violated"] else "avoidable")
    summary = pd.read_csv(out.directory / "summary.csv")
    assert set(zip(summary["controller"], summary["sensing"], strict=True)) == {
        ("abandon", "oracle"), ("ibvs", "oracle"), ("abandon", "tracked"), ("ibvs", "tracked")}
    by = results.set_index(["pass", "controller"])["min_distance_m"]
    assert any(by[p, "abandon"] != by[p, "abandon@tracked"] for p in range(3))  # the sensing took effect


def test_failing_figures_and_worst_recordings_keep_the_results(monkeypatch, tmp_path):
    """The campaign's figures and worst-pass recordings fail (as a full disk would): the results are written,
    each failed output is one line on stderr and named in failed_outputs.json, and the exit code is 4."""
    from typer.testing import CliRunner

    import vsrun.app.campaign
    import vsrun.outputs.record
    from vsrun.app.cli import OUTPUT_FAILED, app

    def boom(*args, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr(vsrun.app.campaign, "write_campaign_figures", boom)
    monkeypatch.setattr(vsrun.outputs.record, "write_recording", boom)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["campaign", "--n", "2", "--seed", str(SEED), "--controllers", "abandon", *TINY])
    assert res.exit_code == OUTPUT_FAILED, res.output
    assert "Traceback" not in res.output
    (d,) = tmp_path.glob("outputs/campaigns/*/*")
    results = pd.read_csv(d / "results.csv")
    assert len(results) == 4 and (results["status"] != "error").all()  # evade and abandon on both passes
    failed = json.loads((d / "failed_outputs.json").read_text())
    worst = sorted(k for k in failed if k.startswith("worst/"))
    assert failed["figures"] == "OSError: No space left on device" and len(worst) == 2  # one per controller
    lines = [line for line in res.output.splitlines() if line.startswith("vsrun: output ")]
    assert sorted(lines) == sorted(f"vsrun: output {k} failed: OSError: No space left on device" for k in failed)
    assert json.loads((d / "timing.json").read_text())["sessions"][-1]["failed_outputs"] == failed
    assert not list(d.glob("worst/*.rrd"))


def test_worst_pass_recording_shows_what_a_single_run_records(tmp_path):
    """`vsrun campaign --sensing depth camera=image30`: the worst-pass recording of the depth run holds the same
    entities as a single run's recording of that setting (the depth image, the sensor and its obstacle points
    in the scene, the sensed distance beside the true one, the camera's rendered frames), and it is the
    episode the campaign ran (its minimum distance, bit for bit)."""
    from recordings import chunks_of, latest, view_names

    proc = run_vsrun("campaign", "--n", "1", "--seed", str(SEED), "--controllers", "abandon", "--sensing", "depth",
                     "campaign.reference=abandon", "camera=image30", *TINY, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (d,) = tmp_path.glob("outputs/campaigns/*/*")
    assert sorted(p.name for p in (d / "worst").glob("*.rrd")) == ["abandon-pass000000.rrd",
                                                                   "abandon@depth-pass000000.rrd"]
    worst = chunks_of(d / "worst" / "abandon@depth-pass000000.rrd")
    single = tmp_path / "single"
    proc = run_vsrun("case1", "controller=abandon", "sensing=depth", "camera=image30", "scenario.duration_s=1",
                     "record.figures=false", f"hydra.run.dir={single}", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr  # too short to converge
    sensed = {"/sensing/depth", "/world/sensed/depth_points", "/world/sensed/depth_sensor", "/plots/distance/sensed",
              "/world/camera/image/rgb"}
    assert sensed <= set(worst) and set(worst) == set(chunks_of(single / "recording.rrd"))
    assert "Sensing" in view_names(d / "worst" / "abandon@depth-pass000000.rrd")
    oracle = chunks_of(d / "worst" / "abandon-pass000000.rrd")
    assert "/world/camera/image/rgb" in oracle and not (sensed - {"/world/camera/image/rgb"}) & set(oracle)
    t = [c.to_record_batch().column("time").cast("int64").to_numpy()[-1] / 1e9 for c in worst["/sensing/depth"]
         if not c.is_static][-1]
    assert latest(worst, "/sensing/depth", "DepthImage:buffer", t) is not None
    props = {k: latest(worst, "/__properties/episode", k) for k in ("campaign_pass", "sensing", "camera",
                                                                      "min_distance_m")}
    row = pd.read_parquet(d / "results.parquet").set_index("controller").loc["abandon@depth"]
    assert props["campaign_pass"] == [0] and props["sensing"] == ["depth"] and props["camera"] == ["image (region)"]
    assert props["min_distance_m"] == [row["min_distance_m"]]
