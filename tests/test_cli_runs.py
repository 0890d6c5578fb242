"""End-to-end runs of the installed ``vsrun`` script: outputs of one episode, one-line errors, inspect, help."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import typer.main
from cli_helpers import SHORT, VSRUN, run_vsrun, stderr_lines, vsrun_env
from typer.testing import CliRunner

from vsrun.app.cli import app
from vsrun.outputs.view import verify_recording

RUN_DIR = re.compile(r"outputs/\d{4}-\d{2}-\d{2}/\d{2}-\d{2}-\d{2}-\d{6}-case1$")


def _out_dir(proc: subprocess.CompletedProcess) -> str:
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith("outputs: "), proc.stdout
    return last.removeprefix("outputs: ")


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """One short case-1 episode with every writer on (recording saved, figures drawn)."""
    cwd = tmp_path_factory.mktemp("full")
    proc = run_vsrun("case1", "scenario.duration_s=0.5", "record=save", "record.figures=true", cwd=cwd)
    return cwd, proc


def test_run_writes_every_output(full_run):
    cwd, proc = full_run
    out = _out_dir(proc)
    assert RUN_DIR.search(out), out
    run = Path(out)
    assert run.parent.parent == cwd / "outputs"
    for name in ("config.yaml", "metrics.json", "timeseries.parquet", "recording.rrd"):
        assert (run / name).is_file() and (run / name).stat().st_size > 0, name
    figures = sorted((run / "figures").glob("*.png"))
    assert figures and all(f.stat().st_size > 0 for f in figures)
    # The headline metrics are the line before the directory.
    headline = json.loads(proc.stdout.strip().splitlines()[-2])
    metrics = json.loads((run / "metrics.json").read_text())
    assert headline["status"] == metrics["status"]
    assert headline["final_error"] == metrics["final_error"]
    # Exit-code policy of a single run: 0 only for a converged episode (0.5 s is too short to converge).
    assert proc.returncode == (0 if metrics["status"] == "converged" else 1), proc.stderr
    assert "Traceback" not in proc.stderr


def test_recording_is_valid(full_run):
    cwd, proc = full_run
    verify_recording(_out_dir(proc) + "/recording.rrd")  # `rerun rrd verify`


def test_two_runs_never_share_a_directory(tmp_path):
    cmd = [str(VSRUN), "case1", "scenario.duration_s=0.1", "record=off", "record.figures=false"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=vsrun_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    dirs = []
    for p in procs:
        stdout, _ = p.communicate(timeout=600)
        dirs.append(stdout.strip().splitlines()[-1])
    assert dirs[0] != dirs[1]
    assert len(list((tmp_path / "outputs").glob("*/*-case1"))) == 2


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("gains.gamma1=abc", "gains.gamma1"),
        ("gains.gamma1=-1", "gains.gamma1"),
        ("controller.nu1.rho2=0.5", "rho2"),
        ("features=foo", "features"),
        ("nokey=1", "nokey"),
        ("scenario.obstacles=[{radius:0.06,waypoints:[[0,0.6]]}]", "scenario.obstacles[0].waypoints[0]"),
        ("robot.model=nope.xml", "robot.model"),  # refused when the spec is built, not by the config's checks
    ],
)
def test_bad_override_is_one_line(tmp_path, override, key):
    proc = run_vsrun("case1", *SHORT, override, cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode != 0
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("vsrun: error:") and key in lines[0], lines[0]
    assert "Traceback" not in proc.stdout + proc.stderr
    assert not (tmp_path / "outputs").exists()  # nothing written for a run that cannot start


@pytest.mark.parametrize(
    "args",
    [("summarize", "no-such-dir"), ("view", "missing.rrd"), ("view", "corrupt.rrd"), ("view", "empty.rrd")],
)
def test_missing_or_corrupt_input_is_one_line(tmp_path, args):
    (tmp_path / "corrupt.rrd").write_bytes(b"not a rerun recording\n" * 10)
    (tmp_path / "empty.rrd").write_bytes(b"")
    proc = run_vsrun(*args, cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode != 0
    assert len(lines) == 1 and lines[0].startswith("vsrun: error:") and args[1] in lines[0], proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr


def test_inspect_reproduces_eq30(tmp_path):
    proc = run_vsrun("inspect", "case1", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    for key in ("s_des", "L_des", "n_joints", "camera_pose_des", "camera_pose_init", "target_in_view_des",
                "target_in_view_init", "q_des", "q_init", "model_path"):
        assert key in info, key
    np.testing.assert_allclose(info["s_des"], [0, 0, 0.607, 0, 0, 0], atol=5e-4)
    expected = [[-4.13, 0, 0, 0, -1.11, 0], [0, -4.13, 0, 1.04, 0, 0], [0, 0, 5.01, 0, 0, 0],
                [0, 0, 0, -0.18, 0, 0], [0, 0, 0, 0, 0.18, 0], [0, 0, 0, 0, 0, -1]]
    assert (np.round(np.array(info["L_des"]), 2) + 0.0).tolist() == expected
    assert info["n_joints"] == 7 and info["target_in_view_des"] and info["target_in_view_init"]
    assert np.array(info["camera_pose_des"]).shape == (4, 4)


def test_every_command_help_shows_examples():
    commands = typer.main.get_command(app).commands
    assert {"case1", "case2", "run", "summarize", "view", "inspect"} <= set(commands)
    runner = CliRunner()
    for name in commands:
        result = runner.invoke(app, [name, "--help"])
        assert result.exit_code == 0, (name, result.output)
        assert "Example" in result.output, name


def test_installed_script_help(tmp_path):
    proc = run_vsrun("case1", "--help", cwd=tmp_path)
    assert proc.returncode == 0 and "Examples" in proc.stdout and "-m gains.gamma1=1,3,5" in proc.stdout


EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def test_experiment_scripts_parse_and_use_the_cli_only():
    scripts = sorted(EXPERIMENTS.glob("*.sh"))
    names = {p.name for p in scripts}
    assert {"fig10_12_case1.sh", "fig13_16_case2.sh", "compare_controllers.sh", "sweep_gains.sh"} <= names
    for script in scripts:
        subprocess.run(["bash", "-n", str(script)], check=True)
        text = script.read_text()
        assert "python" not in text, script.name
        if script.name != "_common.sh":
            assert text.splitlines()[1].startswith("# "), f"{script.name}: header comment"


def test_figure_script_prints_where_the_figures_are(tmp_path):
    """The script itself, on a 0.3 s episode (the real one is not run in the tests)."""
    env = dict(vsrun_env(), VSRUN=str(VSRUN))
    proc = subprocess.run(["bash", str(EXPERIMENTS / "fig10_12_case1.sh"), "scenario.duration_s=0.3", "record=off"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600, check=False)
    figures = next(line for line in proc.stdout.splitlines() if line.startswith("figures:")).split()[-1]
    assert Path(figures).parent.parent.parent == tmp_path / "outputs"
    assert {"distance_nu.png", "centroid_variance.png", "paths.png"} <= {p.name for p in Path(figures).glob("*.png")}
