"""An installed vsrun works like the checkout: the wheel holds every module, config and model of the source
tree, and installed into a clean virtual environment it runs ``vsrun case1``, ``vsrun campaign`` and the
library from a directory outside the repository, with numba's cache where the install can write it.

The clean environment gets the locked versions (``uv export`` of ``uv.lock``) from uv's cache, offline
(``make install`` filled the cache), then the wheel with its own dependency metadata resolved against them.
The episodes run with ``VSRUN_JIT=0``: a fresh install compiles every kernel on first use (20-80 s), which
the cache test pays once for one kernel module instead.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
UV = Path(sys.executable).with_name("uv")
TINY_CAMPAIGN = ["campaign.reference=abandon", "campaign.worst=1", "campaign.generator.max_duration_s=5",
                 "campaign.generator.after_window_s=1.5", "campaign.generator.resume_window_s=1"]


def _run(*cmd: str | Path, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=False, timeout=900,
                          **kwargs)


def _source_files() -> set[str]:
    """What the wheel must hold: every module of vsrun, every config (installed as vsrun.conf) and the robot
    models."""
    files = {p.relative_to(ROOT).as_posix() for p in (ROOT / "vsrun").rglob("*.py")}
    files |= {"vsrun/conf/" + p.relative_to(ROOT / "conf").as_posix() for p in (ROOT / "conf").rglob("*")
              if p.suffix in (".py", ".yaml")}
    files |= {p.relative_to(ROOT).as_posix() for p in (ROOT / "vsrun").rglob("*.xml")}
    return {f for f in files if "__pycache__" not in f}


@pytest.fixture(scope="module")
def wheel_path(tmp_path_factory) -> Path:
    """The wheel, built offline with the locked setuptools from a copy of the sources (an in-tree build
    would leave build/ and *.egg-info in the checkout)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
    for top in ("vsrun", "conf"):
        shutil.copytree(ROOT / top, src / top, ignore=skip)
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    proc = _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", tmp / "dist",
                src)
    assert proc.returncode == 0, proc.stderr
    (path,) = (tmp / "dist").glob("vsrun-*.whl")
    return path


@pytest.fixture(scope="module")
def wheel(wheel_path):
    return zipfile.ZipFile(wheel_path)


def test_wheel_holds_every_module_and_config_of_the_source_tree(wheel):
    """Packages are discovered: a subpackage, module or config file added to the tree is in the wheel."""
    missing = _source_files() - set(wheel.namelist())
    assert not missing, sorted(missing)
    assert "vsrun/control/controllers/qp.py" in wheel.namelist()  # a package the hand-kept list once missed


def test_wheel_has_configs_and_model(wheel):
    names = set(wheel.namelist())
    for f in ("vsrun/conf/config.yaml", "vsrun/conf/experiment/case1.yaml", "vsrun/conf/fuzzy/on.yaml",
              "vsrun/conf/scenario/case2.yaml", "vsrun/conf/__init__.py", "vsrun/campaign/passes.py",
              "vsrun/campaign/worker.py",
              *(f for r in ("lwr4", "panda", "ur5e")
                for f in (f"vsrun/conf/robot/{r}.yaml", f"vsrun/robot/assets/{r}.xml"))):
        assert f in names, f
    assert not any(n.startswith(("conf/", "tests/")) for n in names)  # conf/ only as vsrun.conf
    entry = wheel.read([n for n in names if n.endswith("entry_points.txt")][0]).decode()
    assert "vsrun = vsrun.app.cli:main" in entry


def test_wheel_ships_nothing_in_hydras_plugin_namespace(wheel):
    # sweeps run on Hydra's own launchers; a hydra_plugins/__init__.py would even hide them (joblib, Ray)
    assert not [n for n in wheel.namelist() if n.startswith("hydra_plugins/")]


def _uv_install(python: Path, *args: str | Path) -> None:
    """``uv pip install`` offline from uv's cache; with the registry if the cache lacks a file."""
    cmd = [UV, "pip", "install", "-q", "--python", python, *args]
    proc = _run(*cmd, "--offline")
    if proc.returncode != 0:
        proc = _run(*cmd)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def base() -> Path:
    """A directory another user may enter (pytest's are private to this one): the read-only install test
    runs as an unprivileged user when the tests run as root."""
    path = Path(tempfile.mkdtemp(prefix="vsrun-packaging-"))
    path.chmod(0o755)
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def venv(base, wheel_path) -> Path:
    """A clean virtual environment holding the locked dependencies and the wheel, nothing else."""
    assert UV.is_file(), f"uv is not installed next to {sys.executable} (make install puts it there)"
    tmp = base
    lock = tmp / "pylock.toml"
    proc = _run(UV, "export", "--frozen", "--format", "pylock.toml", "--no-emit-project", "-q", "-o", lock, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    env_dir = tmp / "env"
    proc = _run(UV, "venv", "-q", "--python", sys.executable, env_dir)
    assert proc.returncode == 0, proc.stderr
    python = env_dir / "bin" / "python"
    _uv_install(python, "-r", lock)
    _uv_install(python, wheel_path)  # its dependency metadata resolved against the locked set
    return env_dir


def _env(venv: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "NUMBA_CACHE_DIR")}
    return {**env, "PATH": f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", "VIRTUAL_ENV": str(venv),
            "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "VSRUN_JIT": "0", **extra}


@pytest.fixture
def away(tmp_path) -> Path:
    """A working directory outside the repository."""
    d = tmp_path / "elsewhere"
    d.mkdir()
    assert ROOT not in d.parents
    return d


def test_installed_copy_is_the_one_that_runs(venv, away):
    proc = _run(venv / "bin" / "python", "-c", "import vsrun, vsrun.campaign.worker as w; "
                "print(vsrun.__file__); print(w.__file__)", cwd=away, env=_env(venv))
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.split():
        assert Path(line).is_relative_to(venv), line  # not the checkout


def test_installed_vsrun_case1(venv, away):
    """The README's first command, short, with every writer on (figures, snapshots, recording)."""
    proc = _run(venv / "bin" / "vsrun", "case1", "scenario.duration_s=1", cwd=away, env=_env(venv))
    assert proc.returncode == 1, proc.stderr  # 1 s is too short to converge: an episode outcome, not an error
    assert "status timeout" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    (run,) = (away / "outputs").glob("*/*-case1")
    assert {"metrics.json", "timeseries.parquet", "recording.rrd", "config.yaml"} <= {p.name for p in run.iterdir()}
    assert (run / "figures" / "snapshots.png").is_file() and (run / "figures" / "distance_nu.png").is_file()


def test_installed_vsrun_campaign(venv, away):
    proc = _run(venv / "bin" / "vsrun", "campaign", "--n", "2", "--controllers", "ibvs", *TINY_CAMPAIGN, cwd=away,
                env=_env(venv))
    assert proc.returncode == 0, proc.stderr
    (camp,) = (away / "outputs" / "campaigns").glob("*/*")
    assert (camp / "results.parquet").is_file() and (camp / "summary.csv").is_file()
    assert len(list((camp / "parts").glob("pass_*.json"))) == 2


def test_installed_library(venv, away):
    code = ("import vsrun; spec = vsrun.compose_spec('case1', ['scenario.duration_s=0.5', 'controller=qp']); "
            "r = vsrun.run_episode(spec); print(r.metrics['status'], r.metrics['steps'])")
    proc = _run(venv / "bin" / "python", "-c", code, cwd=away, env=_env(venv))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["timeout", "50"]


def _unprivileged(cmd: list[str | Path]) -> list[str | Path]:
    """``cmd`` as a user who may not write the install: root may write anything, so it runs as nobody."""
    if os.geteuid() != 0:
        return cmd
    assert shutil.which("setpriv"), "setpriv is needed to run as an unprivileged user"
    return ["setpriv", "--reuid=nobody", "--regid=nogroup", "--clear-groups", "--", *cmd]


def test_numba_cache_of_a_read_only_install(venv, base):
    """README: an installed copy in a read-only location caches in $XDG_CACHE_HOME/vsrun/numba. The
    kernels of one module compile there, and a second process loads them from there."""
    site = next((venv / "lib").glob("python3*/site-packages/vsrun"))
    work = base / "work"
    work.mkdir()
    work.chmod(0o777)  # the unprivileged user's home and cache
    code = ("import json; from vsrun import jit; import vsrun.safety.proximity; "
            "print(jit.cache_dir()); print(json.dumps({k.load().py_func.__qualname__: "
            "[sum(k.load().stats.cache_hits.values()), sum(k.load().stats.cache_misses.values())] "
            "for k in jit.kernels()}))")
    env = _env(venv, VSRUN_JIT="1", XDG_CACHE_HOME=str(work / "xdg"), HOME=str(work))
    dirs = [site, *(p for p in site.rglob("*") if p.is_dir())]
    if os.geteuid() != 0:
        for d in dirs:
            d.chmod(0o555)
    try:
        first = _run(*_unprivileged([venv / "bin" / "python", "-c", code]), cwd=work, env=env)
        second = _run(*_unprivileged([venv / "bin" / "python", "-c", code]), cwd=work, env=env)
    finally:
        for d in dirs:
            d.chmod(0o755)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    cache = work / "xdg" / "vsrun" / "numba"
    assert first.stdout.splitlines()[0] == str(cache)
    assert list(cache.rglob("*.nbi")), "nothing was cached"
    assert not list(site.rglob("*.nbi")), "the read-only install was written"
    compiled, loaded = (json.loads(p.stdout.splitlines()[1]) for p in (first, second))
    assert compiled and all(misses > 0 for _, misses in compiled.values()), compiled
    assert loaded.keys() == compiled.keys()
    assert all(misses == 0 and hits > 0 for hits, misses in loaded.values()), loaded
