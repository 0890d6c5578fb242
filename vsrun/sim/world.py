"""The simulated world: MuJoCo stepping at the physics rate under a joint-velocity interface.

``World.step(qd_cmd, n_substeps)`` is one control period: the command goes through the velocity
interface (:mod:`vsrun.robot.limits`: speed scaling, then position limits), then MuJoCo runs
``n_substeps`` physics steps in three C calls (below), with no Python per substep. The obstacles are
moved kinematically to where their waypoints put them at the end of the period
(they have no physical effect: contype = conaffinity = 0, so nothing in between needs them).

Velocity tracking (arm): τ = kv (q̇_cmd − q̇) + k_p kv (q_ref − q) with q_ref the integral of the applied
commands (gravity compensated bodies, implicitfast integration). That is how a real joint-velocity
interface (e.g. the LWR's FRI, which integrates to joint position commands) behaves: the joints follow the
integral of the command without drift. The MJCF actuators implement it as integrating servos
(dyntype integrator, force = kp (act − q) − kv q̇ with kp = k_p kv, ``actearly``): ``ctrl`` is the command
and World sets the activation to q_ref + q̇_cmd / k_p at the start of each period, after which MuJoCo
integrates it (act = q_ref(t) + q̇_cmd / k_p at every substep), which gives exactly the law above.
Models with plain velocity actuators (force = kv (ctrl − q̇)) are still accepted: for them the command
u = q̇_cmd + k_p (q_ref − q) is computed in Python at every substep, as before.
The free camera (robot=camera) is a mocap body whose pose is integrated exactly with the SE(3)
exponential (the twist is constant over the period, so one exponential covers it).

``mj_step`` leaves the derived quantities (poses, contacts) at the start of its last substep, and the
next ``mj_step`` recomputes them from the state. For the integrating servos World splits the substep at
the control instant instead: a period is ``mj_step2`` (the rest of the substep whose position and velocity
stages ``mj_step1`` computed at the end of the last period), ``mj_step`` of the other substeps, then
``mj_step1`` of the new state. The result is mj_step's, bit for bit (mj_step1 reads neither ``ctrl`` nor the
activation, which are set in between), and the contacts and poses the control loop reads every period
(``n_contacts``, ``camera_pose``, ``render``) are current without computing them twice. Otherwise (the free
camera, plain velocity actuators) World refreshes them for their readers: the contacts by kinematics +
collision detection, everything by ``mj_forward`` for ``camera_pose`` and ``render``.
"""

from __future__ import annotations

import bisect
import math
import time

import mujoco
import numpy as np

from vsrun import jit
from vsrun.errors import EpisodeError
from vsrun.robot.camera_robot import SPEED_LIMITS, CameraRobot, q_to_pose
from vsrun.robot.limits import enforce_position_limits, scale_to_speed_limits
from vsrun.sim.obstacles import ARM_PARTS
from vsrun.sim.scene import SceneSpec, build_scene, name_prefix, place_capsule, target_corners

__all__ = ["POSITION_GAIN", "World", "time_bare_step"]

POSITION_GAIN = 50.0  # 1/s, k_p of the reference correction: well below the velocity loop's bandwidth


@jit.helper
def _limit_command(qd_cmd, limits, q, period, out):
    """The velocity interface of :mod:`vsrun.robot.limits` in one pass into ``out``:
    ``scale_to_speed_limits`` then ``enforce_position_limits`` over ``period`` (> 0), with ``limits`` the rows
    (qd_max, q_min, q_max); False when the command is not finite."""
    n = qd_cmd.shape[0]
    ratio = 0.0
    for i in range(n):
        if not math.isfinite(qd_cmd[i]):
            return False
        ratio = max(ratio, abs(qd_cmd[i]) / limits[0, i])
    scale = 1.0 / ratio if ratio > 1.0 else 1.0
    for i in range(n):
        lower = min((limits[1, i] - q[i]) / period, 0.0)
        upper = max((limits[2, i] - q[i]) / period, 0.0)
        out[i] = min(max(qd_cmd[i] * scale, lower), upper)
    return True


def _velocity_interface_numpy(qd_cmd, limits, q, period, out):
    """The reference of :func:`_velocity_interface`: :mod:`vsrun.robot.limits` on the rows of ``limits``."""
    if not np.isfinite(qd_cmd).all():
        return False
    qd = scale_to_speed_limits(qd_cmd, limits[0])
    out[:] = enforce_position_limits(q, qd, limits[1], limits[2], period)
    return True


@jit.kernel("boolean(float64[::1], float64[:, ::1], float64[::1], float64, float64[::1])",
            reference=_velocity_interface_numpy)
def _velocity_interface(qd_cmd, limits, q, period, out):
    """``_limit_command``: the velocity interface (``period`` > 0); False when the command is not finite."""
    return _limit_command(qd_cmd, limits, q, period, out)


def servo_inputs(qd: np.ndarray, gain: np.ndarray, period: float, q_ref: np.ndarray, ctrl: np.ndarray,
                 act: np.ndarray) -> None:
    """The integrating servos' inputs for one period of the limited command ``qd``: ctrl = q̇, activation
    act = q_ref + q̇ / k_p (so that the servo force is kv (q̇_cmd − q̇) + k_p kv (q_ref − q) at every substep),
    then q_ref advanced to the end of the period."""
    ctrl[:] = qd
    np.divide(qd, gain, out=act)
    act += q_ref
    q_ref += qd * period


def _servo_command_numpy(qd_cmd, limits, q_ref, period, qd, ctrl, act):
    """The reference of :func:`_servo_command`: :func:`_velocity_interface_numpy` then :func:`servo_inputs`."""
    if not _velocity_interface_numpy(qd_cmd, limits, q_ref, period, qd):
        return False
    servo_inputs(qd, limits[3], period, q_ref, ctrl, act)
    return True


@jit.kernel("boolean(float64[::1], float64[:, ::1], float64[::1], float64, float64[::1], float64[::1], "
            "float64[::1])", reference=_servo_command_numpy)
def _servo_command(qd_cmd, limits, q_ref, period, qd, ctrl, act):
    """``_limit_command`` into ``qd`` then :func:`servo_inputs` (``limits``' fourth row is k_p), operation for
    operation; False (nothing written but ``qd``) when the command is not finite."""
    if not _limit_command(qd_cmd, limits, q_ref, period, qd):
        return False
    for i in range(qd.shape[0]):
        ctrl[i] = qd[i]
        act[i] = qd[i] / limits[3, i] + q_ref[i]
        q_ref[i] += qd[i] * period
    return True


def _obstacle_tables(obstacles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every obstacle's waypoints stacked: times (W,), centres (W, 3) and the row range of obstacle i,
    ``starts[i]:starts[i + 1]``."""
    counts = [len(o.waypoints) for o in obstacles]
    starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    rows = np.concatenate([o.waypoints for o in obstacles]) if obstacles else np.zeros((0, 4))
    return np.ascontiguousarray(rows[:, 0]), np.ascontiguousarray(rows[:, 1:]), starts


def place_obstacles(times: np.ndarray, points: np.ndarray, starts: np.ndarray, t: float, out: np.ndarray) -> None:
    """Row i of ``out``: obstacle i's centre at ``t``, ObstacleSpec.position (piecewise linear between
    waypoints, held at both ends) in scalar arithmetic, which the kernel repeats operation for operation."""
    for i in range(starts.shape[0] - 1):
        a, b = int(starts[i]), int(starts[i + 1])
        j = bisect.bisect_right(times[a:b].tolist(), t)
        if j == 0:
            out[i] = points[a]
        elif j == b - a:
            out[i] = points[b - 1]
        else:
            t0, t1 = times[a + j - 1], times[a + j]
            u = (t - t0) / (t1 - t0)
            out[i] = points[a + j - 1] + u * (points[a + j] - points[a + j - 1])


@jit.kernel("void(float64[::1], float64[:, ::1], int64[::1], float64, float64[:, ::1])", reference=place_obstacles)
def _place_obstacles_into(times, points, starts, t, out):
    """:func:`place_obstacles` in loops."""
    for i in range(starts.shape[0] - 1):
        a, b = starts[i], starts[i + 1]
        j = a
        while j < b and times[j] <= t:  # bisect_right over a handful of waypoints
            j += 1
        if j == a:
            out[i, :] = points[a]
        elif j == b:
            out[i, :] = points[b - 1]
        else:
            u = (t - times[j - 1]) / (times[j] - times[j - 1])
            for c in range(3):
                out[i, c] = points[j - 1, c] + u * (points[j, c] - points[j - 1, c])


class World:
    """One episode's MuJoCo world. ``q``, ``qd`` are the robot's (``nq``: the arm's joints, or 6 camera DOF)."""

    def __init__(self, spec: SceneSpec) -> None:
        self.spec = spec
        self.model = build_scene(spec)
        self.data = mujoco.MjData(self.model)
        self.dt = self.model.opt.timestep
        prefix = name_prefix(spec.robot)
        self._camera_site = self.model.site(prefix + "camera").id
        self._camera_id = self.model.camera(prefix + "eye").id
        self._obstacle_mocap = np.array(
            [self.model.body_mocapid[self.model.body(f"obstacle{i}").id] for i in range(len(spec.obstacles))],
            dtype=np.int64)
        if spec.is_arm:
            self.nq = self.model.nu
            self.q_min = self.model.jnt_range[: self.nq, 0].copy()
            self.q_max = self.model.jnt_range[: self.nq, 1].copy()
            # speed limits: the actuators' ctrlrange, the one table (MJCF)
            self.qd_max = self.model.actuator_ctrlrange[:, 1].copy()
            self._camera_mocap = -1
            self._servo_gain = _integrating_servo_gain(self.model)
        else:
            self.nq = 6
            self.q_min, self.q_max = np.full(6, -np.inf), np.full(6, np.inf)
            self.qd_max = np.array(SPEED_LIMITS)
            self._camera_mocap = int(self.model.body_mocapid[self.model.body("camera_free").id])
            self._servo_gain = None
        self.target_corners_world = target_corners(spec)
        rows = [self.qd_max, self.q_min, self.q_max] + ([self._servo_gain] if self._servo_gain is not None else [])
        self._limits = np.ascontiguousarray(np.stack(rows))  # the kernels' packed rows
        self._waypoints = _obstacle_tables(spec.obstacles)
        # views of MjData's fixed buffers, kept: each attribute access of MjData builds a new array object
        self._ctrl, self._act = self.data.ctrl, self.data.act[: self.nq]
        ids = self._obstacle_mocap
        if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)):
            self._centres = self.data.mocap_pos[ids[0]: ids[0] + ids.size]  # the obstacles' rows, in place
            self._centres_in_place = True
        else:
            self._centres = np.zeros((ids.size, 3))
            self._centres_in_place = False
        self._place_obstacles_into = jit.bind(_place_obstacles_into)  # the waypoint tables, t and the centres
        self.obstacle_centres_view = self._centres.view()  # read-only, follows every step and reset
        self.obstacle_centres_view.flags.writeable = False
        self._arm_mocap = np.array([self.model.body_mocapid[self.model.body(f"arm{i}_{part}").id]
                                    for i in range(len(spec.arms)) for part in ARM_PARTS], dtype=np.int64)
        # every obstacle as a capsule axis (a sphere's two ends at its centre): spheres first, then the arms
        self._segments = np.zeros((len(spec.obstacles) + self._arm_mocap.size, 2, 3))
        self.obstacle_segments_view = self._segments.view()  # read-only, follows every step and reset
        self.obstacle_segments_view.flags.writeable = False
        self._q_ref = np.zeros(self.nq)
        self._qd = np.zeros(self.nq)
        # q without a copy, read-only, for the control loop: it follows every step and reset
        self.q_view = (self.data.qpos[: self.nq] if self._camera_mocap < 0 else self._q_ref).view()
        self.q_view.flags.writeable = False
        self.q_reference_view = self._q_ref.view()  # the same for the servo's reference (q_reference)
        self.q_reference_view.flags.writeable = False
        self._renderer: mujoco.Renderer | None = None
        # what stepping left stale: "all" derived data, "dynamics" only (after _refresh_contacts), None
        self._stale: str | None = None

    # ------------------------------------------------------------------ state
    @property
    def q(self) -> np.ndarray:
        return self.q_view.copy()

    @property
    def qd(self) -> np.ndarray:
        """Measured joint velocity (arm), or the applied camera twist (free camera)."""
        return self.data.qvel[: self.nq].copy() if self._camera_mocap < 0 else self._qd.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q_reference(self) -> np.ndarray:
        """Integral of the applied (limited) commands: what the joints track."""
        return self._q_ref.copy()

    def obstacle_centers(self) -> np.ndarray:
        """(M, 3) obstacle centres now (world)."""
        return self._centres.copy()

    def obstacle_velocities(self) -> np.ndarray:
        """(M, 3) obstacle centre velocities now (world), from the waypoint trajectories."""
        return np.array([o.velocity(self.time) for o in self.spec.obstacles]).reshape(-1, 3)

    @property
    def n_contacts(self) -> int:
        self._refresh_contacts()
        return int(self.data.ncon)

    def contacts(self) -> list[tuple[str, str]]:
        """Geom name pairs in contact now (the robot against the table, the floor or itself).

        Obstacles and the target never collide (contype 0): a contact here is a real collision of the
        robot with its environment, which the proximity terms of eqs. (20)–(22) do not cover.
        """
        self._refresh_contacts()
        d, m = self.data, self.model
        return [(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[: d.ncon]]

    def _refresh_contacts(self) -> None:
        """Contacts of the current state: kinematics and collision detection, not all of mj_forward."""
        if self._stale == "all":
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_collision(self.model, self.data)
            self._stale = "dynamics"

    def _refresh(self) -> None:
        """Every derived quantity (poses, cameras, lights, contacts) of the current state."""
        if self._stale is not None:
            mujoco.mj_forward(self.model, self.data)
            self._stale = None

    def camera_pose(self) -> np.ndarray:
        """(4, 4) world pose of the vision frame as MuJoCo simulates it (for cross-checks)."""
        self._refresh()
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._camera_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._camera_site]
        return T

    # ------------------------------------------------------------------ stepping
    def reset(self, q0: np.ndarray) -> None:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.nq,):
            raise EpisodeError(f"reset: q0 must have {self.nq} values, got shape {q0.shape}")
        if np.any(q0 < self.q_min) or np.any(q0 > self.q_max):
            raise EpisodeError(f"reset: q0 {np.round(q0, 4).tolist()} is outside the joint limits")
        mujoco.mj_resetData(self.model, self.data)
        self._q_ref[:] = q0
        self._qd[:] = 0.0
        if self._camera_mocap < 0:
            self.data.qpos[: self.nq] = q0
            if self._servo_gain is not None:
                self.data.act[: self.nq] = q0
        else:
            self._place_camera()
        self._place_obstacles(0.0)
        mujoco.mj_forward(self.model, self.data)
        self._stale = None

    def step(self, qd_cmd: np.ndarray, n_substeps: int) -> np.ndarray:
        """Apply ``qd_cmd`` for ``n_substeps`` physics steps; returns (a copy of) the command actually applied."""
        self.advance(qd_cmd, n_substeps)
        return self._qd.copy()

    def advance(self, qd_cmd: np.ndarray, n_substeps: int) -> int:
        """:meth:`step` for the control loop: no copy of the applied command; returns :attr:`n_contacts`."""
        qd_cmd = np.asarray(qd_cmd, dtype=float)
        period = n_substeps * self.dt
        if qd_cmd.shape != (self.nq,) or not self._apply_command(qd_cmd, period):
            raise EpisodeError(f"step: the command must be {self.nq} finite values, got {qd_cmd!r}")
        model, data, qd = self.model, self.data, self._qd
        self._place_obstacles(data.time + period)
        if self._servo_gain is not None:
            # The first substep's position and velocity stages were computed from this state already (mj_step1
            # at the end of the last period, mj_forward at reset) and depend on neither ctrl nor act: finish
            # it, run the others, and compute the new state's stages now, which the next period needs anyway;
            # contacts and poses are then current for the readers at no extra cost. mj_step1 + mj_step2 is
            # mj_step operation for operation (the obstacles, contype 0, act on nothing).
            mujoco.mj_step2(model, data)
            if n_substeps > 1:
                mujoco.mj_step(model, data, nstep=n_substeps - 1)
            mujoco.mj_step1(model, data)
            self._stale = None
            return data.ncon
        if self._camera_mocap >= 0:
            self._q_ref[:] = CameraRobot.integrate(self._q_ref, qd, period)
            self._place_camera()
            mujoco.mj_step(model, data, nstep=n_substeps)
        else:  # plain velocity actuators: the reference correction in Python, substep by substep
            for _ in range(n_substeps):
                self._q_ref += qd * self.dt
                data.ctrl[:] = qd + POSITION_GAIN * (self._q_ref - data.qpos[: self.nq])
                mujoco.mj_step(model, data)
        self._stale = "all"  # mj_step leaves the derived data of the start of its last substep: refreshed when read
        return self.n_contacts

    def _apply_command(self, qd_cmd: np.ndarray, period: float) -> bool:
        """The limited command into ``self._qd`` (the velocity interface), and for integrating servos their
        inputs (:func:`servo_inputs`); False when ``qd_cmd`` is not finite."""
        if self._servo_gain is not None:
            command = _servo_command if period > 0.0 else _servo_command_numpy  # which raises for period ≤ 0
            return command(qd_cmd, self._limits, self._q_ref, period, self._qd, self._ctrl, self._act)
        command = _velocity_interface if period > 0.0 else _velocity_interface_numpy
        return command(qd_cmd, self._limits, self._q_ref, period, self._qd)

    def _place_obstacles(self, t: float) -> None:
        """Every obstacle centre at time ``t`` (:func:`place_obstacles`), written into MjData."""
        if self._arm_mocap.size:
            self._place_arms(t)
        if not self._obstacle_mocap.size:
            return
        self._place_obstacles_into.call(*self._waypoints, t, self._centres)
        if not self._centres_in_place:
            self.data.mocap_pos[self._obstacle_mocap] = self._centres
        if self._arm_mocap.size:
            self._segments[: self._centres.shape[0], 0] = self._centres
            self._segments[: self._centres.shape[0], 1] = self._centres

    def _place_arms(self, t: float) -> None:
        """The arms' capsules at ``t`` into MjData (centre and the z axis along the capsule), and every obstacle's
        axis into :attr:`obstacle_segments_view` (the spheres' from their centres, placed after this)."""
        n = len(self.spec.obstacles)
        for i, arm in enumerate(self.spec.arms):
            arm.segments(t, out=self._segments[n + 3 * i: n + 3 * i + 3])
        for (a, b), mocap in zip(self._segments[n:], self._arm_mocap, strict=True):
            place_capsule(self.data, mocap, a, b)

    def _place_camera(self) -> None:
        T = q_to_pose(self._q_ref)
        self.data.mocap_pos[self._camera_mocap] = T[:3, 3]
        mujoco.mju_mat2Quat(self.data.mocap_quat[self._camera_mocap], T[:3, :3].ravel())

    # ------------------------------------------------------------------ rendering
    def render(self, width: int | None = None, height: int | None = None) -> np.ndarray:
        """(H, W, 3) uint8 eye-in-hand image (set MUJOCO_GL=egl when headless)."""
        width = int(width or self.spec.camera.width)
        height = int(height or self.spec.camera.height)
        r = self._renderer
        if r is None or (r.width, r.height) != (width, height):
            if r is not None:
                r.close()
            # one sample per pixel, at its centre: the midpoint rule of the pixel moments (eq. 5), and on the CPU
            # renderer several times cheaper than the 4 multisamples a model gets by default
            self.model.vis.quality.offsamples = 0
            # the offscreen buffer the frame's size: the CPU renderer works on (clears, resolves) all of it
            self.model.vis.global_.offwidth, self.model.vis.global_.offheight = width, height
            self._renderer = r = mujoco.Renderer(self.model, height=height, width=width)
        self._refresh()
        r.update_scene(self.data, camera=self._camera_id)
        return r.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _integrating_servo_gain(model: mujoco.MjModel) -> np.ndarray | None:
    """k_p = kp / kv (1/s) per joint when every actuator is an integrating velocity servo of joint ``a``
    (dyntype integrator, force = kp (act − q) − kv q̇, actearly); None for plain velocity actuators."""
    nu = model.nu
    if nu == 0:
        return None
    if not (np.all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_INTEGRATOR)
            and np.all(model.actuator_actearly) and np.all(model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
            and np.array_equal(model.actuator_trnid[:, 0], np.arange(nu))):
        return None
    kp = model.actuator_gainprm[:, 0]
    kv = -model.actuator_biasprm[:, 2]
    if not (np.all(kp > 0.0) and np.all(kv > 0.0) and np.allclose(model.actuator_biasprm[:, 1], -kp)
            and np.all(model.actuator_biasprm[:, 0] == 0.0)):
        raise EpisodeError("integrating actuators must be servos force = kp (act - q) - kv qdot with kp, kv > 0")
    if np.any(model.actuator_actlimited):
        raise EpisodeError("integrating velocity servos must not clamp their activation (actlimited)")
    return kp / kv


def time_bare_step(spec: SceneSpec, steps: int = 2000) -> float:
    """Median wall time (µs) of one bare ``mj_step`` of the scene of ``spec`` at rest (for benchmarks)."""
    model = build_scene(spec)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    samples = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data)
        samples[i] = time.perf_counter() - t0
    return float(np.median(samples) * 1e6)

