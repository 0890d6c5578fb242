"""The ``vsrun`` Hydra launcher (``hydra/launcher=vsrun``, vsrun/app/launcher.py) through the installed
``vsrun`` script: the same job directories, ``.hydra/`` files and bit-identical metrics as the joblib
launcher, group and value overrides, an error job, a worker killed in the middle of its job, Ctrl-C, the
spawn start method and a bad launcher option."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from cli_helpers import SHORT, VSRUN, run_vsrun, stderr_lines, vsrun_env

from vsrun.app.launcher import start_method, workers

GRID = ["experiment=case1,case2", "gains.gamma1=1,3"]  # a group and a value: 4 jobs


def _sweep(cwd: Path) -> Path:
    [sweep] = sorted((cwd / "outputs" / "multirun").glob("*/*"))
    return sweep


def _jobs(sweep: Path) -> list[Path]:
    return sorted((p for p in sweep.iterdir() if p.name.isdigit()), key=lambda p: int(p.name))


def _children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _wait_for(predicate, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """The same grid on the vsrun launcher (2 workers) and on joblib (2 workers)."""
    out = {}
    for launcher in ("vsrun", "joblib"):
        cwd = tmp_path_factory.mktemp(launcher)
        proc = run_vsrun("run", "-m", *GRID, f"hydra/launcher={launcher}", "hydra.launcher.n_jobs=2", *SHORT, cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        out[launcher] = (_sweep(cwd), proc)
    return out


def test_vsrun_launcher_writes_what_joblib_writes(both):
    (ours, proc), (theirs, _) = both["vsrun"], both["joblib"]
    assert [p.name for p in _jobs(ours)] == ["0", "1", "2", "3"]
    for mine, other in zip(_jobs(ours), _jobs(theirs), strict=True):
        names = {p.name for p in mine.iterdir()} | {f".hydra/{p.name}" for p in (mine / ".hydra").iterdir()}
        assert names == {".hydra", "config.yaml", "metrics.json", "timeseries.parquet", "timing.json", "vsrun.log",
                         ".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml"}
        for name in ("metrics.json", "config.yaml", ".hydra/config.yaml", ".hydra/overrides.yaml"):
            assert (mine / name).read_bytes() == (other / name).read_bytes(), (mine, name)
        hydra = yaml.safe_load((mine / ".hydra" / "hydra.yaml").read_text())["hydra"]
        assert hydra["job"]["num"] == int(mine.name) and hydra["job"]["id"] == f"vsrun_{mine.name}"
        assert hydra["runtime"]["output_dir"] == str(mine.resolve())
        assert hydra["launcher"]["_target_"].endswith("VsrunLauncher")
        assert hydra["job"]["override_dirname"] == yaml.safe_load((other / ".hydra" / "hydra.yaml").read_text())[
            "hydra"]["job"]["override_dirname"]
    assert (ours / "multirun.yaml").is_file()
    assert (ours / "summary.csv").read_text().replace(str(ours), "") == \
        (theirs / "summary.csv").read_text().replace(str(theirs), "")
    assert "vsrun launcher: 4 jobs on 2 forked workers" in proc.stderr + proc.stdout


def test_an_error_job_is_a_row_and_the_others_finish(tmp_path):
    proc = run_vsrun("case1", "-m", "controller.nu1.rho2=0.05,0.5", "hydra/launcher=vsrun", *SHORT, cwd=tmp_path)
    assert proc.returncode == 1
    sweep = _sweep(tmp_path)
    assert stderr_lines(proc)[-1] == f"vsrun: 1 of 2 jobs failed (status error in {sweep.relative_to(tmp_path)}" \
                                     "/summary.csv)"
    good, bad = (json.loads((j / "metrics.json").read_text()) for j in _jobs(sweep))
    assert good["status"] not in ("error", "incomplete")
    assert bad["status"] == "error" and "rho2" in bad["reason"]


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([str(VSRUN), *args], cwd=cwd, env=vsrun_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _started(cwd: Path, job: str) -> bool:
    return any(cwd.glob(f"outputs/multirun/*/*/{job}/.hydra/overrides.yaml"))


def test_a_worker_killed_in_its_job_fails_that_job_only(tmp_path):
    """Job 0 is long; its worker is killed while it runs: job 0 is an error row naming the signal, a new
    worker runs job 1, the sweep ends with its summary and exit 1."""
    proc = _start(["case1", "-m", "scenario.duration_s=600,0.3", "hydra/launcher=vsrun", "hydra.launcher.n_jobs=1",
                   "record=off", "record.figures=false"], tmp_path)
    try:
        _wait_for(lambda: _started(tmp_path, "0"))
        [worker] = _children(proc.pid)
        os.kill(worker, signal.SIGKILL)
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    sweep = _sweep(tmp_path)
    killed, other = (json.loads((j / "metrics.json").read_text()) for j in _jobs(sweep))
    assert killed == {"status": "error",
                      "reason": "WorkerDied: the worker process running this job died (killed by signal 9)"}
    assert other["status"] not in ("error", "incomplete")
    assert "1 of 2 jobs failed" in err and "Traceback" not in err
    assert "killed by signal 9" in out  # the summary's failed line


def test_ctrl_c_stops_the_workers_and_leaves_the_running_job_incomplete(tmp_path):
    proc = _start(["case1", "-m", "scenario.duration_s=600,601", "hydra/launcher=vsrun", "hydra.launcher.n_jobs=2",
                   "record=off", "record.figures=false"], tmp_path)
    try:
        _wait_for(lambda: _started(tmp_path, "0") and _started(tmp_path, "1"))
        workers_before = _children(proc.pid)
        assert len(workers_before) == 2
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode != 0
    assert "Traceback" not in err
    assert not [p for p in workers_before if Path(f"/proc/{p}").exists()
                and "Z" not in Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]]
    assert not list(tmp_path.glob("outputs/multirun/*/*/*/metrics.json"))


def test_spawned_workers_give_the_same_metrics(tmp_path, both):
    ours, _ = both["vsrun"]
    proc = run_vsrun("run", "-m", *GRID, "hydra/launcher=vsrun", "hydra.launcher.n_jobs=2",
                     "hydra.launcher.start_method=spawn", *SHORT, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    spawned = _sweep(tmp_path)
    for a, b in zip(_jobs(spawned), _jobs(ours), strict=True):
        assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
        assert (a / ".hydra" / "config.yaml").read_bytes() == (b / ".hydra" / "config.yaml").read_bytes()


def test_a_bad_start_method_is_one_line_before_anything_is_written(tmp_path):
    proc = run_vsrun("case1", "-m", "gains.gamma1=1,2", "hydra/launcher=vsrun", "hydra.launcher.start_method=thread",
                     *SHORT, cwd=tmp_path)
    assert proc.returncode == 2
    [line] = stderr_lines(proc)
    assert "hydra.launcher.start_method" in line and "'thread'" in line
    assert not (tmp_path / "outputs").exists()


def test_pool_size_and_start_method():
    assert workers(2, 16) == 2 and workers(8, 3) == 3 and workers(-1, 100) == (os.cpu_count() or 1)
    assert start_method() == "fork"  # Linux
    assert start_method("spawn") == "spawn"


def _tree(node, path="") -> dict:
    """Every node's value type, object type, struct flag and whether its parent is its container."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    out = {}
    if (isinstance(node, DictConfig | ListConfig) and not node._is_none() and not node._is_missing()
            and not node._is_interpolation()):  # e.g. case1's obstacles, ${robot.cases.case1}
        items = node.items_ex(resolve=False) if isinstance(node, DictConfig) else enumerate(node)
        for k, v in items:
            child = node._get_node(k)
            out[f"{path}.{k}"] = (type(child).__name__, OmegaConf.get_type(child) if OmegaConf.is_config(child)
                                  else None, child._get_parent() is node)
            out.update(_tree(v, f"{path}.{k}") if OmegaConf.is_config(v) else {})
    return out


class _Recorder:
    """Hydra callbacks that keep what they saw of the job's full config."""

    def __init__(self) -> None:
        self.seen: list = []

    def on_job_start(self, config, **kwargs) -> None:
        self.seen.append(("start", str(config.hydra.runtime.output_dir), config.experiment_name))

    def on_job_end(self, config, job_return, **kwargs) -> None:
        self.seen.append(("end", str(config.hydra.runtime.output_dir), job_return.status, job_return.return_value))


def _task(cfg):
    """What a task sees: its config (text, types, flags, parents), HydraConfig, the environment, the cwd."""
    import os

    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    hc = HydraConfig.get()
    return {"yaml": OmegaConf.to_yaml(cfg), "resolved": OmegaConf.to_yaml(cfg, resolve=True), "tree": _tree(cfg),
            "type": OmegaConf.get_type(cfg), "struct": OmegaConf.is_struct(cfg), "hydra_in_task": "hydra" in cfg,
            "hydra": OmegaConf.to_container(hc, resolve=True), "readonly": OmegaConf.is_readonly(hc),
            "env": os.environ.get("VSRUN_TEST_ENV"), "cwd": os.getcwd(), "output_dir": hc.runtime.output_dir}


@pytest.mark.parametrize("chdir", [False, True])
def test_the_workers_run_job_does_what_hydras_run_job_does(tmp_path, chdir):
    """vsrun's ``_run_job`` (no copies of the job's config) against Hydra's ``run_job`` on the same composed
    job: the task's config (text, resolved text, node types, parents, struct flag, no hydra node),
    HydraConfig inside the task, ``hydra.job.env_set``, the working directory, the callbacks, the
    ``.hydra/`` files byte for byte, the JobReturn, and HydraConfig and the cwd restored afterwards."""
    import os
    import pickle

    from hydra import compose, initialize_config_module
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import run_job
    from hydra.types import HydraContext
    from omegaconf import OmegaConf, open_dict

    from vsrun.app.config import register_configs
    from vsrun.app.launcher import _run_job

    register_configs()
    with initialize_config_module("vsrun.conf", version_base="1.3"):
        composed = compose("config", overrides=[
            "experiment=case2", "fuzzy=on", "gains.gamma1=2", "experiment_name=run_${seed}_${hydra:job.num}",
            "+hydra.job.env_set.VSRUN_TEST_ENV=yes", f"hydra.job.chdir={chdir}"], return_hydra_config=True)
    HydraConfig.instance().set_config(composed)
    str(composed.hydra.run.dir)  # ${now:} resolved once, into the root's resolver cache, which the copies keep
    results = {}
    for name in ("hydra", "vsrun"):
        cfg = pickle.loads(pickle.dumps(composed))  # the same job twice (and the same ${now:} in it)
        OmegaConf.set_readonly(cfg.hydra, False)  # as a launcher gets it from load_sweep_config
        with open_dict(cfg):
            cfg.hydra.job.num, cfg.hydra.job.id, cfg.hydra.sweep.dir = 3, "vsrun_3", str(tmp_path / name)
        recorder, before, cwd = _Recorder(), HydraConfig.instance().cfg, os.getcwd()
        context = HydraContext(config_loader=None, callbacks=recorder)
        if name == "hydra":
            ret = run_job(task_function=_task, config=cfg, job_dir_key="hydra.sweep.dir",
                          job_subdir_key="hydra.sweep.subdir", hydra_context=context)
        else:
            ret = _run_job(context, cfg, _task)
        assert HydraConfig.instance().cfg is before and os.getcwd() == cwd and "VSRUN_TEST_ENV" not in os.environ
        out = tmp_path / name / "3"
        files = {f.name: f.read_text().replace(str(tmp_path / name), "<dir>") for f in (out / ".hydra").iterdir()}
        seen = repr(recorder.seen).replace(str(tmp_path / name), "<dir>")
        value = {k: repr(v).replace(str(tmp_path / name), "<dir>") for k, v in ret.return_value.items()}
        results[name] = (files, seen, value, ret.status, ret.overrides, ret.task_name,
                         ret.working_dir.replace(str(tmp_path / name), "<dir>"), OmegaConf.to_yaml(ret.cfg),
                         OmegaConf.to_yaml(ret.hydra_cfg).replace(str(tmp_path / name), "<dir>"))
    assert set(results["vsrun"][0]) == {"config.yaml", "hydra.yaml", "overrides.yaml"}
    for mine, theirs in zip(results["vsrun"], results["hydra"], strict=True):
        assert mine == theirs
    seen_by_task = results["vsrun"][2]
    assert "experiment_name: run_0_3" in seen_by_task["resolved"] and seen_by_task["hydra_in_task"] == "False"
    assert seen_by_task["cwd"] == (repr("<dir>/3") if chdir else repr(os.getcwd()))
