"""The depth camera's rays cast in the MuJoCo world (``mj_multiRay``): the static scene once, the frame's pixels
at the sensor's rate.

``mj_multiRay`` is the cheaper of MuJoCo's two public ways to a depth image here: it casts only the pixels asked
for (the region of interest of :func:`vsrun.safety.depth_space.tiles_near`), where the depth buffer of
``mujoco.Renderer`` costs a whole frame; :func:`render_depth` gives that buffer, for comparison (docs/safety.md).
"""

from __future__ import annotations

import mujoco
import numpy as np

from vsrun.sensing.depth import DepthGeometry
from vsrun.sim.scene import MOVING_GROUP

__all__ = ["DepthCamera", "render_depth"]


class DepthCamera:
    """Casts the pixel rays of ``geometry`` from its origin in the world's model and data (read, never written)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, geometry: DepthGeometry, cutoff: float) -> None:
        self.model, self.data, self.geometry, self.cutoff = model, data, geometry, float(cutoff)
        self._origin = np.ascontiguousarray(geometry.origin, dtype=float)
        self._vec = np.ascontiguousarray(geometry.directions.ravel())
        self._static = np.ones(mujoco.mjNGROUP, dtype=np.uint8)
        self._static[MOVING_GROUP] = 0
        self._moving = 1 - self._static
        n = geometry.n_pixels
        self._geom, self._dist = np.empty(n, dtype=np.int32), np.empty(n)
        self.static = self._cast(self._vec, n, self._static, True) * geometry.axial

    def _cast(self, vec: np.ndarray, n: int, groups: np.ndarray, static: bool) -> np.ndarray:
        geom, dist = self._geom[:n], self._dist[:n]
        mujoco.mj_multiRay(self.model, self.data, self._origin, vec, groups, int(static), -1, geom, dist, None, n,
                           self.cutoff)
        return np.where(geom >= 0, dist, np.inf)

    def static_depth(self) -> np.ndarray:
        """(N,) depth (along the optical axis) of the static scene alone at every pixel, inf where it has none."""
        return self.static.copy()

    def depth(self, pixels: np.ndarray) -> np.ndarray:
        """(n,) true depth of the scene now at ``pixels`` (indices, row-major), inf where no surface is hit: the
        nearer of the static scene's (cast once) and of the moving geoms' (the rays test only those)."""
        n = pixels.shape[0]
        if n == 0:
            return np.zeros(0)
        vec = np.ascontiguousarray(self.geometry.directions[pixels].ravel())
        return np.minimum(self._cast(vec, n, self._moving, False) * self.geometry.axial[pixels], self.static[pixels])

    def geoms(self, pixels: np.ndarray) -> np.ndarray:
        """(n,) the moving geom each of ``pixels`` hit in the last :meth:`depth` (−1: none; the ground truth of a
        segmentation, for tests: the pipeline never reads it)."""
        return self._geom[: pixels.shape[0]].copy()


def render_depth(model: mujoco.MjModel, data: mujoco.MjData, geometry: DepthGeometry,
                 renderer: mujoco.Renderer | None = None) -> tuple[np.ndarray, mujoco.Renderer]:
    """(H, W) depth image of the same camera from ``mujoco.Renderer``'s depth buffer (a free camera looking
    along the optical axis; the vertical field of view is the model's ``vis.global_.fovy``, set to the camera's),
    and the renderer to pass back next time."""
    g = geometry
    if renderer is None:
        model.vis.global_.fovy = float(np.degrees(2.0 * np.arctan(0.5 * g.height / g.focal_px)))
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, g.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, g.height)
        renderer = mujoco.Renderer(model, height=g.height, width=g.width)
        renderer.enable_depth_rendering()
    forward = g.rotation[:, 2]
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = g.origin + forward
    camera.distance = 1.0
    camera.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    camera.elevation = float(np.degrees(np.arcsin(forward[2])))
    renderer.update_scene(data, camera)
    return renderer.render(), renderer
