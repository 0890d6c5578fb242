import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vsrun import jit
from vsrun.errors import ConfigError
from vsrun.safety.proximity import ProximityParams, nu


@pytest.mark.parametrize("rho1,rho2", [(0.3, 0.05), (0.25, 0.1)])
def test_notes_reading_limits(rho1, rho2):
    p = ProximityParams(rho1=rho1, rho2=rho2, alpha=7.0)
    assert nu(rho2, p) == pytest.approx(0.9991, abs=1e-4)
    assert nu(rho1, p) == pytest.approx(0.0009, abs=1e-4)
    assert nu((rho1 + rho2) / 2, p) == pytest.approx(0.5)
    assert nu(0.0, p) > 0.999
    assert nu(math.inf, p) == 0.0
    assert nu(-1.0, p) == pytest.approx(1.0)


def test_printed_form_stays_near_half():
    # The literal eq. (20) does not reach 0 or 1 over [rho2, rho1]: why the notes' reading is the default.
    p = ProximityParams(form="printed")
    assert 0.3 < nu(0.3, p) < 0.5 <= nu(0.05, p) < 0.6


@given(st.floats(-1, 2), st.floats(-1, 2))
def test_monotone_decreasing(a, b):
    p = ProximityParams()
    lo, hi = sorted((a, b))
    assert nu(lo, p) >= nu(hi, p)
    assert 0.0 <= nu(hi, p) <= 1.0


@pytest.mark.parametrize("kw", [dict(rho1=0.05, rho2=0.3), dict(rho2=0.0), dict(alpha=-1.0), dict(form="x")])
def test_bad_params(kw):
    with pytest.raises(ConfigError):
        ProximityParams(**kw)


@pytest.mark.parametrize("form", ["notes", "printed"])
def test_proximities_kernel_equals_reference(form):
    import numpy as np

    from vsrun.safety import proximity
    from vsrun.safety.proximity import proximities, proximities_numpy

    if jit.kernel_of(proximity._proximities) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    p1, p2 = ProximityParams(form=form), ProximityParams(rho1=0.4, rho2=0.1, alpha=5.0, form=form)
    rng = np.random.default_rng(2)
    for M in (0, 1, 2, 5):
        d = rng.uniform(-0.1, 0.6, M)
        if M == 5:
            d[2] = math.inf
        got_nu1, got_within = np.zeros(M), np.zeros(M, dtype=bool)
        ref_nu1, ref_within = np.zeros(M), np.zeros(M, dtype=bool)
        got = proximities(d, p1, p2, 0.35, got_nu1, got_within)
        ref = proximities_numpy(d, p1, p2, 0.35, ref_nu1, ref_within)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(got_nu1, ref_nu1, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(got_within, ref_within)
        np.testing.assert_array_equal(ref_nu1, [nu(x, p1) for x in d])
        assert ref == ((nu(d.min(), p2), max(ref_nu1)) if M else (0.0, 0.0))
