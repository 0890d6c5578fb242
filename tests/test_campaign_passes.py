"""The pass generator: planned closest approaches (to 1 mm, on the dry-run configuration), seeding
independent of the number of passes, obstacles that leave, coverage of the body and of the directions."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.app.campaign import compose_campaign, make_plan
from vsrun.campaign.passes import draw_pass, generate_passes, segment_distances


@pytest.fixture(scope="module")
def plan():
    # the real dry run of case 1 (ibvs, no obstacle); the reference is not run here
    cfg = compose_campaign("default", ["n=120", "reference=abandon", "controllers=[ibvs]"])
    return make_plan(cfg, [])


def test_closest_approach_is_planned_to_1mm(plan):
    dry = plan.dry
    for p in plan.passes:
        for o in p.obstacles:
            spec = o.spec()
            k = int(np.flatnonzero(np.isclose(dry.t, o.t_close))[0])  # the dry run's configuration then
            axis = dry.capsules[k, o.capsule][None]
            # the obstacle's own trajectory (ObstacleSpec interpolation), densely around the planned time
            times = o.t_close + np.linspace(-2.0, 2.0, 40001)
            centres = np.array([spec.position(t) for t in times[::100]])
            coarse = segment_distances(centres, axis)[:, 0]
            fine_t = times[max(0, 100 * int(coarse.argmin()) - 200): 100 * int(coarse.argmin()) + 200]
            d = segment_distances(np.array([spec.position(t) for t in fine_t]), axis)[:, 0]
            want = o.radius + dry.capsule_radii[o.capsule] + o.gap
            assert abs(d.min() - want) < 1e-3, (p.index, o.capsule_name, d.min(), want)
            assert abs(fine_t[d.argmin()] - o.t_close) < 0.01 + 1e-3 / o.speed


def test_seeded_per_pass(plan):
    dry, params = plan.dry, plan.cfg.generator
    again = draw_pass(plan.cfg.seed, 57, dry, params)
    assert again.row() == plan.passes[57].row()  # pass 57 alone = pass 57 of 120
    other = generate_passes(3, plan.cfg.seed + 1, dry, params)
    assert other[0].row() != plan.passes[0].row()


def test_obstacles_come_from_and_leave_out_of_the_workspace(plan):
    for p in plan.passes:
        for o in p.obstacles:
            w = o.spec().waypoints
            assert np.linalg.norm(w[0, 1:] - o.closest) >= 3.0 - 1e-9
            assert np.linalg.norm(w[-1, 1:] - o.closest) >= 3.0 - 1e-9
            # when the episode ends the obstacle is past its closest point by leave_distance at least
            travelled = np.linalg.norm(o.spec().position(p.duration_s) - o.closest)
            assert travelled >= 0.5 - 1e-6 or p.duration_s >= 14.0
            # at t = 0 it is at least the start clearance away along its path, and clear of the whole robot
            start = o.spec().position(0.0)
            assert np.linalg.norm(start - o.closest) >= 0.4 - 1e-6
            assert np.min(segment_distances(start, plan.dry.capsules[0]) - plan.dry.capsule_radii) - o.radius >= 0.3


def test_coverage(plan):
    passes = plan.passes
    links = {o.capsule_name for p in passes for o in p.obstacles}
    assert {"link1", "link2", "link3", "link4", "link5", "camera_body"} <= links
    gaps = np.array([o.gap for p in passes for o in p.obstacles])
    assert gaps.min() < -0.05 and gaps.max() > 0.35  # aimed at the axis .. beyond rho1 = 0.3
    speeds = np.array([o.speed for p in passes for o in p.obstacles])
    assert speeds.min() < 0.2 and speeds.max() > 0.9
    normals = np.array([o.normal for p in passes for o in p.obstacles])
    assert normals[:, 2].max() > 0.8 and normals[:, 2].min() < -0.8  # passes above and below a link
    assert {p.phase for p in passes} == {"during", "after"}
    assert 5 <= sum(len(p.obstacles) == 2 for p in passes) <= 35
    for p in passes:
        for o in p.obstacles:
            assert abs(o.normal @ o.direction) < 1e-12
            assert o.closest[2] > o.radius  # never inside the floor


def test_an_occlusion_share_crosses_the_line_of_sight_and_leaves_the_other_passes_alone(plan):
    from dataclasses import replace

    dry, params = plan.dry, plan.cfg.generator
    shared = replace(params, occlusion_share=0.5)
    passes = [draw_pass(plan.cfg.seed, i, dry, shared) for i in range(40)]
    occluding = [p for p in passes if p.occluding]
    assert 10 <= len(occluding) <= 30 and all(p.row()["occluding"] for p in occluding)
    for p in passes:
        if not p.occluding:  # the same geometry as without the share
            assert {k: v for k, v in p.row().items() if k != "occluding"} == \
                {k: v for k, v in plan.passes[p.index].row().items() if k != "occluding"}
            continue
        o = p.obstacles[0]
        k = int(np.flatnonzero(np.isclose(dry.t, o.t_close))[0])
        camera, target = dry.sight[k]
        # at its closest approach the centre is on the segment camera-target, between 45 and 80 % of the way
        u = (o.closest - camera) @ (target - camera) / np.sum((target - camera) ** 2)
        assert 0.45 - 1e-9 <= u <= 0.8 + 1e-9
        np.testing.assert_allclose(o.closest, camera + u * (target - camera), atol=1e-9)
        assert abs(o.direction @ (target - camera)) < 1e-6 * np.linalg.norm(target - camera)  # moving across it
    assert not any(p.occluding for p in plan.passes)  # the default share is 0


def test_arm_reaches_are_a_share_aimed_at_the_body_and_the_target(plan):
    """A quarter of the passes are arm reaches (minimum-jerk, peak wrist speed 0.5–2 m/s), both aims present;
    each arm starts clear of the whole robot, at rest, and its wrist arrives at its goal at a dry-run step;
    a reach for the target ends over the target; the recorded dry-run distance is the arm's real one."""
    from vsrun.campaign.arms import arm_dry_min_distance

    arms = [p for p in plan.passes if p.arm is not None]
    assert 15 <= len(arms) <= 45
    assert {p.arm.aim for p in arms} == {"body", "target"}
    assert all(not p.obstacles for p in arms)
    for p in arms:
        a, spec = p.arm, p.arm.spec()
        assert 0.5 <= a.peak_speed <= 2.0 and spec.t_start >= 0.3 - 1e-9
        assert np.any(np.isclose(plan.dry.t, a.t_goal))
        np.testing.assert_allclose(spec.wrist(a.t_goal)[0], a.goal, atol=1e-12)
        np.testing.assert_allclose(spec.wrist(0.0)[0], a.rest)
        for (e0, e1), r in zip(spec.segments(0.0), spec.radii, strict=True):
            pts = e0 + np.linspace(0, 1, 9)[:, None] * (e1 - e0)
            assert (segment_distances(pts, plan.dry.capsules[0]) - plan.dry.capsule_radii - r).min() >= 0.3 - 1e-9
        if a.aim == "target":
            tip = spec.segments(a.t_goal)[2, 1]
            assert np.linalg.norm(tip[:2] - plan.dry.target[:2]) < 0.15 and 0.3 < tip[2] < 0.65
        assert p.duration_s <= 14.0
    p = arms[0]
    assert p.dry_min_distance_m == arm_dry_min_distance(p.arm.spec(), plan.dry)
    assert p.row()["arm_aim"] == p.arm.aim
    assert plan.passes[[q.arm is None for q in plan.passes].index(True)].row()["arm_aim"] is None


def test_arm_points_move_no_faster_than_a_hand_does(plan):
    """No point of an arm outruns a hand: the elbow stays within 1.25 and the hand's tip within 2.5 × the peak
    wrist speed (the hand turns with the forearm). A hint along the hanging arm turned the elbow's plane over,
    at 5–20 × the wrist's speed."""
    arms = [p.arm.spec() for p in plan.passes if p.arm is not None]
    for spec in arms:
        t = np.arange(0.0, spec.t_end + 0.1, 1e-3)
        joints = np.array([spec.joints(x) for x in t])
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=2).max(axis=0) / 1e-3 / spec.peak_speed_mps
        assert speed[1] <= 1.25 and speed[2] <= 1.0 + 1e-6 and speed[3] <= 2.5, speed


def test_sphere_passes_do_not_depend_on_the_arm_share(plan):
    """The arm draws come from their own stream: a pass that is a sphere with arms on is the same pass without."""
    from dataclasses import replace

    dry, params = plan.dry, plan.cfg.generator
    no_arms = replace(params, arm_share=0.0)
    spheres = [p for p in plan.passes if p.arm is None][:10]
    for p in spheres:
        assert draw_pass(plan.cfg.seed, p.index, dry, no_arms).row() == p.row()


def test_arm_and_occluding_passes_are_disjoint_shares_of_the_passes(plan):
    """One uniform of the pass's own stream picks its kind: with both shares on, the arm reaches are those
    drawn without occlusions, the occluding passes come only from the sphere passes, and every plain sphere
    pass keeps the geometry it has without either share."""
    from dataclasses import replace

    from vsrun.campaign.passes import GeneratorParams
    from vsrun.errors import ConfigError

    dry, params, seed = plan.dry, plan.cfg.generator, plan.cfg.seed
    both = replace(params, occlusion_share=0.5)
    alone = replace(params, arm_share=0.0)
    passes = [draw_pass(seed, i, dry, both) for i in range(40)]
    assert all(p.arm is None or not p.occluding for p in passes)
    n_arms, n_occluding = sum(p.arm is not None for p in passes), sum(p.occluding for p in passes)
    assert 4 <= n_arms <= 18 and 12 <= n_occluding <= 30
    for p in passes:
        if p.arm is not None:
            assert p.row() == plan.passes[p.index].row()
        elif not p.occluding:
            assert p.row() == draw_pass(seed, p.index, dry, alone).row()
    with pytest.raises(ConfigError, match="arm_share \\+ occlusion_share"):
        GeneratorParams(arm_share=0.6, occlusion_share=0.5)
