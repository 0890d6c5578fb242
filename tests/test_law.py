import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vsrun.control.controllers import controller_class, controller_names
from vsrun.control.controllers.base import ControllerContext, make_controller
from vsrun.control.params import NEGLIGIBLE_NU, ControllerParams, Gains, negligible_beyond
from vsrun.control.pinv import DampedPinv
from vsrun.control.solvers.blended import null_space_projector
from vsrun.control.state import StepState
from vsrun.errors import ConfigError
from vsrun.safety.proximity import ProximityParams, nu
from vsrun.safety.repulsion import RepulsionParams
from vsrun.vision.camera import PinholeCamera

NQ, N, K = 7, 6, 3


class FixedRobot:
    """One capsule whose closest-point Jacobian is a given matrix (the laws only read J_P through it)."""

    capsule_radii = np.array([0.05])
    capsule_link = np.array([1])
    nq = NQ

    def __init__(self, J_P):
        self.J_P = J_P

    def point_jacobian(self, k, p, out=None):
        out[:] = self.J_P
        return out


def make_input(rng, distance):
    s = rng.normal(size=N)
    s_des = rng.normal(size=N)
    L = rng.normal(size=(N, 6))
    D = rng.normal(size=3)
    x = StepState(FixedRobot(rng.normal(size=(3, NQ))), 1, 0.01)
    x.s, x.s_des, x.s_des_dot = s, s_des, np.zeros(N)
    x.s1, x.s1_des, x.s1_des_dot = s[:K], s_des[:K], np.zeros(K)
    x.L_hat, x.L1_hat = L, L[:K]
    x.J[:] = rng.normal(size=(6, NQ))
    x.q[:] = rng.normal(size=NQ)
    x.distances[:] = distance
    x.D[0] = D / np.linalg.norm(D)
    return x


def controller(params, partitioned=True, q_posture=None, q_limits=None):
    lo, hi = q_limits if q_limits is not None else (np.full(NQ, -10.0), np.full(NQ, 10.0))
    return make_controller(params, ControllerContext(
        n_features=N, n_kept=K, partitioned=partitioned,
        q_posture=np.zeros(NQ) if q_posture is None else q_posture, q_min=lo, q_max=hi, qd_max=np.full(NQ, 2.0),
        dt=0.01, camera=PinholeCamera.from_fovy(45.0, 640, 480)))


def compute(ctl, x):
    ctl.prepare(x)
    return ctl.compute(x)


class Law:
    """A controller built from the registry, called as the episode does (prepare, then compute)."""

    def __init__(self, params, n, k, partitioned, q_posture=None, q_limits=None):
        self.ctl = controller(params, partitioned, q_posture, q_limits)

    def compute(self, x):
        return compute(self.ctl, x)




def nu_eq20(d: float, p: ProximityParams) -> float:
    """ν of eq. (20) in vsrun's reading (docs/derivations.md), written out here, independent of
    vsrun.safety.proximity: 1 / (1 + exp(α (2 (d − ρ2)/(ρ1 − ρ2) − 1)))."""
    return 1.0 / (1.0 + np.exp(p.alpha * (2.0 * (d - p.rho2) / (p.rho1 - p.rho2) - 1.0)))


def test_independent_nu_has_the_documented_values():
    """ν(ρ2) = 0.9991 and ν(ρ1) = 0.0009 for α = 7, with either parameter set of the paper."""
    for p in (ProximityParams(rho1=0.3, rho2=0.05), ProximityParams(rho1=0.25, rho2=0.1)):
        assert nu_eq20(p.rho2, p) == pytest.approx(0.9991, abs=5e-5)
        assert nu_eq20(p.rho1, p) == pytest.approx(0.0009, abs=5e-5)
        assert nu_eq20((p.rho1 + p.rho2) / 2, p) == pytest.approx(0.5, abs=1e-12)


def literal_eq24(x, params):
    """Eq. (24) exactly as printed, with plain pseudo-inverses, and ν of eq. (20) from its formula."""
    d = float(x.distances[0])
    nu1, nu2 = nu_eq20(d, params.nu1), nu_eq20(d, params.nu2)
    g = params.gains
    A = x.L_hat @ x.J
    A1, A2 = x.L1_hat @ x.J, x.L_hat[K:] @ x.J
    s1c = x.s1_des_dot + g.gamma1 * (x.s1_des - x.s1)
    s2c = x.s_des_dot[K:] + g.gamma2 * (x.s_des[K:] - x.s[K:])
    A1p = np.linalg.pinv(A1)
    rhs = np.concatenate([s1c, (1 - nu2) * s2c + nu2 * A2 @ A1p @ s1c])
    Nproj = np.eye(NQ) - A1p @ A1
    V = nu1 * params.repulsion.v_max * x.D[0]
    return np.linalg.pinv(A) @ rhs + nu2 * Nproj @ (x.robot.J_P.T @ V)


@settings(max_examples=40)
@given(st.integers(0, 10_000), st.floats(0.0, 0.6))
def test_blend_equals_literal_eq24(seed, distance):
    rng = np.random.default_rng(seed)
    x = make_input(rng, distance)
    for A in (x.L_hat @ x.J, x.L1_hat @ x.J):  # away from the damped region, where eq. (24) is exact
        assume(np.linalg.svd(A, compute_uv=False).min() > 0.1)
    params = ControllerParams(gains=Gains(2.0, 4.0))
    expected = literal_eq24(x, params)
    out = Law(params, N, K, True).compute(x)
    np.testing.assert_allclose(out.qd, expected, rtol=1e-7, atol=1e-9)


def test_reduces_to_eq27_far_and_eq28_near():
    rng = np.random.default_rng(3)
    params = ControllerParams()
    far = make_input(rng, 10.0)
    out = Law(params, N, K, True).compute(far)
    A = far.L_hat @ far.J
    eq27 = np.linalg.pinv(A) @ (3.0 * (far.s_des - far.s))
    assert out.nu2 < 1e-12
    np.testing.assert_allclose(out.qd, eq27, atol=1e-9)

    near = make_input(rng, -1.0)  # penetration: ν1 = ν2 = 1 to machine precision
    out = Law(params, N, K, True).compute(near)
    A1 = near.L1_hat @ near.J
    A1p = np.linalg.pinv(A1)
    q_rep = near.robot.J_P.T @ (nu(-1.0, params.nu1) * 5.0 * near.D[0])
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
    out = Law(ControllerParams(), N, K, True).compute(x)
    np.testing.assert_allclose((x.L1_hat @ x.J) @ out.qd, 0.0, atol=1e-9)
    assert np.linalg.norm(out.qd) > 1e-3


def test_baselines():
    rng = np.random.default_rng(7)
    x = make_input(rng, 0.0)
    A = x.L_hat @ x.J
    ibvs = np.linalg.pinv(A) @ (3.0 * (x.s_des - x.s))
    out = Law(ControllerParams(kind="ibvs"), N, K, True).compute(x)
    np.testing.assert_allclose(out.qd, ibvs, atol=1e-9)
    out = Law(ControllerParams(kind="additive"), N, K, True).compute(x)
    q_rep = x.robot.J_P.T @ (nu(0.0, ControllerParams().nu1) * 5.0 * x.D[0])
    np.testing.assert_allclose(out.qd, ibvs + q_rep, atol=1e-9)
    ctl = Law(ControllerParams(kind="abandon"), N, K, True)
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
    out = Law(params, N, K, True, q_posture=np.zeros(NQ)).compute(x)
    assert np.linalg.norm(out.qd) > 1e-3
    np.testing.assert_allclose((x.L_hat @ x.J) @ out.qd, 0.0, atol=1e-9)


def test_points_set_uses_gamma2_on_full_task():
    rng = np.random.default_rng(2)
    x = make_input(rng, 10.0)
    out = Law(ControllerParams(gains=Gains(1.0, 2.0)), N, K, partitioned=False).compute(x)
    A = x.L_hat @ x.J
    np.testing.assert_allclose(out.qd, np.linalg.pinv(A) @ (2.0 * (x.s_des - x.s)), atol=1e-9)


@pytest.mark.parametrize("kw", [dict(abandon_threshold=1.5), dict(posture_gain=-1.0)])
def test_bad_params(kw):
    with pytest.raises(ConfigError):
        ControllerParams(**kw)


def test_an_unknown_kind_is_refused_by_the_registry_naming_the_key():
    with pytest.raises(ConfigError, match=r"controller\.kind: unknown controller 'nope' \(valid: .*paper"):
        controller_class("nope")


def test_bad_gain():
    with pytest.raises(ConfigError, match="gains.gamma1"):
        Gains(gamma1=-1.0)


def test_nu2_default_is_wider_than_nu1():
    p = ControllerParams()
    assert p.nu2.rho1 >= p.nu1.rho1 and p.nu2.rho2 > p.nu1.rho2
    assert isinstance(p.nu2, ProximityParams)


def test_anticipation_shortens_distance_of_approaching_obstacles_only():
    ctl = controller(ControllerParams(anticipation_s=0.5))
    x = StepState(FixedRobot(np.zeros((3, NQ))), 2, 0.01)
    x.distances[:] = 0.3
    x.D[:] = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    x.obstacle_velocity[:] = [[0.4, 0.0, 0.0], [-0.4, 0.0, 0.0]]  # first closes in, second moves away
    np.testing.assert_allclose(ctl.effective_distances(x), [0.1, 0.3])
    assert ctl.prepare(x).nu2 == pytest.approx(nu(0.1, ControllerParams().nu2))
    assert controller(ControllerParams()).prepare(x).nu2 == pytest.approx(nu(0.3, ControllerParams().nu2))
    assert controller(ControllerParams()).prepare(StepState(FixedRobot(np.zeros((3, NQ))), 0, 0.01)).nu2 == 0.0
    with pytest.raises(ConfigError, match="anticipation_s"):
        ControllerParams(anticipation_s=-1.0)


def test_joint_limit_avoidance_pushes_away_inside_the_band_only():
    lo, hi = -np.ones(NQ), np.ones(NQ)
    ctl = controller(ControllerParams(joint_limit_gain=2.0, joint_limit_band=0.2), q_limits=(lo, hi))
    x = make_input(np.random.default_rng(0), 1.0)
    x.q[:] = 0.0
    x.q[0], x.q[1], x.q[2] = -0.9, 0.95, 0.5  # 0.1 above the lower limit, 0.05 below the upper one, far
    v = ctl.law.tasks.joint_limits.command(x)
    np.testing.assert_allclose(v[:3], [1.0, -1.5, 0.0])
    assert not v[3:].any()
    off = controller(ControllerParams(), q_limits=(lo, hi))
    assert not off.law.tasks.joint_limits.command(x).any()


@pytest.mark.parametrize("distance", [10.0, -1.0])
def test_joint_limit_avoidance_never_disturbs_the_active_task(distance):
    rng = np.random.default_rng(13)
    x = make_input(rng, distance)
    x.s_des[:] = x.s  # no task error and (far) no repulsion: any motion is the avoidance
    x.q[:] = 0.0
    x.q[0] = 0.95
    params = ControllerParams(joint_limit_gain=1.0, joint_limit_band=0.2, repulsion=RepulsionParams(v_max=0.0))
    lo, hi = -np.ones(NQ), np.ones(NQ)
    out = Law(params, N, K, True, q_limits=(lo, hi)).compute(x)
    assert np.linalg.norm(out.qd) > 1e-3 and out.qd[0] < 0.0  # moves joint 1 away from its upper limit
    task = x.L_hat @ x.J if distance > 1.0 else x.L1_hat @ x.J  # full task far, kept task when relaxed
    np.testing.assert_allclose(task @ out.qd, 0.0, atol=1e-9)


def test_fov_guard_brings_the_full_task_back_near_the_border():
    rng = np.random.default_rng(17)
    x = make_input(rng, -1.0)  # obstacle on the robot: ν2 = 1
    guarded = ControllerParams(fov_guard_px=40.0)
    x.fov_margin_px = 10.0
    assert Law(guarded, N, K, True).compute(x).nu2 == pytest.approx(0.25)
    x.fov_margin_px = 0.0  # at the border: the full task of eq. (27) (plus nothing relaxed)
    out = Law(guarded, N, K, True).compute(x)
    A = x.L_hat @ x.J
    np.testing.assert_allclose(out.qd, np.linalg.pinv(A) @ (3.0 * (x.s_des - x.s)), atol=1e-9)
    x.fov_margin_px = 100.0
    assert Law(guarded, N, K, True).compute(x).nu2 == pytest.approx(1.0)


@pytest.mark.parametrize("p", [ProximityParams(), ProximityParams(0.35, 0.1, 3.0), ProximityParams(form="printed")])
def test_negligible_beyond_is_where_nu_drops_below_the_threshold(p):
    d = negligible_beyond(p)
    assert nu(d, p) == pytest.approx(NEGLIGIBLE_NU, rel=1e-6)
    assert nu(0.99 * d, p) > NEGLIGIBLE_NU > nu(1.01 * d, p)
    assert negligible_beyond(ProximityParams(rho1=2.5, form="printed")) == np.inf  # ν grows with d there


def test_far_obstacles_are_not_repelled_and_ibvs_repels_none():
    reach = negligible_beyond(ControllerParams().nu1)
    x = StepState(FixedRobot(np.zeros((3, NQ))), 4, 0.01)
    x.distances[:] = [0.0, reach - 1e-6, reach, 10.0]
    np.testing.assert_array_equal(controller(ControllerParams()).prepare(x).repels, [True, True, False, False])
    assert not controller(ControllerParams(kind="ibvs")).prepare(x).repels.any()


def test_every_controller_is_registered():
    assert {"paper", "ibvs", "abandon", "additive", "extended", "qp", "evade"} <= set(controller_names())
