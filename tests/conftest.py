"""Shared fixtures: a synthetic episode (no simulation) for the writers' tests; the kernels loaded up front."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.episode.timeseries import SceneInfo, Timeseries


def pytest_sessionstart(session) -> None:
    """Load the compiled kernels (vsrun.jit) once, before any test: numba's start-up (about a second, paid
    by the first kernel call of a process) must not land inside a hypothesis example's deadline."""
    from vsrun import jit

    if jit.ENABLED:
        jit.warm()


FEATURES = ["x_m", "y_m", "mu02", "mu20", "p_x", "p_y"]  # vsrun.vision feature set "s"
KEPT = ["x_m", "y_m", "mu02", "mu20"]


def make_episode(steps: int, dt: float = 1e-3, nq: int = 7, n_obstacles: int = 1,
                 n_capsules: int = 9) -> tuple[Timeseries, SceneInfo]:
    """A plausible episode: a camera sliding over a square target, a passing obstacle, moving links."""
    corners = np.array([[0.5, -0.1, 0.0], [0.7, -0.1, 0.0], [0.7, 0.1, 0.0], [0.5, 0.1, 0.0]])
    ts = Timeseries.allocate(steps, nq, len(FEATURES), len(corners), n_obstacles, n_capsules)
    t = np.arange(steps) * dt
    ts.t[:] = t
    ts.q[:] = 0.3 * np.sin(t[:, None] + np.arange(nq))
    ts.qd[:] = 0.3 * np.cos(t[:, None] + np.arange(nq))
    ts.s[:] = 0.1 * np.exp(-t[:, None]) * np.cos(np.arange(len(FEATURES)))
    ts.s_des[:] = 0.0
    ts.feature_error[:] = np.linalg.norm(ts.s - ts.s_des, axis=1)
    ts.distance[:] = 0.2 + 0.15 * np.cos(2.0 * t)
    ts.sensed_distance[:] = ts.distance
    ts.nu1[:] = np.clip((0.3 - ts.distance) / 0.25, 0.0, 1.0)
    ts.nu2[:] = ts.nu1
    ts.control_link[:] = 3
    ts.control_point[:] = [0.3, 0.0, 0.5]
    # Camera looking down (z optical axis = −world z), x right = world y, y down = world x.
    R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    ts.camera_pose[:] = np.eye(4)
    ts.camera_pose[:, :3, :3] = R
    ts.camera_pose[:, :3, 3] = np.stack([0.6 + 0.05 * np.sin(t), 0.05 * np.cos(t), 0.5 + 0.1 * t / t[-1]], 1)
    rel = corners[None] - ts.camera_pose[:, None, :3, 3]
    cam = np.einsum("tji,tkj->tki", ts.camera_pose[:, :3, :3], rel)  # R^T (p - c)
    ts.image_points[:] = cam[..., :2] / cam[..., 2:]
    ts.fov_margin_px[:] = 50.0
    ts.obstacle_pos[:] = np.stack([0.3 + 0.0 * t, -0.5 + t / t[-1], 0.6 + 0.0 * t], 1)[:, None]
    ts.obstacle_axes[:] = ts.obstacle_pos[:, :, None]
    ts.sensed_axes[:] = ts.obstacle_axes
    s = np.linspace(0.0, 1.0, n_capsules + 1)
    chain = np.stack([0.1 * s, 0.1 * np.sin(s * 3), 0.8 * s], 1)[None] + 0.02 * np.sin(t)[:, None, None]
    ts.capsules[:, :, 0] = chain[:, :-1]
    ts.capsules[:, :, 1] = chain[:, 1:]
    ts.n = steps
    scene = SceneInfo(
        target_corners_world=corners, obstacle_radii=np.full(n_obstacles, 0.05),
        capsule_radii=np.full(n_capsules, 0.06), capsule_names=[f"link_{i + 1}" for i in range(n_capsules)],
        image_width=640, image_height=480, fx=500.0, fy=500.0, cx=320.0, cy=240.0,
        feature_names=list(FEATURES), kept_names=list(KEPT), rho1=0.3, rho2=0.05,
    )
    return ts, scene


@pytest.fixture
def synthetic_episode() -> tuple[Timeseries, SceneInfo]:
    return make_episode(300)
