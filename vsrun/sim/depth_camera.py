"""The depth camera's rays cast in the MuJoCo world (``mj_multiRay``): the static scene once, the frame's pixels
at the sensor's rate.

``mj_multiRay`` is the cheaper of MuJoCo's two public ways to a depth image here: it casts only the pixels asked
for (the region of interest of :func:`vsrun.safety.depth_space.tiles_near`), where the depth buffer of
``mujoco.Renderer`` costs a whole frame; :func:`render_depth` gives that buffer, for comparison (docs/safety.md).

Of those pixels a frame casts only the rays that pass within reach of a moving geom (:func:`rays_near_geoms`: a
capsule's or a sphere's own shape, any other geom's bounding sphere ``geom_rbound``): a ray that misses every one
cannot hit a moving geom, and its depth is the static scene's, cast once. The depth is then the same, to the bit,
as casting every pixel asked for, at a fraction of the rays (the robot and the obstacles cover a small part of
the region around the robot).
"""

from __future__ import annotations

import mujoco
import numpy as np

from vsrun import jit
from vsrun.sensing.depth import DepthGeometry
from vsrun.sim.scene import MOVING_GROUP

__all__ = ["BOUND_PAD_M", "DepthCamera", "rays_near_geoms", "render_depth"]

BOUND_PAD_M = 1e-4  # added to the geoms' radii: rounding never culls a ray that MuJoCo finds a hit on
CHUNK = 64  # rays tested together against the geoms' bounding cones before one by one


def rays_near_geoms_numpy(origin: np.ndarray, directions: np.ndarray, pixels: np.ndarray, ends: np.ndarray,
                          radii: np.ndarray, out: np.ndarray) -> int:
    """:func:`rays_near_geoms` in numpy, every ray against every geom (its reference)."""
    u = directions[pixels]  # (n, 3) the rays t ≥ 0
    A, D = ends[:, 0], ends[:, 1] - ends[:, 0]  # (G, 3) the axes s in [0, 1]
    r = A - origin
    a, c = (D * D).sum(axis=1), (D * r).sum(axis=1)  # (G,)
    b, f = u @ D.T, u @ r.T  # (n, G)
    denom = a - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a, np.clip((b * f - c) / denom, 0.0, 1.0), 0.0)
        t = b * s + f
        s = np.where(t < 0.0, np.where(a > 0.0, np.clip(-c / a, 0.0, 1.0), 0.0), s)
    t = np.maximum(t, 0.0)
    delta = (A - origin)[None] + s[..., None] * D[None] - t[..., None] * u[:, None]  # (n, G, 3)
    chosen = np.flatnonzero(((delta * delta).sum(axis=2) <= radii * radii).any(axis=1))
    out[: chosen.shape[0]] = chosen
    return int(chosen.shape[0])


@jit.kernel("int64(float64[::1], float64[:, ::1], int64[::1], float64[:, :, ::1], float64[::1], int64[::1])",
            reference=rays_near_geoms_numpy)
def rays_near_geoms(origin, directions, pixels, ends, radii, out):
    """The positions i in ``pixels`` whose rays (unit ``directions[pixels[i]]`` from ``origin``) pass within
    ``radii`` (G,) of a segment of ``ends`` (G, 2, 3) (a capsule's axis; a sphere's centre twice), ascending, into
    ``out``; their count. A ray t ≥ 0 against a segment s in [0, 1] by the clamped closest points (Ericson,
    Real-Time Collision Detection, 5.1.9, with the ray's t bounded below only). First, per :data:`CHUNK` rays,
    the cone about their mean that holds them all against each geom's bounding cone: a geom whose cone is apart
    is not tested ray by ray (it cannot be within reach of any of them)."""
    G = ends.shape[0]
    w, beta, inside = np.empty((G, 3)), np.empty(G), np.empty(G, dtype=np.bool_)
    for g in range(G):  # the bounding sphere about the axis' middle: its direction and angular radius
        half, L2 = 0.0, 0.0
        for j in range(3):
            w[g, j] = 0.5 * (ends[g, 0, j] + ends[g, 1, j]) - origin[j]
            half += (ends[g, 1, j] - ends[g, 0, j]) ** 2
            L2 += w[g, j] ** 2
        rho, L = 0.5 * np.sqrt(half) + radii[g], np.sqrt(L2)
        inside[g] = L <= rho
        beta[g] = 0.0 if inside[g] else np.arcsin(rho / L)
        for j in range(3):
            w[g, j] /= max(L, 1e-300)
    near = np.empty(G, dtype=np.int64)
    n = 0
    for first in range(0, pixels.shape[0], CHUNK):
        last = min(first + CHUNK, pixels.shape[0])
        m0 = m1 = m2 = 0.0
        for i in range(first, last):
            p = pixels[i]
            m0, m1, m2 = m0 + directions[p, 0], m1 + directions[p, 1], m2 + directions[p, 2]
        norm = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        widest = 1.0
        if norm > 1e-9:
            m0, m1, m2 = m0 / norm, m1 / norm, m2 / norm
            for i in range(first, last):
                p = pixels[i]
                widest = min(widest, directions[p, 0] * m0 + directions[p, 1] * m1 + directions[p, 2] * m2)
            alpha = np.arccos(max(widest, -1.0))
        else:
            alpha = np.pi
        k = 0
        for g in range(G):
            apart = np.arccos(min(max(m0 * w[g, 0] + m1 * w[g, 1] + m2 * w[g, 2], -1.0), 1.0))
            if inside[g] or apart <= alpha + beta[g] + 1e-9:
                near[k] = g
                k += 1
        if k == 0:
            continue
        for i in range(first, last):
            p = pixels[i]
            u0, u1, u2 = directions[p, 0], directions[p, 1], directions[p, 2]
            for j in range(k):
                g = near[j]
                A0, A1, A2 = ends[g, 0, 0], ends[g, 0, 1], ends[g, 0, 2]
                D0, D1, D2 = ends[g, 1, 0] - A0, ends[g, 1, 1] - A1, ends[g, 1, 2] - A2
                r0, r1, r2 = A0 - origin[0], A1 - origin[1], A2 - origin[2]
                a, c = D0 * D0 + D1 * D1 + D2 * D2, D0 * r0 + D1 * r1 + D2 * r2
                b, f = u0 * D0 + u1 * D1 + u2 * D2, u0 * r0 + u1 * r1 + u2 * r2
                denom = a - b * b
                s = min(max((b * f - c) / denom, 0.0), 1.0) if denom > 1e-12 * a else 0.0
                t = b * s + f
                if t < 0.0:
                    s = min(max(-c / a, 0.0), 1.0) if a > 0.0 else 0.0
                    t = 0.0
                d0, d1, d2 = r0 + s * D0 - t * u0, r1 + s * D1 - t * u1, r2 + s * D2 - t * u2
                if d0 * d0 + d1 * d1 + d2 * d2 <= radii[g] * radii[g]:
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
        # the moving geoms as segments within a radius: a capsule's axis, a sphere's centre, any other geom's
        # bounding sphere; a plane (rbound 0: unbounded) leaves every ray to be cast
        self._moving_geoms = np.flatnonzero(model.geom_group == MOVING_GROUP)
        kind, size = model.geom_type[self._moving_geoms], model.geom_size[self._moving_geoms]
        capsule, sphere = kind == mujoco.mjtGeom.mjGEOM_CAPSULE, kind == mujoco.mjtGeom.mjGEOM_SPHERE
        self._bounded = bool((model.geom_rbound[self._moving_geoms] > 0.0).all())
        self._half = np.where(capsule, size[:, 1], 0.0)  # half the axis, along the geom's z
        self._reach = np.where(capsule | sphere, size[:, 0], model.geom_rbound[self._moving_geoms]) + BOUND_PAD_M
        self._ends = np.empty((self._moving_geoms.shape[0], 2, 3))
        self.rays_cast = 0  # by the last depth()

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
        the rays that pass within reach of a moving geom are cast: the module docstring)."""
        n = pixels.shape[0]
        depth = self.static[pixels]
        hit = self._hit[:n]
        hit.fill(-1)
        if n == 0:
            return depth
        cast = self._cast_at[:n]
        if self._bounded:
            centre = self.data.geom_xpos[self._moving_geoms]
            axis = self.data.geom_xmat[self._moving_geoms, 2::3] * self._half[:, None]  # the geoms' z in the world
            np.subtract(centre, axis, out=self._ends[:, 0])
            np.add(centre, axis, out=self._ends[:, 1])
            cast = cast[: rays_near_geoms(self._origin, self.geometry.directions, pixels, self._ends, self._reach,
                                          cast)]
        else:
            cast[:] = np.arange(n)
        m = self.rays_cast = cast.shape[0]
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
