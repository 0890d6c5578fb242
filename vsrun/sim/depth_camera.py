"""The depth camera's rays cast in the MuJoCo world (``mj_multiRay``): the static scene once, the frame's pixels
at the sensor's rate.

``mj_multiRay`` is the cheaper of MuJoCo's two public ways to a depth image here: it casts only the pixels asked
for (the region of interest of :func:`vsrun.safety.depth_space.tiles_near`), where the depth buffer of
``mujoco.Renderer`` costs a whole frame; :func:`render_depth` gives that buffer, for comparison (docs/safety.md).

Of those pixels a frame casts only the rays that pass through the bounding sphere of a moving geom (MuJoCo's
``geom_rbound`` about ``geom_xpos``, :func:`rays_near_spheres`): a ray that misses every one cannot hit a moving
geom, and its depth is the static scene's, cast once. The depth is then the same, to the bit, as casting every
pixel asked for, at a fraction of the rays (the robot and the obstacles cover a small part of the region around
the robot).
"""

from __future__ import annotations

import mujoco
import numpy as np

from vsrun import jit
from vsrun.sensing.depth import DepthGeometry
from vsrun.sim.scene import MOVING_GROUP

__all__ = ["BOUND_PAD_M", "DepthCamera", "rays_near_spheres", "render_depth"]

BOUND_PAD_M = 1e-4  # added to the bounding radii: rounding never culls a ray that MuJoCo finds a hit on


def rays_near_spheres_numpy(origin: np.ndarray, directions: np.ndarray, pixels: np.ndarray, centres: np.ndarray,
                            radii: np.ndarray, out: np.ndarray) -> int:
    """:func:`rays_near_spheres` in numpy (its reference)."""
    c = centres - origin  # (G, 3)
    along = directions[pixels] @ c.T  # (n, G)
    near = ((c * c).sum(axis=1) - np.maximum(along, 0.0) ** 2 <= radii * radii).any(axis=1)
    chosen = np.flatnonzero(near)
    out[: chosen.shape[0]] = chosen
    return int(chosen.shape[0])


@jit.kernel("int64(float64[::1], float64[:, ::1], int64[::1], float64[:, ::1], float64[::1], int64[::1])",
            reference=rays_near_spheres_numpy)
def rays_near_spheres(origin, directions, pixels, centres, radii, out):
    """The positions i in ``pixels`` whose rays (unit ``directions[pixels[i]]`` from ``origin``) pass within
    ``radii`` of a sphere of ``centres`` (G, 3), ascending, into ``out``; their count. The ray {o + s u, s ≥ 0}
    comes closest to c at s = max(0, uᵀ(c − o)): its squared distance is |c − o|² − max(0, uᵀ(c − o))²."""
    n = 0
    for i in range(pixels.shape[0]):
        p = pixels[i]
        for g in range(centres.shape[0]):
            c0, c1, c2 = centres[g, 0] - origin[0], centres[g, 1] - origin[1], centres[g, 2] - origin[2]
            along = max(directions[p, 0] * c0 + directions[p, 1] * c1 + directions[p, 2] * c2, 0.0)
            if (c0 * c0 + c1 * c1 + c2 * c2) - along * along <= radii[g] * radii[g]:
                out[n] = i
                n += 1
                break
    return n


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
        self._hit = np.full(n, -1, dtype=np.int32)  # the moving geom of each pixel of the last depth()
        self._cast_at = np.empty(n, dtype=np.int64)
        self.static = self._cast(self._vec, n, self._static, True) * geometry.axial
        # the moving geoms' bounding spheres; a plane (rbound 0: unbounded) leaves every ray to be cast
        self._moving_geoms = np.flatnonzero(model.geom_group == MOVING_GROUP)
        self._bounded = bool((model.geom_rbound[self._moving_geoms] > 0.0).all())
        self._centres = np.empty((self._moving_geoms.shape[0], 3))
        self._bound = model.geom_rbound[self._moving_geoms] + BOUND_PAD_M

    def _cast(self, vec: np.ndarray, n: int, groups: np.ndarray, static: bool) -> np.ndarray:
        geom, dist = self._geom[:n], self._dist[:n]
        mujoco.mj_multiRay(self.model, self.data, self._origin, vec, groups, int(static), -1, geom, dist, None, n,
                           self.cutoff)
        return np.where(geom >= 0, dist, np.inf)

    def static_depth(self) -> np.ndarray:
        """(N,) depth (along the optical axis) of the static scene alone at every pixel, inf where it has none."""
        return self.static.copy()

    def depth(self, pixels: np.ndarray) -> np.ndarray:
        """(n,) true depth of the scene now at ``pixels`` (indices, row-major, int64), inf where no surface is hit:
        the nearer of the static scene's (cast once) and of the moving geoms' (the rays test only those, and only
        the rays through a moving geom's bounding sphere are cast: the module docstring)."""
        n = pixels.shape[0]
        depth = self.static[pixels]
        hit = self._hit[:n]
        hit.fill(-1)
        if n == 0:
            return depth
        cast = self._cast_at[:n]
        if self._bounded:
            np.take(self.data.geom_xpos, self._moving_geoms, axis=0, out=self._centres)
            cast = cast[: rays_near_spheres(self._origin, self.geometry.directions, pixels, self._centres,
                                            self._bound, cast)]
        else:
            cast[:] = np.arange(n)
        m = cast.shape[0]
        if m:
            rays = pixels[cast]
            vec = np.ascontiguousarray(self.geometry.directions[rays].ravel())
            depth[cast] = np.minimum(self._cast(vec, m, self._moving, False) * self.geometry.axial[rays],
                                     depth[cast])
            hit[cast] = self._geom[:m]
        return depth

    def geoms(self, pixels: np.ndarray) -> np.ndarray:
        """(n,) the moving geom each of ``pixels`` hit in the last :meth:`depth` (−1: none; the ground truth of a
        segmentation, for tests: the pipeline never reads it)."""
        return self._hit[: pixels.shape[0]].copy()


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
