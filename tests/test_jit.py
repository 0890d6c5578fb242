"""vsrun.jit: the switch, the cache (reused across processes, never recompiled), where the cache goes for a
read-only install, and the case studies with compiled kernels against the numpy path."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vsrun import jit

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
    full = {**os.environ, **env}
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=full, capture_output=True, text=True,
                          timeout=600)


WARM = "import json; from vsrun.jit import warm; print(json.dumps(warm()))"


def test_a_second_process_loads_every_kernel_from_the_cache(tmp_path):
    """What sweep and campaign workers do after ``make install``: cache hits only, no compilation."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "VSRUN_JIT": "1"}
    first = _python(WARM, **env)
    assert first.returncode == 0, first.stderr
    cold = json.loads(first.stdout)
    assert len(cold["kernels"]) >= 5
    assert all(k["misses"] == 1 for k in cold["kernels"].values())  # compiled into the empty cache
    second = _python(WARM, **env)
    assert second.returncode == 0, second.stderr
    warm = json.loads(second.stdout)
    assert set(warm["kernels"]) == set(cold["kernels"])
    assert all(k == {"hits": 1, "misses": 0} for k in warm["kernels"].values()), warm["kernels"]
    assert warm["cache_dir"] == str(tmp_path)


def test_vsrun_jit_0_runs_an_episode_without_numba():
    code = (
        "import sys; from vsrun.app.inspect import compose_config; from vsrun.app.config import episode_spec\n"
        "from vsrun.episode.loop import run_episode\n"
        "import vsrun.vision.features as f, vsrun.control.pinv as p, vsrun.sim.world as w, vsrun.vision.camera as c\n"
        "r = run_episode(episode_spec(compose_config('case1', ['record=off', 'scenario.duration_s=0.5'])))\n"
        "assert f._moment_features_kernel is None and p._damped_solve_kernel is None\n"
        "assert w._velocity_interface_kernel is None and c._view_kernel is None\n"
        "print('numba' in sys.modules, r.timeseries.n)"
    )
    out = _python(code, VSRUN_JIT="0")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "50"]


def test_importing_vsrun_does_not_load_numba():
    """Kernels load on first use: composing a config (the parent of a sweep) pays nothing for them."""
    out = _python("import sys, vsrun.app.config, vsrun.episode.loop; print('numba' in sys.modules)", VSRUN_JIT="1")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_cache_goes_to_the_user_cache_dir_when_the_package_is_read_only(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(jit.os, "access", lambda path, mode: False)
    assert jit.cache_dir() == tmp_path / "vsrun" / "numba"
    monkeypatch.setattr(jit.os, "access", lambda path, mode: True)
    assert jit.cache_dir() is None  # a checkout: numba's __pycache__ beside the sources
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert jit.cache_dir() == tmp_path / "mine"


def test_warm_command_usage():
    out = subprocess.run([sys.executable, "-m", "vsrun.jit", "--bogus"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 2 and "usage" in out.stderr


@pytest.mark.skipif(not jit.ENABLED, reason="compares the compiled kernels with VSRUN_JIT=0")
@pytest.mark.parametrize("controller", ["paper", "extended"])
def test_case_studies_with_kernels_agree_with_numpy(controller):
    """Same status; distances within 1 mm, times within two control periods (10 ms each). Case 1 amplifies
    rounding: the closest point switches between links 3 and 4 (almost equidistant) a step earlier or
    later, so last-bit differences of the kernels grow to ~0.3 mm and one control step there. Case 2 has
    no such tie and agrees to rounding."""
    import vsrun

    for case in ("case1", "case2"):
        spec = vsrun.compose_spec(case, [f"controller={controller}", "record=off"])
        a = vsrun.run_episode(spec).metrics
        with jit.disabled():
            b = vsrun.run_episode(spec).metrics
        assert a["status"] == b["status"]
        assert a["safety_violated"] == b["safety_violated"]
        assert abs(a["min_distance_m"] - b["min_distance_m"]) < 1e-3
        for key in ("convergence_time_s", "relaxed_time_s", "resume_time_s"):
            if a.get(key) is not None or b.get(key) is not None:
                assert abs(a[key] - b[key]) <= 0.02 + 1e-9, key
        assert abs(a["peak_speed_ratio"] - b["peak_speed_ratio"]) < 1e-3
        if case == "case2":
            assert a["min_distance_m"] == pytest.approx(b["min_distance_m"], rel=1e-9)
            assert a["convergence_time_s"] == b["convergence_time_s"]


def test_disabled_restores_the_kernels():
    from vsrun.vision import features

    before = features._moment_features_kernel
    with jit.disabled():
        assert features._moment_features_kernel is None
    assert features._moment_features_kernel is before
