"""The pass generator: planned closest approaches (to 1 mm, on the dry-run configuration), seeding
independent of the number of passes, obstacles that leave, coverage of the body and of the directions."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.app.campaign import _generator, compose_campaign, make_plan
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
    dry, params = plan.dry, _generator(plan.cfg)
    again = draw_pass(int(plan.cfg.seed), 57, dry, params)
    assert again.row() == plan.passes[57].row()  # pass 57 alone = pass 57 of 120
    other = generate_passes(3, int(plan.cfg.seed) + 1, dry, params)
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

    dry, params = plan.dry, _generator(plan.cfg)
    shared = replace(params, occlusion_share=0.5)
    passes = [draw_pass(int(plan.cfg.seed), i, dry, shared) for i in range(40)]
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
