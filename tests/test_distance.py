from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsrun import jit
from vsrun.robot.camera_robot import CameraRobot
from vsrun.robot.model import capsule_table, load_robot, robot_spec
from vsrun.safety.distance import PairDistances, closest_points, pair_distances, segment_pair_distances
from vsrun.sim.obstacles import HumanArmSpec, ObstacleSpec
from vsrun.sim.scene import CameraMount, SceneSpec, build_scene

OFFSET = (0.0, 0.0, 0.06)
ROBOT = load_robot(OFFSET)
SCENE = build_scene(SceneSpec(camera=CameraMount(offset=OFFSET),
                              obstacles=[ObstacleSpec(0.06, [[0, 0, 0, 1]])]))
DATA = mujoco.MjData(SCENE)
SPHERE = SCENE.geom("obstacle0").id
BODIES = [c.body for c in capsule_table(robot_spec(OFFSET).compile())]
MOCAP = SCENE.body_mocapid[SCENE.body("obstacle0").id]

unit = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7)
point = st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(0.0, 1.3))


@settings(max_examples=60, deadline=None)
@given(unit, point)
def test_distances_match_mujoco_geom_distance(u, center):
    q = (ROBOT.q_min + np.asarray(u) * (ROBOT.q_max - ROBOT.q_min)) * 0.9
    ROBOT.update(q)
    DATA.qpos[:7] = q
    DATA.mocap_pos[MOCAP] = center
    mujoco.mj_forward(SCENE, DATA)
    (prox,) = closest_points(ROBOT, np.array([center]), np.array([0.06]))
    fromto = np.zeros(6)
    mj = [mujoco.mj_geomDistance(SCENE, DATA, SCENE.geom(n).id, SPHERE, 10.0, fromto)
          for n in ROBOT.capsule_names]
    assert np.isclose(prox.distance, min(mj), atol=1e-9)
    assert ROBOT.capsule_names[prox.capsule] in {n for n, v in zip(ROBOT.capsule_names, mj, strict=True)
                                                   if np.isclose(v, min(mj), atol=1e-9)}
    if prox.distance > 1e-6:
        # P is MuJoCo's nearest point on the capsule; D points from O to P; |P - O| = distance + radius
        k = SCENE.geom(ROBOT.capsule_names[prox.capsule]).id
        mujoco.mj_geomDistance(SCENE, DATA, k, SPHERE, 10.0, fromto)
        np.testing.assert_allclose(prox.P, fromto[:3], atol=1e-7)
        np.testing.assert_allclose(prox.D, (prox.P - prox.O) / np.linalg.norm(prox.P - prox.O), atol=1e-9)
        assert np.isclose(np.linalg.norm(prox.P - prox.O), prox.distance + 0.06)
    assert prox.link == ROBOT.capsule_link[prox.capsule]
    assert prox.J_P.shape == (3, 7)


@settings(max_examples=20, deadline=None)
@given(unit, point)
def test_J_P_moves_the_control_point(u, center):
    """J_P q̇ is the velocity of P as a point of the robot body (finite differences of its motion)."""
    q = (ROBOT.q_min + np.asarray(u) * (ROBOT.q_max - ROBOT.q_min)) * 0.9
    ROBOT.update(q)
    (prox,) = closest_points(ROBOT, np.array([center]), np.array([0.06]))
    body = ROBOT.model.getFrameId(BODIES[prox.capsule], pin.BODY)

    def placement() -> pin.SE3:  # RobotModel itself reads only the joint placements
        pin.updateFramePlacements(ROBOT.model, ROBOT.data)
        return ROBOT.data.oMf[body]

    p_local = placement().actInv(prox.P)
    qd = np.random.default_rng(0).normal(size=7)
    h = 1e-6
    ROBOT.update(q + h * qd)
    p1 = placement().act(p_local)
    ROBOT.update(q - h * qd)
    p2 = placement().act(p_local)
    np.testing.assert_allclose(prox.J_P @ qd, (p1 - p2) / (2 * h), atol=1e-7)


def test_several_obstacles_and_free_camera():
    cam = CameraRobot()
    cam.update(np.zeros(6))
    centers = np.array([[0.0, 0.0, 0.5], [0.3, 0.0, -0.03]])
    proxs = closest_points(cam, centers, np.array([0.05, 0.05]))
    assert len(proxs) == 2 and all(p.link == 1 for p in proxs)
    assert np.isclose(proxs[0].distance, 0.5 + 0.02 - 0.025 - 0.05)  # above the housing's front end
    assert proxs[1].J_P.shape == (3, 6)
    assert closest_points(cam, np.zeros((0, 3)), np.zeros(0)) == []
    bare = closest_points(cam, centers, np.array([0.05, 0.05]), jacobians=False)
    for b, p in zip(bare, proxs, strict=True):
        assert b.J_P is None and b.distance == p.distance and (b.P == p.P).all()


def test_pair_distances_kernel_equals_numpy():
    """The compiled pair distances (vsrun.jit) against the numpy reference, including centres on an axis."""
    from vsrun.safety import distance as dist
    from vsrun.safety.distance import PairDistances, pair_distances, pair_distances_numpy

    if jit.kernel_of(dist._pair_distances) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(5)
    for trial in range(100):
        K, M = rng.integers(1, 10), rng.integers(1, 4)
        ends = rng.normal(scale=0.3, size=(K, 2, 3))
        capsule_radii, radii = rng.uniform(0.02, 0.08, K), rng.uniform(0.02, 0.1, M)
        centers = rng.normal(scale=0.4, size=(M, 3))
        if trial % 10 == 0:  # a centre on capsule 0's axis: the normal is chosen by the numpy path
            centers[0] = ends[0, 0] + 0.3 * (ends[0, 1] - ends[0, 0])
        if trial % 7 == 0 and K > 1:  # two capsules at the same distance: both paths keep the first
            ends[1], capsule_radii[1] = ends[0], capsule_radii[0]
        if trial % 5 == 0 and K > 1:  # capsule 1 nearer by less than the tie tolerance: still capsule 0
            ends[1], capsule_radii[1] = ends[0], capsule_radii[0] + 0.5 * dist.TIE_M
        got = pair_distances(ends, capsule_radii, centers, radii, out=PairDistances.allocate(M, K))
        ref = pair_distances_numpy(ends, capsule_radii, centers, radii, PairDistances.allocate(M, K))
        for name in ("surface", "normal", "point", "closest_surface", "closest_normal"):
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(got.closest, ref.closest)
        within = got.surface <= got.surface.min(axis=1, keepdims=True) + dist.TIE_M
        np.testing.assert_array_equal(got.closest, [np.flatnonzero(row)[0] for row in within])


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
def test_closest_capsule_of_a_tie_is_the_lower_index_whatever_the_last_bits(compiled):
    """Two capsules meeting at a joint, the obstacle nearest that joint: their distances are equal up to
    rounding, and the closest capsule must not depend on which way the last bits fall (another CPU, the
    compiled path). A real difference above TIE_M still picks the nearer capsule."""
    from vsrun.safety import distance as dist
    from vsrun.safety.distance import PairDistances, pair_distances, pair_distances_numpy

    if compiled and jit.kernel_of(dist._pair_distances) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    run = pair_distances if compiled else pair_distances_numpy
    joint = np.array([0.1, -0.2, 0.5])
    # a bent elbow: capsule 0 ends at the joint, capsule 1 starts there; the obstacle beyond the joint
    ends = np.array([[joint - [0.0, 0.0, 0.2], joint], [joint, joint + [0.2, 0.0, 0.0]]])
    radii = np.array([0.065, 0.065])
    centre = joint + 0.2 * np.array([-1.0, 0.0, 1.0]) / np.sqrt(2.0)
    for ulps in range(-3, 4):  # the second capsule's end moved by a few ulps either way
        moved = ends.copy()
        moved[1, 0] += ulps * np.spacing(joint)
        pairs = run(moved, radii, centre[None], np.array([0.06]), PairDistances.allocate(1, 2))
        assert abs(pairs.surface[0, 0] - pairs.surface[0, 1]) < 1e-15
        assert pairs.closest[0] == 0, ulps
    nearer = ends.copy()
    nearer[1] += 10 * dist.TIE_M * (centre - joint) / np.linalg.norm(centre - joint)
    pairs = run(nearer, radii, centre[None], np.array([0.06]), PairDistances.allocate(1, 2))
    assert pairs.closest[0] == 1


# ---------------------------------------------------------------- capsule obstacles

ARM = HumanArmSpec(shoulder=[0.5, -0.6, 0.9], rest=[0.5, -0.45, 0.45], goal=[0.5, -0.15, 0.65], t_start=0.0)
ARM_SCENE = build_scene(SceneSpec(camera=CameraMount(offset=OFFSET), arms=[ARM]))
ARM_DATA = mujoco.MjData(ARM_SCENE)
FOREARM = ARM_SCENE.geom("arm0_forearm").id
FOREARM_MOCAP = ARM_SCENE.body_mocapid[ARM_SCENE.body("arm0_forearm").id]
direction = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)).filter(
    lambda v: np.linalg.norm(v) > 0.1)


def _segment_pairs(ends, radii, segments, obstacle_radii):
    M, K = len(segments), len(ends)
    out = PairDistances.allocate(M, K)
    return segment_pair_distances(ends, radii, segments, obstacle_radii, out, np.zeros((M, K, 3)),
                                  np.zeros((M, K)))


def test_segment_pair_distances_kernel_equals_numpy_to_the_bit():
    """The compiled segment distances against the numpy path, every output to the bit (the oracle's arm reaches
    run through either): spheres, parallel axes, axes that meet (left to the numpy path) and ties."""
    from vsrun.safety import distance as dist
    from vsrun.safety.distance import segment_pair_distances_numpy

    if jit.kernel_of(dist._segment_pair_distances) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(6)
    for trial in range(200):
        K, M = int(rng.integers(1, 10)), int(rng.integers(1, 9))
        ends = rng.normal(scale=0.3, size=(K, 2, 3))
        segments = rng.normal(scale=0.4, size=(M, 2, 3))
        capsule_radii, radii = rng.uniform(0.02, 0.08, K), rng.uniform(0.0, 0.1, M)
        if trial % 3 == 0:  # spheres: axes of zero length
            segments[:, 1] = segments[:, 0]
        if trial % 5 == 0:  # an axis parallel to capsule 0's
            segments[0] = ends[0] + [0.2, 0.0, 0.1]
        if trial % 11 == 0:  # an axis through capsule 0's: the numpy path picks the normal
            segments[0] = [ends[0, 0] + 0.5 * (ends[0, 1] - ends[0, 0]) - [0.1, 0.1, 0.0],
                           ends[0, 0] + 0.5 * (ends[0, 1] - ends[0, 0]) + [0.1, 0.1, 0.0]]
        if trial % 7 == 0 and K > 1:  # two capsules at the same distance: both keep the first
            ends[1], capsule_radii[1] = ends[0], capsule_radii[0]
        outputs = []
        for run in (segment_pair_distances, segment_pair_distances_numpy):
            out, point, param = PairDistances.allocate(M, K), np.zeros((M, K, 3)), np.zeros((M, K))
            run(ends, capsule_radii, segments, radii, out, point, param)
            outputs.append((out.surface, out.normal, out.point, out.closest, out.closest_surface, out.closest_normal,
                            point, param))
        for got, want in zip(*outputs, strict=True):
            np.testing.assert_array_equal(got, want)


@settings(max_examples=60, deadline=None)
@given(unit, point, direction)
def test_capsule_distances_match_mujoco_geom_distance(u, center, axis):
    """A capsule obstacle (the arm's forearm geom, any pose) against every link: MuJoCo's own distance."""
    q = (ROBOT.q_min + np.asarray(u) * (ROBOT.q_max - ROBOT.q_min)) * 0.9
    ROBOT.update(q)
    ARM_DATA.qpos[:7] = q
    axis = np.asarray(axis) / np.linalg.norm(axis)
    half = ARM.lengths[1] / 2
    ARM_DATA.mocap_pos[FOREARM_MOCAP] = center
    mujoco.mju_quatZ2Vec(ARM_DATA.mocap_quat[FOREARM_MOCAP], axis)
    mujoco.mj_forward(ARM_SCENE, ARM_DATA)
    segment = np.array([[np.asarray(center) - half * axis, np.asarray(center) + half * axis]])
    pairs = _segment_pairs(ROBOT.capsules(), ROBOT.capsule_radii, segment, np.array([ARM.radii[1]]))
    fromto = np.zeros(6)
    mj = [mujoco.mj_geomDistance(ARM_SCENE, ARM_DATA, ARM_SCENE.geom(n).id, FOREARM, 10.0, fromto)
          for n in ROBOT.capsule_names]
    np.testing.assert_allclose(pairs.surface[0], mj, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(unit, st.lists(point, min_size=1, max_size=3))
def test_points_as_segments_give_the_sphere_distances(u, centers):
    """A sphere is a capsule of zero length: the segment path equals the sphere path."""
    q = (ROBOT.q_min + np.asarray(u) * (ROBOT.q_max - ROBOT.q_min)) * 0.9
    ROBOT.update(q)
    ends, radii = ROBOT.capsules(), ROBOT.capsule_radii
    c = np.array(centers, dtype=float)
    r = np.full(len(c), 0.07)
    sphere = pair_distances(ends, radii, c, r)
    seg = _segment_pairs(ends, radii, np.stack([c, c], axis=1), r)
    np.testing.assert_allclose(seg.surface, sphere.surface, atol=1e-12)
    np.testing.assert_allclose(seg.normal, sphere.normal, atol=1e-9)
    np.testing.assert_allclose(seg.point, sphere.point, atol=1e-12)
    assert (seg.closest == sphere.closest).all()


@settings(max_examples=40, deadline=None)
@given(unit, point, direction)
def test_capsule_distance_gradient_is_the_normal_through_J_P(u, center, axis):
    """d(distance)/dq = Dᵀ J_P (eqs. 21–22) and d(distance)/d(obstacle shift) = −D, by central differences of the
    real motion, at the closest pair of a capsule obstacle."""
    q = (ROBOT.q_min + np.asarray(u) * (ROBOT.q_max - ROBOT.q_min)) * 0.9
    axis = np.asarray(axis) / np.linalg.norm(axis)
    segment = np.array([[np.asarray(center) - 0.1 * axis, np.asarray(center) + 0.1 * axis]])
    r = np.array([0.04])

    def dist(qq, shift=np.zeros(3)):
        ROBOT.update(qq)
        p = _segment_pairs(ROBOT.capsules(), ROBOT.capsule_radii, segment + shift, r)
        return p

    base = dist(q)
    m, k = 0, int(base.closest[0])
    if base.surface[0, k] < 0.0 or np.partition(base.surface[0], 1)[1] - base.surface[0, k] < 1e-3:
        return  # overlapping, or two capsules tied: the minimum is not differentiable there
    J_P = ROBOT.point_jacobian(k, base.point[m, k].copy())
    grad = base.normal[m, k] @ J_P
    h = 1e-6
    for j in range(7):
        e = np.zeros(7)
        e[j] = h
        fd = (dist(q + e).surface[0, k] - dist(q - e).surface[0, k]) / (2 * h)
        assert abs(fd - grad[j]) < 1e-5, (j, fd, grad[j])
    dist(q)
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (dist(q, e).surface[0, k] - dist(q, -e).surface[0, k]) / (2 * h)
        assert abs(fd + base.normal[m, k, j]) < 1e-5
