"""One episode: the control loop of ARCHITECTURE.md, from a composed config to logged arrays and metrics.

:class:`Episode` builds everything once (robot, world, camera, feature set, estimator, controller,
planner; the obstacle sensor per run); :meth:`Episode.run` is the loop. Per step: kinematics → camera
view → features and L̂ (eq. 29) → obstacle sensing and proximity (eqs. 20–22) → planner → controller
(eq. 24 or a baseline) → world. Nothing in the loop reads MuJoCo data except through :class:`vsrun.sim.world.World`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from vsrun import jit
from vsrun.control.controllers.base import ControllerContext, ControlOutput, make_controller
from vsrun.control.state import Interaction, StepState
from vsrun.episode.depth import ABSENT_M, DepthRecording, DepthSensor, depth_metrics
from vsrun.episode.metrics import episode_metrics
from vsrun.episode.sensor import ImageSensor, assumed_camera, is_convex
from vsrun.episode.spec import EpisodeSpec
from vsrun.episode.timeseries import SceneInfo, Timeseries
from vsrun.errors import ConfigError, FeatureError, VsrunError
from vsrun.planning.base import Planner, PlanningContext
from vsrun.planning.reference import FeatureReference, return_to_nominal
from vsrun.robot.model import load_robot
from vsrun.safety.distance import PairDistances, pair_distances, segment_pair_distances
from vsrun.safety.environment import environment_boxes
from vsrun.sensing import OracleSensor, TrackedSensor, make_sensor
from vsrun.sim.world import World
from vsrun.vision.camera import BEHIND_CAMERA, PinholeCamera
from vsrun.vision.estimator import InteractionEstimator, target_plane
from vsrun.vision.features import FeatureValue, get_feature_set
from vsrun.vision.noise import feature_covariance, noise_tolerance, points_jacobian
from vsrun.vision.symmetry import symmetry_order, symmetry_rotations

__all__ = ["PHASES", "EpisodeResult", "Episode", "Run", "run_episode", "build_robot", "camera_view", "target_plane"]

PHASES = ("kinematics", "features", "distance", "planner", "controller", "physics", "logging")
PLANNER_NU2_MIN = 1e-3  # below this ν2 there is no interaction: the planner is idle


@dataclass(slots=True)
class EpisodeResult:
    metrics: dict[str, Any]
    timeseries: Timeseries
    scene: SceneInfo
    phase_seconds: np.ndarray | None  # (steps, len(PHASES)) wall time per phase, when profiled
    frames: tuple[np.ndarray, list[bytes]] | None = None  # rendered frames (times, JPEG), camera.source=image
    spec: EpisodeSpec | None = None  # what ran (the snapshot figure rebuilds its scene)
    depth: DepthRecording | None = None  # what the depth sensor read, sensing=depth

    def frame(self):
        """The time series as a pandas DataFrame, one row per control step (the Parquet file's columns)."""
        from vsrun.episode.frame import timeseries_to_frame

        return timeseries_to_frame(self.timeseries, self.scene)


def build_robot(spec: EpisodeSpec):
    """The kinematics of the spec's robot: the arm (Pinocchio, with its camera mount) or the free camera."""
    if not spec.scene.is_arm:
        from vsrun.robot.camera_robot import CameraRobot

        return CameraRobot()
    return load_robot(camera_offset=list(spec.scene.camera.offset), path=spec.scene.model)


def camera_view(T_wc: np.ndarray, corners_world: np.ndarray, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image points and depths of world points seen from the camera pose ``T_wc``."""
    return camera.view(T_wc, corners_world)


class DesiredFeatures:
    """The desired features of every step (eq. 25): the nominal references, and during interaction the
    kept partition from the planner; after it, the kept values converge back to the nominal reference
    exponentially (gain γ1) from wherever the planner left them. Writes them into the step state.

    The planner's offset fades with the interaction: at every planning step the kept values are also pulled
    towards the nominal at the rate (1 − ν2) γ1, ṡ1_des = ṡ1_plan + (1 − ν2) (ṡ1_nom − γ1 (s1_des − s1_nom)).
    Held while ν2 ≈ 1 (the obstacle close), released as it falls, with no switch at the planner's threshold:
    an obstacle that stays at the edge of ν2's reach (a person's arm at rest, ν2 ~ 10⁻³) no longer holds the
    camera where the planner moved it.

    Buffers are allocated once and updated in place. When the kept features are the first rows of the
    full vector (``partitioned``), the kept desired values are those rows (views) and the full reference
    writes only the released rows. Once the references have reached their goal they are not evaluated
    again: their buffers hold it."""

    def __init__(self, full: FeatureReference, kept: FeatureReference, gamma1: float, dt: float,
                 partitioned: bool) -> None:
        self.kept, self.gamma1, self.dt = kept, gamma1, dt
        n, k = full.goal.shape[0], kept.goal.shape[0]
        self.s_des, self.s_des_dot = np.empty(n), np.empty(n)
        self.s1_nom, self.s1_nom_dot = np.empty(k), np.empty(k)
        kept.at(0.0, self.s1_nom, self.s1_nom_dot)
        if partitioned:
            self.full = FeatureReference(full.start[k:], full.goal[k:], full.duration)
            self.full_rows = slice(k, n)
            self.s1_des, self.s1_des_dot = self.s_des[:k], self.s_des_dot[:k]
        else:
            self.full, self.full_rows = full, slice(0, n)
            self.s1_des, self.s1_des_dot = np.empty(k), np.empty(k)
        self.s1_des[:] = self.s1_nom
        self.s1_des_dot[:] = 0.0
        self._pull, self._nom_dot = np.empty(k), np.empty(k)  # the release towards the nominal (buffers)
        self.planning = False
        self.settled = False
        self._return_to_nominal = jit.bind(return_to_nominal)  # of these buffers, γ1 and dt

    def update(self, state: StepState, planner: Planner,
               context: Callable[[np.ndarray], PlanningContext] | None) -> None:
        """Advance to ``state.t``; ``context`` (given while interacting) builds the planner's input."""
        if not self.settled:
            rows = self.full_rows
            self.full.at(state.t, self.s_des[rows], self.s_des_dot[rows])
            self.kept.at(state.t, self.s1_nom, self.s1_nom_dot)
            self.settled = self.full.settled(state.t) and self.kept.settled(state.t)
        if context is not None:
            if not self.planning:
                planner.reset(self.s1_des)
                self.planning = True
            plan = planner.update(context(self.s1_des))
            self.s1_des_dot[:] = plan.s1_des_dot
            self.s1_des[:] = plan.s1_des
            release = 1.0 - state.interaction.nu2
            if release > 0.0:
                np.multiply(self.s1_nom_dot, release, out=self._nom_dot)
                return_to_nominal(self.s1_des, self._pull, self.s1_nom, self._nom_dot, release * self.gamma1,
                                  self.dt)
                self.s1_des_dot += self._pull
        else:
            self.planning = False
            self._return_to_nominal.call(self.s1_des, self.s1_des_dot, self.s1_nom, self.s1_nom_dot, self.gamma1,
                                         self.dt)
        state.s_des, state.s_des_dot = self.s_des, self.s_des_dot
        state.s1_des, state.s1_des_dot = self.s1_des, self.s1_des_dot


@dataclass(slots=True)
class Run:
    """What changes over one run of an episode: its outputs, its step state, and what a step hands the next
    phase (the camera pose, the mean depth, the command)."""

    ts: Timeseries
    depth: np.ndarray  # (steps,) mean depth of the target per step
    desired: DesiredFeatures
    state: StepState
    s_des_nominal: np.ndarray
    error: np.ndarray  # s − s_des of the nominal task, for the divergence check (scratch)
    frame_times: list[float] = field(default_factory=list)
    frames: list[bytes] = field(default_factory=list)
    early_status: str | None = None
    early_reason: str = ""
    contact: str | None = None
    T_wc: np.ndarray | None = None
    mean_depth: float = 0.0
    interaction: Interaction | None = None
    out: ControlOutput | None = None
    # the obstacles as the controller sees them
    obstacle_sensor: OracleSensor | TrackedSensor | DepthSensor | None = None
    truth: np.ndarray | None = None  # (P, 3) view of the world's true obstacle points (centres or capsule ends)
    true_pairs: TruePairs | None = None  # the true distances, when the sensed ones are not (tracked, depth)
    stamps: list[float] = field(default_factory=lambda: [0.0] * (len(PHASES) + 1))  # clock at each phase's end


NOISE_SAMPLES = 64  # frames behind a region's noise covariance (camera.pixel_noise_std with the region)


class Episode:
    """Everything one episode needs, built once from the composed config."""

    def __init__(self, spec: EpisodeSpec) -> None:
        self.spec = spec
        self.robot = build_robot(spec)
        self.world = World(spec.scene)
        mount = spec.scene.camera
        self.camera = PinholeCamera.from_fovy(mount.fovy_deg, mount.width, mount.height)
        self.corners = self.world.target_corners_world
        arms = spec.scene.arms  # after the spheres, three capsules each
        self.radii = np.array([o.radius for o in spec.scene.obstacles] + [r for a in arms for r in a.radii],
                              dtype=float)
        self.capsule_obstacles = bool(arms)  # every obstacle as a capsule axis, the spheres as points
        # what the controller sees: the obstacles, or under depth sensing one capsule of occupied space per robot
        # capsule (vsrun.episode.depth), when there is an obstacle to see
        self.depth_sensing = spec.sensing.depth and self.radii.shape[0] > 0
        self.n_sensed = len(self.robot.capsule_radii) if self.depth_sensing else self.radii.shape[0]
        if self.depth_sensing and spec.controller.barriers.los:
            raise ConfigError("controller.barriers.los: the line-of-sight barrier needs each obstacle's radius, "
                              "which sensing=depth does not give")
        self.q_des = self._joint_vector(spec.q_des, "robot.q_des")
        self.q_init = self._joint_vector(spec.q_init, "robot.q_init")
        xy_des, Z_des = self.view_at(self.q_des)
        self.desired_xy = xy_des.copy()  # the desired view's points, for drawing
        # sets normalised by the desired view (a*, Z*, the orientation reference of "tc") bind it here
        self.feature_set = get_feature_set(spec.features).referenced(xy_des, Z_des)
        self.rng = np.random.default_rng(spec.seed)
        self.control_dt = 1.0 / spec.control_rate_hz
        self.steps = math.ceil(spec.duration_s * spec.control_rate_hz - 1e-9)
        self.sensor = self._image_sensor() if spec.sensor.source == "image" else None
        self.desired = self.features_at(self.q_des)
        self.symmetry_order = symmetry_order(spec.scene.target.local_corners())
        # the desired camera poses that see the desired image, one per symmetry rotation of the target
        self.goals = symmetry_rotations(self.corners, self.symmetry_order) @ self.robot.camera_pose()
        self.noise_tolerance = None  # with pixel noise: the error bound of vsrun.vision.noise
        if spec.sensor.pixel_noise_std > 0.0:
            if self.sensor is not None and self.sensor.kind == "region":
                cov = self._region_noise_covariance(Z_des)
            else:
                sigma = spec.sensor.pixel_noise_std / self.camera.intrinsics[:2]
                cov = feature_covariance(points_jacobian(self.feature_set, xy_des, Z_des), tuple(sigma))
            self.noise_tolerance = noise_tolerance(spec.metrics.convergence_tol, cov)
        self.params = spec.controller
        est = spec.estimator
        # a camera applies the depth source itself: its features carry the rows L̂ is built from
        self.estimator = InteractionEstimator(self.feature_set, est.mode, "true" if self.sensor else est.depth,
                                              desired=self.desired, z_des=est.z_des)
        # the features block's arrays, filled in place every step (observe, run): no allocation per step
        n_points = self.corners.shape[0]
        self.image_xy, self.image_Z = np.empty((n_points, 2)), np.empty(n_points)
        self.current_features = self.feature_set.allocate(n_points)
        n, k = self.desired.s.shape[0], self.desired.s1.shape[0]
        self.partitioned = tuple(self.desired.names1) == tuple(self.desired.names[:k])
        self.planner = spec.planner
        self.controller = make_controller(self.params, ControllerContext(
            n_features=n, n_kept=k, partitioned=self.partitioned, q_posture=self.q_des, q_min=self.robot.q_min,
            q_max=self.robot.q_max, qd_max=self.robot.qd_max, dt=self.control_dt, camera=self.camera,
            boxes=environment_boxes(self.world.model), n_obstacles=self.n_sensed,
            n_capsules=len(self.robot.capsule_radii), n_points=self.corners.shape[0],
            obstacle_radii=tuple(self.radii.tolist()), capsule_obstacles=self.capsule_obstacles))
        self.substeps = round(self.control_dt / spec.scene.physics_dt)
        self.pixel_noise = spec.sensor.pixel_noise_std
        self.ramp_s = spec.ramp_s
        self.plane_depth = est.depth == "plane"
        self.plane = np.empty(3)  # the target plane (A, B, C) of depth source "plane", refilled every step
        self.measured: FeatureValue | None = None  # the camera's features of this step (camera.source=image)
        # (column of PHASES, phase) in the order they run: the log of a step comes before its physics, and a
        # phase that returns False ends the episode there
        self._phases: tuple[tuple[int, Callable[[Run, int], bool | None]], ...] = (
            (0, self._kinematics), (1, self._features), (2, self._distance), (3, self._planner),
            (4, self._controller), (6, self._log), (5, self._physics))

    def _image_sensor(self) -> ImageSensor:
        """The rendering camera of ``camera.source=image`` (:mod:`vsrun.episode.sensor`)."""
        spec, sensor = self.spec, self.spec.sensor
        if sensor.features == "markers" and self.corners.shape[0] > 4:
            raise ConfigError("camera.source=image: the target has colour markers for 4 corners at most")
        if sensor.features == "region" and spec.features not in ("s", "s_prime"):
            raise ConfigError(f"camera.features=region: features={spec.features} is not a function of moments "
                              "(use s or s_prime, or camera.features=markers)")
        return ImageSensor(
            world=self.world, camera=self.camera,
            assumed=assumed_camera(self.camera, sensor.focal_scale, sensor.principal_offset_px),
            feature_set=self.feature_set, kind=sensor.features, timing=sensor.timing, depth=spec.estimator.depth,
            z_des=spec.estimator.z_des, corners_world=self.corners,
            convex=is_convex(spec.scene.target.local_corners()), control_dt=self.control_dt, steps=self.steps,
            pixel_noise_std=sensor.pixel_noise_std,
            rng=self.rng, occlusion_check=sensor.occlusion_check, occlusion_area_tol=sensor.occlusion_area_tol,
            occlusion_max_s=sensor.occlusion_max_s, frame_stride=sensor.frame_stride)

    def _region_noise_covariance(self, Z_des: np.ndarray) -> np.ndarray:
        """Σ_s of the region's features at the desired view under the edge noise and the pixel grid, by
        :data:`NOISE_SAMPLES` frames: each rendered with the camera moved by a uniform sub-pixel image shift
        (u, v) ~ U(−½, ½)² px (the noise keeps a camera at rest dithering that much, and the moments'
        discretisation error then varies like a noise of its own), its edge noisy. The edge noise has no
        closed-form propagation through the pixel sums."""
        robot, q, world = self.robot, self.q_des, self.world
        robot.update(q)
        J = robot.camera_jacobian()
        twist = np.zeros(6)
        samples = []
        for _ in range(NOISE_SAMPLES):
            twist[:2] = self.rng.uniform(-0.5, 0.5, 2) * float(Z_des.mean()) / self.camera.intrinsics[:2]
            dq = np.linalg.lstsq(J, twist, rcond=None)[0]  # once per episode: not the hot path
            world.reset(q + dq)
            robot.update(q + dq)
            samples.append(self.sensor.noisy_features(robot.camera_pose()))
        world.reset(q)
        robot.update(q)
        return np.cov(np.array(samples), rowvar=False)

    def _joint_vector(self, values: Any, key: str) -> np.ndarray:
        q = np.array(list(values), dtype=float)
        if q.shape != (self.robot.nq,):
            raise ConfigError(f"{key}: needs {self.robot.nq} values for robot {self.spec.scene.robot}, "
                              f"got {q.size}")
        if np.any(q < self.robot.q_min) or np.any(q > self.robot.q_max):
            raise ConfigError(f"{key}: outside the joint limits")
        return q

    def view_at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image points and depths of the target seen from configuration ``q`` (the robot is left at ``q``)."""
        self.robot.update(q)
        return camera_view(self.robot.camera_pose(), self.corners, self.camera)

    def features_at(self, q: np.ndarray) -> FeatureValue:
        """Features of the target seen from configuration ``q`` (true depths); rendered and measured there with
        ``camera.source=image``."""
        xy, Z = self.view_at(q)
        if self.sensor is not None:
            self.world.reset(q)
            return self.sensor.snapshot(self.robot.camera_pose(), Z)
        return self.feature_set.evaluate(points=xy, depths=Z)

    def scene_info(self) -> SceneInfo:
        c = self.camera
        boxes = [b for b in self.controller.ctx.boxes if np.isfinite(b.half).all()]
        return SceneInfo(
            target_corners_world=self.corners.copy(), obstacle_radii=self.radii.copy(),
            capsule_radii=np.asarray(self.robot.capsule_radii, dtype=float).copy(),
            capsule_names=list(self.robot.capsule_names), image_width=c.width, image_height=c.height,
            fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, feature_names=list(self.desired.names),
            kept_names=list(self.desired.names1), rho1=self.params.nu1.rho1, rho2=self.params.nu1.rho2,
            box_names=[b.name for b in boxes], box_centers=np.array([b.center for b in boxes]).reshape(-1, 3),
            box_half_sizes=np.array([b.half for b in boxes]).reshape(-1, 3),
            box_quaternions=np.array([b.quaternion_xyzw for b in boxes]).reshape(-1, 4),
            desired_points=self.desired_xy.copy(), desired_camera_pose=self.goals[0].copy(),
            solves_qp=self.controller.solves_qp,
        )

    def run(self, profile: bool = False, on_progress: Callable[[float], None] | None = None) -> EpisodeResult:
        """The control loop: :meth:`step` until the duration or a stop; ``on_progress(t)`` (if given) is called
        once per step with the simulated time. ``profile`` times every phase of every step (:data:`PHASES`)."""
        run = self.start()
        phases = np.zeros((self.steps, len(PHASES))) if profile else None
        for k in range(self.steps):
            if not self.step(run, k, None if phases is None else phases[k]):
                break
            if on_progress is not None:
                on_progress(self.world.time)
        return self.finish(run, phases)

    def start(self) -> Run:
        """A fresh run: the world and controller reset, the time series and the step state allocated."""
        robot = self.robot
        s_des_nominal = self.desired.s
        n, M = s_des_nominal.shape[0], self.radii.shape[0]
        start = self.features_at(self.q_init)
        desired = DesiredFeatures(FeatureReference(start.s, s_des_nominal, self.ramp_s),
                                  FeatureReference(start.s1, self.desired.s1, self.ramp_s),
                                  self.params.gains.gamma1, self.control_dt, self.partitioned)
        world = self.world
        world.reset(self.q_init)
        self.controller.reset()
        state = StepState(robot, self.n_sensed, self.control_dt)
        truth = (world.obstacle_segments_view if self.capsule_obstacles else world.obstacle_centres_view).reshape(-1, 3)
        if self.depth_sensing:
            obstacle_sensor = DepthSensor(self.spec.sensing, world, robot.capsule_radii,
                                          np.random.default_rng([self.spec.seed, 0xDE97]))
        else:
            obstacle_sensor = make_sensor(self.spec.sensing, truth.shape[0], self.spec.seed)
        obstacle_sensor.reset(truth)
        return Run(ts=Timeseries.allocate(self.steps, robot.nq, n, self.corners.shape[0], M,
                                          len(robot.capsule_radii), self.n_sensed),
                   depth=np.zeros(self.steps), desired=desired, state=state,
                   s_des_nominal=s_des_nominal, error=np.empty(n), obstacle_sensor=obstacle_sensor, truth=truth,
                   true_pairs=None if self.spec.sensing.oracle else TruePairs(M, len(robot.capsule_radii)))

    def step(self, run: Run, k: int, seconds: np.ndarray | None = None) -> bool:
        """Control step ``k``: its phases in order; False when the episode ends at it. With ``seconds`` (a row
        of len(PHASES)), the wall time of each phase is written there."""
        if seconds is None:
            for _, phase in self._phases:
                if phase(run, k) is False:
                    return False
            return True
        clock, stamps = time.perf_counter, run.stamps
        stamps[0] = clock()
        i = 0
        for _, phase in self._phases:
            go = phase(run, k)
            i += 1
            stamps[i] = clock()
            if go is False:
                return False
        for i, (column, _) in enumerate(self._phases):  # after the step: the stores are not timed
            seconds[column] = stamps[i + 1] - stamps[i]
        return True

    def _kinematics(self, run: Run, k: int) -> None:
        run.state.update_kinematics(self.world.time, self.world.q_view, self.world.q_reference_view)
        run.T_wc = self.robot.camera_pose(out=run.ts.camera_pose[k])  # logged where it is written

    def _features(self, run: Run, k: int) -> None:
        state = run.state
        xy, Z, margin, run.mean_depth, lost = self.observe(run.T_wc, k, run.frame_times, run.frames)
        state.xy, state.Z, state.fov_margin_px = xy, Z, margin
        try:
            if margin == -np.inf:
                raise FeatureError("the target is behind the camera")
            fv = self.measured if self.sensor else self.feature_set.evaluate_into(xy, Z, self.current_features)
            if fv is None:
                raise FeatureError(lost)
            plane = target_plane(run.T_wc, self.corners, self.plane) if self.plane_depth else None
            state.L_hat, state.L1_hat = self.estimator.estimate(fv, xy, Z, plane)
            state.s, state.s1 = fv.s, fv.s1
        except FeatureError as e:
            lost = f"features undefined at t = {self.world.time:.3f} s: {e}"
            state.s = state.s1 = None
        if lost and self.controller.needs_features and run.early_status is None:
            run.early_status, run.early_reason = "lost_features", lost

    def _distance(self, run: Run, k: int) -> None:
        state = run.state
        self.sense(state, run.obstacle_sensor, run.truth)
        if run.true_pairs is not None:  # the safety verdicts read the true geometry, the controller the sensed
            world = self.world
            run.true_pairs.update(state.ends, self.robot.capsule_radii, world.obstacle_segments_view
                                  if self.capsule_obstacles else world.obstacle_centres_view, self.radii,
                                  self.capsule_obstacles)
            sensor = run.obstacle_sensor
            if self.depth_sensing and sensor.frames and sensor.frames[-1].t == state.t:
                run.true_pairs.pairs.surface.min(axis=0, out=sensor.frames[-1].true)  # the frame's truth
        run.interaction = self.controller.prepare(state)

    def _planner(self, run: Run, k: int) -> None:
        state, ctl, depth = run.state, self.controller, run.mean_depth
        planning = state.features_valid and ctl.uses_planner and run.interaction.nu2 > PLANNER_NU2_MIN
        run.desired.update(state, self.planner,
                           (lambda s1: self.planning_context(state, depth, s1)) if planning else None)

    def _controller(self, run: Run, k: int) -> None:
        state, ctl = run.state, self.controller
        if state.features_valid or not ctl.needs_features:
            run.out = ctl.compute(state)
        else:
            run.out = ControlOutput(qd=np.zeros(self.robot.nq), nu1=0.0, nu2=run.interaction.nu2,
                                    visual_task_active=False)

    def _log(self, run: Run, k: int) -> bool:
        """The step's row of the time series, then the stop check: False once a stop is due."""
        ts, state = run.ts, run.state
        self.log(ts, k, state, run.out, run.s_des_nominal, run.error, run.true_pairs)
        # The obstacles' axes, true and sensed (a sphere: both ends at its centre), where the row does not
        # already hold them: spheres are obstacle_pos, and the oracle's estimate is the truth (_axes fills both
        # once, after the loop).
        if state.n_obstacles:
            if self.capsule_obstacles:
                ts.obstacle_axes[k] = self.world.obstacle_segments_view
            if not self.spec.sensing.oracle:
                # the depth sensor's obstacles are capsules whatever the truth is (one per robot capsule)
                ts.sensed_axes[k] = (state.segments if self.capsule_obstacles or self.depth_sensing
                                     else state.centers[:, None])
                ts.sensed_std[k] = state.obstacle_position_std
        run.depth[k] = run.mean_depth
        if run.early_status is None:
            if state.n_obstacles and ts.distance[k] < 0.0:
                run.early_status = "collision"
                touched = (state.pairs if run.true_pairs is None else run.true_pairs.pairs).closest_surface.argmin()
                run.early_reason = (f"robot link {ts.control_link[k]} touched obstacle {int(touched)} "
                                    f"at t = {self.world.time:.3f} s")
            elif self.controller.needs_features and state.features_valid and ts.feature_error[k] > 1e3:
                run.early_status = "diverged"
        if run.early_status is not None:
            if run.early_status == "diverged":
                run.early_reason = _diverged(self.world.time)
            return False
        return True

    def _physics(self, run: Run, k: int) -> bool:
        """The command to the simulator; False when it refuses it. A contact stops the episode at the next
        step's check (that step is still logged)."""
        world, qd = self.world, run.out.qd
        try:  # a non-finite command is refused here, before it reaches the simulator
            n_contacts = world.advance(qd, self.substeps)
        except VsrunError as e:
            run.early_status = "diverged"
            run.early_reason = str(e) if np.isfinite(qd).all() else _diverged(world.time)
            return False
        if n_contacts:  # the arm hit the table, the floor or itself: the command no longer moves it
            pairs = world.contacts()
            run.contact = environment_of(pairs)
            touching = ", ".join(f"{a}/{b}" for a, b in pairs)
            run.early_status, run.early_reason = "collision", f"contact {touching} at t = {world.time:.3f} s"
        return True

    def _axes(self, ts: Timeseries) -> None:
        """The obstacle axes that :meth:`_log` leaves to the end: the spheres' from their centres, and under
        oracle sensing the sensed ones from the true ones."""
        n = ts.n
        if not self.capsule_obstacles:
            ts.obstacle_axes[:n] = ts.obstacle_pos[:n, :, None]
        if self.spec.sensing.oracle:
            ts.sensed_axes[:n] = ts.obstacle_axes[:n]

    def finish(self, run: Run, phases: np.ndarray | None) -> EpisodeResult:
        """The metrics of the run and its result."""
        robot, ts = self.robot, run.ts
        self._axes(ts)
        metrics = episode_metrics(
            ts, q_min=robot.q_min, q_max=robot.q_max, qd_max=robot.qd_max, q_posture=self.q_des,
            camera_depth=run.depth[: ts.n],
            settings=replace(self.spec.metrics, safety_distance_m=self.params.nu1.rho2),
            early_status=run.early_status, early_reason=run.early_reason, environment_contact=run.contact,
            noise_tolerance=self.noise_tolerance, goals=self.goals,
        )
        if self.sensor is not None:
            metrics.update(self.sensor.metrics(metrics["converged"]))
        depth_sensor = run.obstacle_sensor if self.depth_sensing else None
        if depth_sensor is not None:
            metrics.update(depth_metrics(depth_sensor.frames, self.spec.sensing.roi_m))
        if phases is not None:  # the steps that ran every phase
            phases = phases[: max(ts.n - 1, 0)]
        frames = run.frames
        depth = depth_sensor.recording() if depth_sensor is not None else None
        return EpisodeResult(metrics=metrics, timeseries=ts, scene=self.scene_info(), phase_seconds=phases,
                             frames=(np.array(run.frame_times), frames) if frames else None, spec=self.spec,
                             depth=depth)

    def sense(self, state: StepState, sensor: OracleSensor | TrackedSensor | DepthSensor, truth: np.ndarray) -> None:
        """The obstacles as the sensor knows them now, into the step state (distances of eqs. 20–21, the
        obstacle velocity of V̇_rep: the sensor's, or the finite difference of its positions). The depth sensor
        reads the world itself, with the robot's capsules of now (its known geometry), never ``truth``."""
        t = state.t
        if sensor.due(t):
            sensor.measure(t, state.ends if isinstance(sensor, DepthSensor) else truth)
        estimate = sensor.estimate(t)
        if isinstance(sensor, DepthSensor):
            K = sensor.n_obstacles
            state.update_obstacle_segments(estimate.points.reshape(K, 2, 3), sensor.axes_radii,
                                           estimate.velocity.reshape(K, 2, 3))
        elif self.capsule_obstacles:
            M = self.radii.shape[0]
            v = None if estimate.velocity is None else estimate.velocity.reshape(M, 2, 3)
            state.update_obstacle_segments(estimate.points.reshape(M, 2, 3), self.radii, v)
        else:
            state.update_obstacles(estimate.points, self.radii, estimate.velocity)
        state.obstacle_position_std, state.obstacle_speed_std = estimate.position_std, estimate.speed_std
        state.obstacle_age_s = estimate.age_s

    def observe(self, T_wc: np.ndarray, step: int, frame_times: list[float],
                frames: list[bytes]) -> tuple[np.ndarray, np.ndarray, float, float, str]:
        """Image points, depths, FOV margin (px), mean depth of this step, and why the target is not seen ("" if
        it is).

        The points and depths are the episode's arrays ``image_xy``, ``image_Z``, overwritten every step. A
        corner behind the camera gives NaN points and a margin of −∞ (only a controller without vision,
        ``evade``, goes on from there)."""
        camera, xy, Z = self.camera, self.image_xy, self.image_Z
        margin, mean_depth = camera.view_into(T_wc, self.corners, xy, Z)
        if margin == -np.inf:
            xy.fill(np.nan)
            Z.fill(np.nan)
            why = f"t = {self.world.time:.3f} s: {BEHIND_CAMERA}"
            return xy, Z, margin, mean_depth, why
        lost = ""
        if self.sensor is not None:  # the camera's features (markers: its points into xy)
            self.measured, lost = self.sensor.observe(step, T_wc, xy, Z, frame_times, frames)
        elif self.pixel_noise > 0.0:
            noise = self.rng.normal(scale=self.pixel_noise, size=xy.shape)
            noise /= camera.intrinsics[:2]  # pixels → normalised coordinates
            xy += noise
        if self.sensor is not None or self.pixel_noise > 0.0:
            margin = camera.fov_margin_px(xy)  # of the measured points
        if margin < 0.0 and not lost:
            lost = f"a target corner left the field of view at t = {self.world.time:.3f} s"
        return xy, Z, margin, mean_depth, lost

    def planning_context(self, state: StepState, camera_depth: float, s1_des: np.ndarray) -> PlanningContext:
        """What the planner sees of the closest obstacle's interaction (its control point P, eq. 21–22)."""
        robot = self.robot
        m = int(state.distances.argmin())
        c = int(state.closest_capsule[m])
        return PlanningContext(
            t=state.t, dt=self.control_dt, nu2=state.interaction.nu2, s1=state.s1, s1_des=s1_des,
            variance_index=self.feature_set.variance_index, distance=float(state.distances[m]),
            P=state.pairs.point[m, c], O=state.centers[m], D=state.D[m],
            obstacle_velocity=state.obstacle_velocity[m], link=int(robot.capsule_link[c]),
            link_direction=robot.link_direction(c), joint_axis=robot.joint_axis(c), q=state.q,
            camera_depth=float(camera_depth), fov_margin_px=state.fov_margin_px, L1J=state.L1_hat.dot(state.J),
            J_P=state.closest_jacobian(m),
        )

    def log(self, ts: Timeseries, step: int, state: StepState, out: ControlOutput, s_nominal: np.ndarray,
            error: np.ndarray, true_pairs: TruePairs | None = None) -> None:
        """Row ``step`` of the time series: the state this command was computed from, and the command
        (``error``: scratch for s − s_nominal). The camera pose is written there by the kinematics. The
        distances are the true ones (``true_pairs``; None: the state's, which are then exact) beside the
        sensed ones."""
        ts.t[step] = state.t
        ts.q[step] = state.q
        ts.qd[step] = out.qd
        if state.s is not None:
            ts.s[step] = state.s
            np.subtract(state.s, s_nominal, out=error)
            ts.feature_error[step] = math.sqrt(error.dot(error))
        else:
            ts.s[step] = np.nan
            ts.feature_error[step] = np.nan
        ts.s_des[step] = state.s_des
        ts.nu1[step] = out.nu1
        ts.nu2[step] = out.nu2
        if state.n_obstacles:
            m = int(state.distances.argmin()) if state.n_obstacles > 1 else 0
            sensed = state.distances[m]
            ts.sensed_distance[step] = sensed if sensed < 0.5 * ABSENT_M else np.inf  # nothing sensed near
            pairs, centers = (state.pairs, state.centers) if true_pairs is None else (true_pairs.pairs,
                                                                                      true_pairs.centers)
            if true_pairs is not None:
                m = int(pairs.closest_surface.argmin())
            c = pairs.closest[m]
            ts.distance[step] = pairs.closest_surface[m]
            ts.control_link[step] = self.robot.capsule_link[c]
            ts.control_point[step] = pairs.point[m, c]
            ts.obstacle_pos[step] = centers
        ts.image_points[step] = state.xy
        ts.fov_margin_px[step] = state.fov_margin_px
        ts.capsules[step] = state.ends
        ts.active_barriers[step] = out.active_barriers
        ts.max_slack[step] = out.max_slack
        ts.qp_infeasible[step] = out.infeasible
        ts.n = step + 1

    def close(self) -> None:
        self.world.close()


class TruePairs:
    """The obstacle × capsule distances of the true geometry, when the controller sees sensed obstacles."""

    def __init__(self, n_obstacles: int, n_capsules: int) -> None:
        M, K = n_obstacles, n_capsules
        self.pairs = PairDistances.allocate(M, K)
        self.centers = np.zeros((M, 3))  # the centres, or each capsule's axis point closest to the robot
        self._axis_point, self._axis_param = np.zeros((M, K, 3)), np.zeros((M, K))

    def update(self, ends: np.ndarray, capsule_radii: np.ndarray, obstacles: np.ndarray, radii: np.ndarray,
               capsules: bool) -> None:
        """From the robot's capsules ``ends`` and the true obstacles (centres (M, 3), or axes (M, 2, 3))."""
        if capsules:
            segment_pair_distances(ends, capsule_radii, obstacles, radii, self.pairs, self._axis_point,
                                   self._axis_param)
            self.centers[:] = self._axis_point[np.arange(len(radii)), self.pairs.closest]
        else:
            self.centers[:] = obstacles  # a writable copy: the distance kernel takes no read-only view
            pair_distances(ends, capsule_radii, self.centers, radii, out=self.pairs)


def _diverged(t: float) -> str:
    return f"command or feature error diverged at t = {t:.3f} s"


def environment_of(contacts: list[tuple[str, str]]) -> str:
    """What the robot touched, from the geom names of the contacts: "table", "floor" or "self"."""
    names = {name for pair in contacts for name in pair}
    for env in ("table", "floor"):
        if env in names:
            return env
    return "self"


def run_episode(spec: EpisodeSpec, profile: bool = False,
                on_progress: Callable[[float], None] | None = None) -> EpisodeResult:
    """Build the episode of ``spec``, run it, release the simulator; the metrics and the time series."""
    episode = Episode(spec)
    try:
        return episode.run(profile=profile, on_progress=on_progress)
    finally:
        episode.close()
