"""One episode: the control loop of ARCHITECTURE.md, from a composed config to logged arrays and metrics.

:class:`Episode` builds everything once (robot, world, camera, feature set, estimator, controller,
planner); :meth:`Episode.run` is the loop. Per step: kinematics → camera view → features and L̂
(eq. 29) → proximity (eqs. 20–22) → planner → controller (eq. 24 or a baseline) → world. Nothing in
the loop reads MuJoCo data except through :class:`vsrun.sim.world.World`.
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vsrun.control.law import ControlOutput, SafeServoController, TaskInput
from vsrun.episode.metrics import episode_metrics
from vsrun.episode.spec import EpisodeSpec
from vsrun.episode.timeseries import SceneInfo, Timeseries
from vsrun.errors import ConfigError, FeatureError, VsrunError
from vsrun.planning.base import PlanningContext
from vsrun.planning.reference import FeatureReference
from vsrun.robot.model import load_robot
from vsrun.safety.distance import closest_points
from vsrun.sim.world import World
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.detect import detect_markers
from vsrun.vision.estimator import InteractionEstimator
from vsrun.vision.features import FeatureValue, get_feature_set

__all__ = ["PHASES", "EpisodeResult", "Episode", "run_episode", "build_robot", "camera_view", "target_plane"]

PHASES = ("kinematics", "features", "distance", "planner", "controller", "physics", "logging")
PLANNER_NU2_MIN = 1e-3  # below this ν2 there is no interaction: the planner is idle


@dataclass(slots=True)
class EpisodeResult:
    metrics: dict[str, Any]
    timeseries: Timeseries
    scene: SceneInfo
    phase_seconds: np.ndarray | None  # (steps, len(PHASES)) wall time per phase, when profiled
    frames: tuple[np.ndarray, list[bytes]] | None = None  # rendered frames (times, JPEG), camera.source=image

    def frame(self):
        """The time series as a pandas DataFrame, one row per control step (the Parquet file's columns)."""
        from vsrun.outputs.tables import timeseries_to_frame

        return timeseries_to_frame(self.timeseries, self.scene)


def build_robot(spec: EpisodeSpec):
    """The kinematics of the spec's robot: the arm (Pinocchio, with its camera mount) or the free camera."""
    if spec.scene.robot == "camera":
        from vsrun.robot.camera_robot import CameraRobot

        return CameraRobot()
    return load_robot(camera_offset=list(spec.scene.camera.offset), path=spec.model)


def camera_view(T_wc: np.ndarray, corners_world: np.ndarray, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image points and depths of world points seen from the camera pose ``T_wc``."""
    # camera-frame points: R_wcᵀ (X − p), written as a row-vector product
    points_cam = (corners_world - T_wc[:3, 3]) @ T_wc[:3, :3]
    return camera.project(points_cam)


def target_plane(T_wc: np.ndarray, corners_world: np.ndarray) -> np.ndarray:
    """(A, B, C) with 1/Z = A x + B y + C of the target plane in the camera frame (for ``depth=plane``)."""
    n_w = np.cross(corners_world[1] - corners_world[0], corners_world[2] - corners_world[0])
    n_c = T_wc[:3, :3].T @ (n_w / np.linalg.norm(n_w))
    d = float(n_c @ (T_wc[:3, :3].T @ (corners_world[0] - T_wc[:3, 3])))
    return n_c / d


class Episode:
    """Everything one episode needs, built once from the composed config."""

    def __init__(self, spec: EpisodeSpec) -> None:
        self.spec = spec
        self.robot = build_robot(spec)
        self.world = World(spec.scene)
        mount = spec.scene.camera
        self.camera = PinholeCamera.from_fovy(mount.fovy_deg, mount.width, mount.height)
        self.corners = self.world.target_corners_world
        self.radii = np.array([o.radius for o in spec.scene.obstacles], dtype=float)
        self.q_des = self._joint_vector(spec.q_des, "robot.q_des")
        self.q_init = self._joint_vector(spec.q_init, "robot.q_init")
        self.feature_set = get_feature_set(spec.features)
        self.desired = self.features_at(self.q_des)
        self.params = spec.controller
        est = spec.estimator
        self.estimator = InteractionEstimator(self.feature_set, est.mode, est.depth, desired=self.desired,
                                              z_des=est.z_des)
        n, k = self.desired.s.shape[0], self.desired.s1.shape[0]
        self.partitioned = tuple(self.desired.names1) == tuple(self.desired.names[:k])
        self.controller = SafeServoController(self.params, n, k, self.partitioned, q_posture=self.q_des,
                                              q_limits=(self.robot.q_min, self.robot.q_max))
        self.planner = spec.planner
        self.control_dt = 1.0 / spec.control_rate_hz
        self.substeps = round(self.control_dt / spec.scene.physics_dt)
        self.steps = math.ceil(spec.duration_s * spec.control_rate_hz - 1e-9)
        self.rng = np.random.default_rng(spec.seed)
        self.pixel_noise = spec.sensor.pixel_noise_std
        self.ramp_s = spec.ramp_s
        self.plane_depth = est.depth == "plane"
        self.from_image = spec.sensor.source == "image"
        # rendered frames kept for the recording (JPEG), at the decimated rate of its 3-D entities
        self.frame_stride = spec.sensor.frame_stride if spec.sensor.frame_stride > 0 else self.steps + 1
        if self.from_image and self.corners.shape[0] > 4:
            raise ConfigError("camera.source=image: the target has colour markers for 4 corners at most")

    def _joint_vector(self, values: Any, key: str) -> np.ndarray:
        q = np.array(list(values), dtype=float)
        if q.shape != (self.robot.nq,):
            raise ConfigError(f"{key}: needs {self.robot.nq} values for robot {self.spec.scene.robot}, "
                              f"got {q.size}")
        if np.any(q < self.robot.q_min) or np.any(q > self.robot.q_max):
            raise ConfigError(f"{key}: outside the joint limits")
        return q

    def features_at(self, q: np.ndarray) -> FeatureValue:
        """Features of the target seen from configuration ``q`` (true depths)."""
        self.robot.update(q)
        xy, Z = camera_view(self.robot.camera_pose(), self.corners, self.camera)
        return self.feature_set.evaluate(points=xy, depths=Z)

    def scene_info(self) -> SceneInfo:
        c = self.camera
        return SceneInfo(
            target_corners_world=self.corners.copy(), obstacle_radii=self.radii.copy(),
            capsule_radii=np.asarray(self.robot.capsule_radii, dtype=float).copy(),
            capsule_names=list(self.robot.capsule_names), image_width=c.width, image_height=c.height,
            fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, feature_names=list(self.desired.names),
            kept_names=list(self.desired.names1), rho1=self.params.nu1.rho1, rho2=self.params.nu1.rho2,
        )

    def run(self, profile: bool = False, on_progress: Callable[[float], None] | None = None) -> EpisodeResult:
        """The control loop; ``on_progress(t)`` (if given) is called once per step with the simulated time."""
        robot, world, camera, ctl = self.robot, self.world, self.camera, self.controller
        steps, nq, M = self.steps, robot.nq, self.radii.shape[0]
        s_des_nominal = self.desired.s
        s1_des_nominal = self.desired.s1
        n, k = s_des_nominal.shape[0], s1_des_nominal.shape[0]
        ts = Timeseries.allocate(steps, nq, n, self.corners.shape[0], M, len(robot.capsule_radii))
        depth = np.zeros(steps)
        phases = np.zeros((steps, len(PHASES))) if profile else None
        clock = time.perf_counter

        start = self.features_at(self.q_init)
        ref_full = FeatureReference(start.s, s_des_nominal, self.ramp_s)
        ref_kept = FeatureReference(start.s1, s1_des_nominal, self.ramp_s)
        world.reset(self.q_init)
        ctl.reset()
        s_des, s_des_dot = np.empty(n), np.empty(n)
        s1_nom, s1_nom_dot = np.empty(k), np.empty(k)
        ref_kept.at(0.0, s1_nom, s1_nom_dot)
        s1_des = s1_nom.copy()
        s1_des_dot = np.zeros(k)
        J = np.zeros((6, nq))
        distances, D = np.full(M, np.inf), np.zeros((M, 3))
        J_P, v_obs = np.zeros((M, 3, nq)), np.zeros((M, 3))
        prev_O: np.ndarray | None = None
        planning = False
        gamma1 = self.params.gains.gamma1
        use_planner = self.params.kind == "paper"
        early_status, early_reason = None, ""
        frame_times: list[float] = []
        frames: list[bytes] = []

        for step in range(steps):
            t0 = clock()
            q = world.q
            robot.update(q)
            T_wc = robot.camera_pose()
            robot.camera_jacobian(out=J)
            t1 = clock()

            xy, Z = camera_view(T_wc, self.corners, camera)
            if self.from_image:
                # Measured corners: colour markers in the rendered eye-in-hand frame; depths stay those of
                # the range sensor (the analytic ones).
                try:
                    image = world.render()
                    if step % self.frame_stride == 0:
                        frame_times.append(world.time)
                        frames.append(encode_jpeg(image))
                    xy = camera.to_normalized(detect_markers(image, len(xy)))
                except FeatureError as e:
                    early_status, early_reason = "lost_features", f"t = {world.time:.3f} s: {e}"
            if self.pixel_noise > 0.0:
                xy = xy + self.rng.normal(scale=self.pixel_noise, size=xy.shape) / np.array([camera.fx, camera.fy])
            margin = camera.fov_margin_px(xy)
            mean_depth = Z.sum() / Z.shape[0]
            if (Z <= 0.0).any() or margin < 0.0:
                early_status = "lost_features"
                early_reason = f"a target corner left the field of view at t = {world.time:.3f} s"
            try:
                fv = self.feature_set.evaluate(points=xy, depths=Z)
                plane = target_plane(T_wc, self.corners) if self.plane_depth else None
                L_hat, L1_hat = self.estimator.estimate(fv, xy, Z, plane)
            except FeatureError as e:
                early_status, early_reason = "lost_features", f"features undefined at t = {world.time:.3f} s: {e}"
                fv = None
            t2 = clock()

            O = world.obstacle_centers()
            prox = closest_points(robot, O, self.radii, jacobians=False)
            for i, p in enumerate(prox):
                distances[i], D[i] = p.distance, p.D
            if prev_O is not None:  # obstacle motion from the time variation of its position (V̇_rep)
                np.subtract(O, prev_O, out=v_obs)
                v_obs /= self.control_dt
            prev_O = O
            closest = int(distances.argmin()) if M else -1
            d_eff = ctl.effective_distances(distances, D, v_obs)
            nu2 = ctl.relaxation(d_eff)
            interacting = fv is not None and use_planner and nu2 > PLANNER_NU2_MIN
            # J_P (eq. 22) only where it is read: the obstacles the controller repels, the planner's closest
            need_J_P = ctl.repels(d_eff)
            if interacting:
                need_J_P[closest] = True
            for i in need_J_P.nonzero()[0].tolist():
                robot.point_jacobian(prox[i].capsule, prox[i].P, out=J_P[i])
            t3 = clock()

            now = world.time
            ref_full.at(now, s_des, s_des_dot)
            ref_kept.at(now, s1_nom, s1_nom_dot)
            if interacting:
                if not planning:
                    self.planner.reset(s1_des)
                    planning = True
                p = prox[closest]
                ctx = PlanningContext(
                    t=now, dt=self.control_dt, nu2=nu2, s1=fv.s1, s1_des=s1_des,
                    variance_index=tuple(self.feature_set.variance_index), distance=p.distance, P=p.P,
                    O=p.O, D=p.D, obstacle_velocity=v_obs[closest], link=p.link,
                    link_direction=robot.link_direction(p.capsule), joint_axis=robot.joint_axis(p.capsule),
                    q=q, camera_depth=mean_depth, fov_margin_px=margin, L1J=L1_hat @ J, J_P=J_P[closest],
                )
                plan = self.planner.update(ctx)
                s1_des_dot = plan.s1_des_dot
                s1_des = plan.s1_des
            else:
                # No interaction: the kept desired values follow the nominal reference, converging back
                # to it exponentially from wherever a planner left them.
                planning = False
                s1_des_dot = s1_nom_dot - gamma1 * (s1_des - s1_nom)
                s1_des = s1_des + s1_des_dot * self.control_dt
            if self.partitioned:
                s_des[:k] = s1_des
                s_des_dot[:k] = s1_des_dot
            t4 = clock()

            if fv is not None:
                x = TaskInput(s=fv.s, s_des=s_des, s_des_dot=s_des_dot,
                              s1=fv.s1, s1_des=s1_des, s1_des_dot=s1_des_dot, L_hat=L_hat, L1_hat=L1_hat, J=J,
                              q=q, distances=distances, D=D, J_P=J_P, obstacle_velocity=v_obs,
                              fov_margin_px=margin)
                out = ctl.compute(x)
            else:
                out = ControlOutput(qd=np.zeros(nq), nu1=0.0, nu2=nu2, visual_task_active=False)
            t5 = clock()

            # log the state this command was computed from
            ts.t[step] = world.time
            ts.q[step] = q
            ts.qd[step] = out.qd
            if fv is not None:
                ts.s[step] = fv.s
                e = fv.s - s_des_nominal
                ts.feature_error[step] = math.sqrt(e @ e)
            else:
                ts.s[step] = np.nan
                ts.feature_error[step] = np.nan
            ts.s_des[step] = s_des
            ts.nu1[step] = out.nu1
            ts.nu2[step] = out.nu2
            if M:
                ts.distance[step] = distances[closest]
                ts.control_link[step] = prox[closest].link
                ts.control_point[step] = prox[closest].P
                ts.obstacle_pos[step] = O
            ts.image_points[step] = xy
            ts.fov_margin_px[step] = margin
            ts.camera_pose[step] = T_wc
            robot.capsules(out=ts.capsules[step])
            depth[step] = mean_depth
            ts.n = step + 1
            t6 = clock()

            if early_status is None:
                if M and distances[closest] < 0.0:
                    early_status = "collision"
                    early_reason = (f"robot link {prox[closest].link} touched obstacle {closest} "
                                    f"at t = {world.time:.3f} s")
                elif not np.isfinite(out.qd).all() or (fv is not None and ts.feature_error[step] > 1e3):
                    early_status = "diverged"
                    early_reason = f"command or feature error diverged at t = {world.time:.3f} s"
            if early_status is not None:
                break
            try:
                world.step(out.qd, self.substeps)
            except VsrunError as e:
                early_status, early_reason = "diverged", str(e)
                break
            if world.n_contacts:  # the arm hit the table, the floor or itself: the command no longer moves it
                touching = ", ".join(f"{a}/{b}" for a, b in world.contacts())
                early_status, early_reason = "collision", f"contact {touching} at t = {world.time:.3f} s"
            t7 = clock()
            if on_progress is not None:
                on_progress(world.time)
            if phases is not None:
                phases[step] = (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t7 - t6, t6 - t5)

        metrics = episode_metrics(
            ts, q_min=robot.q_min, q_max=robot.q_max, qd_max=robot.qd_max, q_posture=self.q_des,
            camera_depth=depth[: ts.n],
            settings=replace(self.spec.metrics, safety_distance_m=self.params.nu1.rho2),
            early_status=early_status, early_reason=early_reason,
        )
        if phases is not None:
            phases = phases[: max(ts.n - 1, 0)]
        return EpisodeResult(metrics=metrics, timeseries=ts, scene=self.scene_info(), phase_seconds=phases,
                             frames=(np.array(frame_times), frames) if frames else None)

    def close(self) -> None:
        self.world.close()


def encode_jpeg(image: np.ndarray, quality: int = 85) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def run_episode(spec: EpisodeSpec, profile: bool = False,
                on_progress: Callable[[float], None] | None = None) -> EpisodeResult:
    """Build the episode of ``spec``, run it, release the simulator; the metrics and the time series."""
    episode = Episode(spec)
    try:
        return episode.run(profile=profile, on_progress=on_progress)
    finally:
        episode.close()
