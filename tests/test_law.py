import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vsrun.control.law import (
    NEGLIGIBLE_NU,
    ControllerParams,
    Gains,
    SafeServoController,
    TaskInput,
    negligible_beyond,
    null_space_projector,
)
from vsrun.control.pinv import DampedPinv
from vsrun.errors import ConfigError
from vsrun.safety.proximity import ProximityParams, nu
from vsrun.safety.repulsion import RepulsionParams

NQ, N, K = 7, 6, 3


def make_input(rng, distance):
    s = rng.normal(size=N)
    s_des = rng.normal(size=N)
    L = rng.normal(size=(N, 6))
    D = rng.normal(size=3)
    return TaskInput(
        s=s, s_des=s_des, s_des_dot=np.zeros(N), s1=s[:K], s1_des=s_des[:K], s1_des_dot=np.zeros(K),
        L_hat=L, L1_hat=L[:K], J=rng.normal(size=(6, NQ)), q=rng.normal(size=NQ),
        distances=np.array([distance]), D=(D / np.linalg.norm(D))[None], J_P=rng.normal(size=(1, 3, NQ)),
        obstacle_velocity=np.zeros((1, 3)),
    )


def literal_eq24(x, params):
    """Eq. (24) exactly as printed, with plain pseudo-inverses."""
    ctl = SafeServoController(params, N, K, partitioned=True)
    out = ctl.compute(x)
    nu2 = out.nu2
    g = params.gains
    A = x.L_hat @ x.J
    A1, A2 = x.L1_hat @ x.J, x.L_hat[K:] @ x.J
    s1c = x.s1_des_dot + g.gamma1 * (x.s1_des - x.s1)
    s2c = x.s_des_dot[K:] + g.gamma2 * (x.s_des[K:] - x.s[K:])
    A1p = np.linalg.pinv(A1)
    rhs = np.concatenate([s1c, (1 - nu2) * s2c + nu2 * A2 @ A1p @ s1c])
    Nproj = np.eye(NQ) - A1p @ A1
    n1 = out.nu1
    V = n1 * params.repulsion.v_max * x.D[0]
    return np.linalg.pinv(A) @ rhs + nu2 * Nproj @ (x.J_P[0].T @ V), out


@settings(max_examples=40)
@given(st.integers(0, 10_000), st.floats(0.0, 0.6))
def test_blend_equals_literal_eq24(seed, distance):
    rng = np.random.default_rng(seed)
    x = make_input(rng, distance)
    for A in (x.L_hat @ x.J, x.L1_hat @ x.J):  # away from the damped region, where eq. (24) is exact
        assume(np.linalg.svd(A, compute_uv=False).min() > 0.1)
    params = ControllerParams(gains=Gains(2.0, 4.0))
    expected, out = literal_eq24(x, params)
    np.testing.assert_allclose(out.qd, expected, rtol=1e-7, atol=1e-9)


def test_reduces_to_eq27_far_and_eq28_near():
    rng = np.random.default_rng(3)
    params = ControllerParams()
    far = make_input(rng, 10.0)
    out = SafeServoController(params, N, K, True).compute(far)
    A = far.L_hat @ far.J
    eq27 = np.linalg.pinv(A) @ (3.0 * (far.s_des - far.s))
    assert out.nu2 < 1e-12
    np.testing.assert_allclose(out.qd, eq27, atol=1e-9)

    near = make_input(rng, -1.0)  # penetration: ν1 = ν2 = 1 to machine precision
    out = SafeServoController(params, N, K, True).compute(near)
    A1 = near.L1_hat @ near.J
    A1p = np.linalg.pinv(A1)
    q_rep = near.J_P[0].T @ (out.nu1 * 5.0 * near.D[0])
    eq28 = A1p @ (3.0 * (near.s1_des - near.s1)) + (np.eye(NQ) - A1p @ A1) @ q_rep
    assert out.nu2 == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(out.qd, eq28, atol=1e-8)


@given(st.integers(0, 10_000))
def test_projector_identities(seed):
    rng = np.random.default_rng(seed)
    A1 = rng.normal(size=(K, NQ))
    Nproj = null_space_projector(A1, DampedPinv())
    np.testing.assert_allclose(Nproj @ Nproj, Nproj, atol=1e-10)  # idempotent
    np.testing.assert_allclose(A1 @ Nproj, 0.0, atol=1e-10)  # (L̂1 J) N = 0
    np.testing.assert_allclose(Nproj, Nproj.T, atol=1e-10)


def test_kept_task_unaffected_by_repulsion_when_relaxed():
    rng = np.random.default_rng(5)
    x = make_input(rng, -1.0)
    x.s1_des[:] = x.s1  # no kept error: the kept task must see no motion at all
    out = SafeServoController(ControllerParams(), N, K, True).compute(x)
    np.testing.assert_allclose((x.L1_hat @ x.J) @ out.qd, 0.0, atol=1e-9)
    assert np.linalg.norm(out.qd) > 1e-3


def test_baselines():
    rng = np.random.default_rng(7)
    x = make_input(rng, 0.0)
    A = x.L_hat @ x.J
    ibvs = np.linalg.pinv(A) @ (3.0 * (x.s_des - x.s))
    out = SafeServoController(ControllerParams(kind="ibvs"), N, K, True).compute(x)
    np.testing.assert_allclose(out.qd, ibvs, atol=1e-9)
    out = SafeServoController(ControllerParams(kind="additive"), N, K, True).compute(x)
    q_rep = x.J_P[0].T @ (out.nu1 * 5.0 * x.D[0])
    np.testing.assert_allclose(out.qd, ibvs + q_rep, atol=1e-9)
    ctl = SafeServoController(ControllerParams(kind="abandon"), N, K, True)
    out = ctl.compute(x)
    assert not out.visual_task_active
    np.testing.assert_allclose(out.qd, q_rep, atol=1e-9)
    x.distances[:] = 0.2  # ν2 ≈ 0.5 < threshold but above half of it: still abandoned (hysteresis)
    assert not ctl.compute(x).visual_task_active
    x.distances[:] = 1.0
    assert ctl.compute(x).visual_task_active


def test_posture_term_stays_in_null_space_of_visual_task():
    rng = np.random.default_rng(11)
    x = make_input(rng, 10.0)
    x.s_des[:] = x.s
    params = ControllerParams(posture_gain=1.0)
    out = SafeServoController(params, N, K, True, q_posture=np.zeros(NQ)).compute(x)
    assert np.linalg.norm(out.qd) > 1e-3
    np.testing.assert_allclose((x.L_hat @ x.J) @ out.qd, 0.0, atol=1e-9)


def test_points_set_uses_gamma2_on_full_task():
    rng = np.random.default_rng(2)
    x = make_input(rng, 10.0)
    out = SafeServoController(ControllerParams(gains=Gains(1.0, 2.0)), N, K, partitioned=False).compute(x)
    A = x.L_hat @ x.J
    np.testing.assert_allclose(out.qd, np.linalg.pinv(A) @ (2.0 * (x.s_des - x.s)), atol=1e-9)


@pytest.mark.parametrize("kw", [dict(kind="nope"), dict(abandon_threshold=1.5), dict(posture_gain=-1.0)])
def test_bad_params(kw):
    with pytest.raises(ConfigError):
        ControllerParams(**kw)


def test_bad_gain():
    with pytest.raises(ConfigError, match="gains.gamma1"):
        Gains(gamma1=-1.0)


def test_nu2_default_is_wider_than_nu1():
    p = ControllerParams()
    assert p.nu2.rho1 >= p.nu1.rho1 and p.nu2.rho2 > p.nu1.rho2
    assert isinstance(p.nu2, ProximityParams)


def test_anticipation_shortens_distance_of_approaching_obstacles_only():
    ctl = SafeServoController(ControllerParams(anticipation_s=0.5), N, K, True)
    d = np.array([0.3, 0.3])
    D = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    v = np.array([[0.4, 0.0, 0.0], [-0.4, 0.0, 0.0]])  # first closes in, second moves away
    np.testing.assert_allclose(ctl.effective_distances(d, D, v), [0.1, 0.3])
    plain = SafeServoController(ControllerParams(), N, K, True)
    assert ctl.relaxation(ctl.effective_distances(d, D, v)) > plain.relaxation(plain.effective_distances(d, D, v))
    assert plain.relaxation(plain.effective_distances(np.array([]), D[:0], v[:0])) == 0.0
    with pytest.raises(ConfigError, match="anticipation_s"):
        ControllerParams(anticipation_s=-1.0)


def test_joint_limit_avoidance_pushes_away_inside_the_band_only():
    lo, hi = -np.ones(NQ), np.ones(NQ)
    ctl = SafeServoController(ControllerParams(joint_limit_gain=2.0, joint_limit_band=0.2), N, K, True,
                              q_limits=(lo, hi))
    q = np.zeros(NQ)
    q[0], q[1], q[2] = -0.9, 0.95, 0.5  # 0.1 above the lower limit, 0.05 below the upper one, far
    v = ctl.joint_limit_velocity(q)
    np.testing.assert_allclose(v[:3], [1.0, -1.5, 0.0])
    assert not v[3:].any()
    off = SafeServoController(ControllerParams(), N, K, True, q_limits=(lo, hi))
    assert not off.joint_limit_velocity(q).any()


@pytest.mark.parametrize("distance", [10.0, -1.0])
def test_joint_limit_avoidance_never_disturbs_the_active_task(distance):
    rng = np.random.default_rng(13)
    x = make_input(rng, distance)
    x.s_des[:] = x.s  # no task error and (far) no repulsion: any motion is the avoidance
    x.q[:] = 0.0
    x.q[0] = 0.95
    params = ControllerParams(joint_limit_gain=1.0, joint_limit_band=0.2, repulsion=RepulsionParams(v_max=0.0))
    lo, hi = -np.ones(NQ), np.ones(NQ)
    out = SafeServoController(params, N, K, True, q_limits=(lo, hi)).compute(x)
    assert np.linalg.norm(out.qd) > 1e-3 and out.qd[0] < 0.0  # moves joint 1 away from its upper limit
    task = x.L_hat @ x.J if distance > 1.0 else x.L1_hat @ x.J  # full task far, kept task when relaxed
    np.testing.assert_allclose(task @ out.qd, 0.0, atol=1e-9)


def test_fov_guard_brings_the_full_task_back_near_the_border():
    rng = np.random.default_rng(17)
    x = make_input(rng, -1.0)  # obstacle on the robot: ν2 = 1
    guarded = ControllerParams(fov_guard_px=40.0)
    x.fov_margin_px = 10.0
    assert SafeServoController(guarded, N, K, True).compute(x).nu2 == pytest.approx(0.25)
    x.fov_margin_px = 0.0  # at the border: the full task of eq. (27) (plus nothing relaxed)
    out = SafeServoController(guarded, N, K, True).compute(x)
    A = x.L_hat @ x.J
    np.testing.assert_allclose(out.qd, np.linalg.pinv(A) @ (3.0 * (x.s_des - x.s)), atol=1e-9)
    x.fov_margin_px = 100.0
    assert SafeServoController(guarded, N, K, True).compute(x).nu2 == pytest.approx(1.0)


@pytest.mark.parametrize("p", [ProximityParams(), ProximityParams(0.35, 0.1, 3.0), ProximityParams(form="printed")])
def test_negligible_beyond_is_where_nu_drops_below_the_threshold(p):
    d = negligible_beyond(p)
    assert nu(d, p) == pytest.approx(NEGLIGIBLE_NU, rel=1e-6)
    assert nu(0.99 * d, p) > NEGLIGIBLE_NU > nu(1.01 * d, p)
    assert negligible_beyond(ProximityParams(rho1=2.5, form="printed")) == np.inf  # ν grows with d there


def test_far_obstacles_are_not_repelled_and_ibvs_repels_none():
    ctl = SafeServoController(ControllerParams(), N, K, True)
    reach = negligible_beyond(ControllerParams().nu1)
    np.testing.assert_array_equal(ctl.repels(np.array([0.0, reach - 1e-6, reach, 10.0])), [True, True, False, False])
    assert not SafeServoController(ControllerParams(kind="ibvs"), N, K, True).repels(np.zeros(2)).any()
