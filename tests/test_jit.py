"""vsrun.jit: the switch, the cache (reused across processes, never recompiled), where the cache goes for a
read-only install, and the case studies with compiled kernels against the numpy path."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vsrun import jit

# One worker runs this file under pytest-xdist: the registry test reads what the case studies before it compared.
pytestmark = pytest.mark.xdist_group("jit_registry")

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
        "import sys; from vsrun.app.config import compose_config; from vsrun.app.config import episode_spec\n"
        "from vsrun.episode.loop import run_episode\n"
        "import vsrun.vision.features as f, vsrun.control.pinv as p, vsrun.sim.world as w, vsrun.vision.camera as c\n"
        "r = run_episode(episode_spec(compose_config('case1', ['record=off', 'scenario.duration_s=0.5'])))\n"
        "from vsrun import jit\n"
        "assert f._moment_features is f._moment_features_numpy and p._task is p._task_numpy\n"
        "assert w._velocity_interface is w._velocity_interface_numpy and c._view is c._view_numpy\n"
        "assert jit.kernels() == []\n"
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

    before = jit.kernel_of(features._moment_features)
    with jit.disabled():
        assert jit.kernel_of(features._moment_features) is None
    assert jit.kernel_of(features._moment_features) is before


# --- calling a kernel: jit.Mismatch (how the function of jit.kernel learns that a kernel does not take its
# arguments, and runs the reference instead)

def _halve_numpy(a, out):
    out[:] = 0.5 * np.asarray(a)
    return float(out.sum())


@jit.kernel("float64(float64[::1], float64[::1])", reference=_halve_numpy)
def _halve(a, out):
    """out = a / 2 and the sum of out; a TypeError raised inside on a NaN, as a kernel's own error would be."""
    total = 0.0
    for i in range(a.shape[0]):
        if np.isnan(a[i]):
            raise TypeError("a NaN inside the kernel")
        out[i] = 0.5 * a[i]
        total += out[i]
    return total


compiled_only = pytest.mark.skipif(not jit.ENABLED, reason="VSRUN_JIT=0: no compiled kernel in this process")


@compiled_only
def test_a_kernel_runs_for_its_signature():
    out = np.zeros(3)
    assert _halve.kernel(np.array([2.0, 4.0, 6.0]), out) == 6.0
    assert out.tolist() == [1.0, 2.0, 3.0]


@compiled_only
@pytest.mark.parametrize("case", ["float32", "int64", "strided", "F-order row", "read-only out", "list"])
def test_other_arguments_raise_mismatch_before_the_call(case):
    """numba's dispatcher, not a per-call check: nothing is written, and the function of jit.kernel gives the
    reference's result."""
    a, out = np.array([2.0, 4.0, 6.0]), np.full(3, -1.0)
    if case == "float32":
        a = a.astype(np.float32)
    elif case == "int64":
        a = a.astype(np.int64)
    elif case == "strided":
        a = np.array([2.0, 0.0, 4.0, 0.0, 6.0, 0.0])[::2]
    elif case == "F-order row":
        a = np.asfortranarray(np.array([[2.0, 4.0, 6.0], [7.0, 7.0, 7.0]]))[0]  # a row of a Fortran array
    elif case == "read-only out":
        out.flags.writeable = False
    else:
        a = [2.0, 4.0, 6.0]
    with pytest.raises(jit.Mismatch, match="^_halve: No matching definition for argument type") as raised:
        _halve.kernel(a, out)
    assert "\n" not in str(raised.value)  # one line
    assert out.tolist() == [-1.0] * 3  # untouched
    if case != "read-only out":
        assert _halve(a, out) == 6.0 and out.tolist() == [1.0, 2.0, 3.0]


@compiled_only
def test_an_error_inside_a_kernel_is_not_a_mismatch():
    """A TypeError raised by the kernel's code propagates as it is: the caller never mistakes it for
    arguments the kernel does not take (and never silently runs the reference instead)."""
    with pytest.raises(TypeError, match="a NaN inside the kernel") as raised:
        _halve(np.array([1.0, np.nan]), np.zeros(2))
    assert not isinstance(raised.value, jit.Mismatch)


def test_without_the_kernels_the_caller_runs_its_reference():
    with jit.disabled():
        assert jit.kernel_of(_halve) is None
        out = np.zeros(2)
        assert np.isnan(_halve(np.array([1.0, np.nan]), out))  # the reference's NaN, not the kernel's error
        assert out[0] == 0.5


@compiled_only
@pytest.mark.parametrize("overrides", [["controller=paper"], ["controller=qp"], ["controller=evade"],
                                       ["estimator.depth=plane"], ["robot=camera"], ["features=points"],
                                       ["controller=qp", "sensing=depth", "scenario.duration_s=6"]],
                         ids=" ".join)
def test_the_case_studies_call_every_kernel_with_its_own_signature_and_its_reference_agrees(overrides, checks):
    """At its first calls in the control loop every kernel equals its numpy reference run on the same
    arguments (jit.checking), and no call takes the reference for want of the right arrays (each such call
    costs numba's search of conversions, ~70 µs): the evade controller once handed the constraint kernel a
    column slice of G at every step with environment rows."""
    import vsrun

    jit.mismatches(reset=True)
    with jit.checking(limit=CHECKED_CALLS) as found:
        for case in ("case1", "case2"):
            vsrun.run_episode(vsrun.compose_spec(case, [*overrides, "record=off"]))
    assert jit.mismatches() == {}
    assert {name: c["problems"] for name, c in found.items() if c["problems"]} == {}
    for name, c in found.items():
        checks[name] = checks.get(name, 0) + c["calls"]


CHECKED_CALLS = 30  # per kernel and case study: the reference costs up to a millisecond a call


@pytest.fixture(scope="module")
def checks():
    """Calls compared per kernel, summed over the case studies of the test above."""
    return {}


@compiled_only
def test_every_kernel_of_the_registry_is_compared_with_its_reference(checks):
    """The registry, not a list: every kernel vsrun defines (jit.kernels(), from jit.kernel_modules()) was
    compared with its reference at its call sites by the case studies above, so a new kernel is tested as
    soon as the control loop calls it."""
    if not checks:
        pytest.skip("runs after the case studies of the test above")
    jit._import_kernel_modules()
    names = {k.py_func.__qualname__ for k in jit.kernels() if k.py_func.__module__.startswith("vsrun.")}
    assert names <= set(checks), names - set(checks)


@compiled_only
def test_a_mismatch_on_the_first_call_too():
    """Before its first call a kernel is a stand-in that loads it; the loaded dispatcher raises the same."""
    stand_in = jit._Kernel(_halve.py_func, ("float64(float64[::1], float64[::1])",))
    with pytest.raises(jit.Mismatch):
        stand_in(np.zeros(3, dtype=np.float32), np.zeros(3))


def _strided(a: np.ndarray) -> np.ndarray:
    """``a``'s values in an array of another layout (every other element of a bigger one)."""
    big = np.zeros((2 * a.shape[0], *a.shape[1:]))
    big[::2] = a
    return big[::2]


def test_call_sites_give_the_reference_for_arrays_their_kernels_do_not_take():
    """Public functions with kernels, called with strided or float32 arrays: the numpy result (the same as
    with VSRUN_JIT=0), never an error or a wrong value."""
    from vsrun.control.barriers import BarrierParams, joint_bounds
    from vsrun.control.pinv import DampedPinv
    from vsrun.control.tasks import feature_command
    from vsrun.safety.distance import PairDistances, pair_distances
    from vsrun.safety.proximity import ProximityParams, proximities
    from vsrun.vision.camera import PinholeCamera
    from vsrun.vision.features import get_feature_set

    rng = np.random.default_rng(4)
    ends, radii = rng.normal(size=(5, 2, 3)), np.full(5, 0.05)
    centres, q = rng.normal(size=(2, 3)) + 1.0, rng.normal(size=7)
    A, b = rng.normal(size=(4, 7)), rng.normal(size=4)
    d = np.array([0.2, 0.04, 0.5])
    camera = PinholeCamera(fx=600.0, fy=600.0, cx=320.0, cy=240.0, width=640, height=480)
    xy = np.array([[0.1, 0.05], [-0.1, 0.06], [-0.09, -0.05], [0.11, -0.04]])
    depths = np.array([0.4, 0.41, 0.42, 0.4])
    fs = get_feature_set("s")

    def calls(convert):
        lb, ub, out, nu1, within = np.empty(7), np.empty(7), np.empty(6), np.empty(3), np.empty(3, dtype=bool)
        pairs = pair_distances(convert(ends), radii, convert(centres), np.full(2, 0.1), PairDistances.allocate(2, 5))
        joint_bounds(convert(q), -np.ones(7), np.ones(7), np.ones(7), BarrierParams(), lb, ub)
        nus = proximities(convert(d), ProximityParams(), ProximityParams(rho1=0.2, rho2=0.03), 0.3, nu1, within)
        value = fs.evaluate_into(convert(xy), depths, fs.allocate(4))
        return (pairs.surface, pairs.normal, lb, ub, np.array(nus), nu1, within,
                feature_command(convert(b[:4].repeat(2)[:6]), b.repeat(2)[:6], b.repeat(2)[:6], np.ones(6), out=out),
                DampedPinv().solve(convert(A), b), np.array(camera.fov_margin_px(convert(xy))), value.s, value.L)

    for convert in (_strided, lambda a: a.astype(np.float32)):
        with jit.disabled():
            reference = calls(convert)
        jit.mismatches(reset=True)
        for got, want in zip(calls(convert), reference, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        if jit.ENABLED:  # these went through the fallback (the others take any layout, or convert first)
            assert {"_pair_distances", "_joint_bounds", "_proximities", "_moment_features"} <= set(jit.mismatches())


# --- jit.bind: a call site whose arguments keep their types calls what its first call ran, directly

@compiled_only
def test_a_binding_calls_the_dispatcher_after_its_first_call_and_follows_the_modes():
    a, out = np.array([2.0, 4.0, 6.0]), np.zeros(3)
    bound = jit.bind(_halve)
    assert bound.call(a, out) == 6.0 and out.tolist() == [1.0, 2.0, 3.0]
    assert bound.call is _halve.kernel.dispatcher  # no Python frame of vsrun's from now on
    with jit.disabled():
        assert np.isnan(bound.call(np.array([1.0, np.nan]), np.zeros(2)))  # the reference: no kernel error on a NaN
        assert bound.call is _halve_numpy
    with jit.checking() as found:
        bound.call(a, out)
    assert found["_halve"]["calls"] == 1 and found["_halve"]["problems"] == []
    bound.call(a, out)
    assert bound.call is _halve.kernel.dispatcher


@compiled_only
def test_a_binding_whose_first_arguments_the_kernel_refuses_takes_the_reference():
    jit.mismatches(reset=True)
    bound = jit.bind(_halve)
    strided = np.array([2.0, 0.0, 4.0, 0.0, 6.0, 0.0])[::2]
    out = np.zeros(3)
    assert bound.call(strided, out) == 6.0 and bound.call is _halve_numpy
    assert jit.mismatches() == {"_halve": 1}  # counted once, at the first call
    assert bound.call(strided, out) == 6.0 and jit.mismatches() == {"_halve": 1}


def test_a_binding_survives_pickling_and_decides_again():
    import pickle

    from vsrun.vision.camera import PinholeCamera

    camera = PinholeCamera(fx=600.0, fy=600.0, cx=320.0, cy=240.0, width=640, height=480)
    T = np.eye(4)
    P = np.array([[0.1, 0.0, 1.0], [0.0, 0.1, 1.0], [-0.1, 0.0, 1.0]])
    xy, Z = np.empty((3, 2)), np.empty(3)
    want = camera.view_into(T, P, xy, Z)
    copy = pickle.loads(pickle.dumps(camera))
    assert copy.view_into(T, P, np.empty((3, 2)), np.empty(3)) == want
