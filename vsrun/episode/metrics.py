"""Episode metrics: one flat, JSON-ready dict per episode, computed from the logged timeseries.

Key names are part of the public interface (metrics tables, sweeps): see ``METRIC_KEYS``. A metric that
has no value (no obstacle, unbounded joints of the free camera, features lost) is ``None`` (JSON ``null``),
never NaN or an infinity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vsrun.episode.pose import pose_error
from vsrun.episode.timeseries import Timeseries
from vsrun.errors import ConfigError

__all__ = ["METRIC_KEYS", "CAMERA_METRIC_KEYS", "DEPTH_METRIC_KEYS", "STATUSES", "MetricSettings", "episode_metrics",
           "convergence_time", "median_convergence_time"]

STATUSES = ("converged", "timeout", "lost_features", "collision", "diverged")

# the camera's (vsrun.episode.sensor): None with camera.source=model
CAMERA_METRIC_KEYS = ("camera_frames", "occluded_s", "occlusions", "max_feature_jump", "occlusion_recovered")
# the depth sensor's (vsrun.episode.depth): None without sensing=depth
DEPTH_METRIC_KEYS = ("depth_frames", "depth_error_median_m", "depth_error_p99_m", "depth_error_max_m",
                     "depth_unseen_share")

METRIC_KEYS = (
    "status", "reason", "final_error", "converged", "convergence_time_s", "min_distance_m",
    "safety_violated", "features_left_fov", "min_fov_margin_px", "relaxed_time_s", "resume_time_s",
    "peak_speed_ratio", "min_joint_limit_margin_rad", "duration_s", "steps", "interaction_start_s",
    "interaction_end_s", "min_distance_link", "max_camera_retraction_m", "max_camera_approach_m",
    "final_posture_error_rad", "environment_contact", "first_violation_time_s", "qp_infeasible_steps",
    "qp_first_infeasible_s", "convergence_rule", "noise_tolerance", "converged_fixed_tol",
    "convergence_time_fixed_tol_s", "target_symmetry_order", "pose_error_m", "pose_error_deg", "pose_reached",
) + CAMERA_METRIC_KEYS + DEPTH_METRIC_KEYS


@dataclass(frozen=True, slots=True)
class MetricSettings:
    convergence_tol: float = 1e-3  # on ||s - s_des||
    relaxed_nu2: float = 0.5  # "relaxed" means nu2 above this
    # rho2 of nu1: the distance that must never be crossed (the episode sets it from its controller)
    safety_distance_m: float = field(default=0.05, metadata={"config": False})
    pose_tol_m: float = 5e-3  # pose_reached: final camera position within this of a desired pose
    pose_tol_deg: float = 1.0  # ... and its rotation within this angle (modulo the target's symmetry)
    noise_window_s: float = 0.5  # with pixel noise: the window of the median error (vsrun.vision.noise)

    def __post_init__(self) -> None:
        for key in ("convergence_tol", "pose_tol_m", "pose_tol_deg", "noise_window_s"):
            value = getattr(self, key)
            if not value > 0.0:
                raise ConfigError(f"metrics.{key}: must be positive, got {value}")


def convergence_time(t: np.ndarray, error: np.ndarray, tol: float) -> float | None:
    """First time after which the error stays within ``tol`` to the end, or None.

    A non-finite error (features lost) is never within the tolerance.
    """
    within = error <= tol  # False for NaN, unlike ``not error > tol``
    if error.size == 0 or not within[-1]:
        return None
    outside = np.flatnonzero(~within)
    return float(t[0]) if outside.size == 0 else float(t[outside[-1] + 1])


def median_convergence_time(t: np.ndarray, error: np.ndarray, bound: float, window: int) -> float | None:
    """The convergence rule under noise: the first time after which the median of ``error`` over the last
    ``window`` steps stays within ``bound`` to the end (the time is the end of that first window), or None.

    A single noisy sample cannot decide it either way, as it does for :func:`convergence_time`; a window
    holding a non-finite error (features lost) is never within the bound."""
    if error.size < window:
        return None
    med = np.median(np.lib.stride_tricks.sliding_window_view(error, window), axis=1)
    return convergence_time(t[window - 1:], med, bound)


def _finite_or_none(value):
    """The one place that turns a metric without a value (NaN, ±inf) into None."""
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    return value


def episode_metrics(ts: Timeseries, *, q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray,
                    q_posture: np.ndarray, camera_depth: np.ndarray, settings: MetricSettings,
                    early_status: str | None = None, early_reason: str = "",
                    environment_contact: str | None = None, noise_tolerance: float | None = None,
                    goals: np.ndarray | None = None) -> dict:
    """Metrics of a finished (or stopped) episode; ``camera_depth`` (T,) is the target depth per step;
    ``environment_contact``: what the robot touched besides the obstacles ("table", "floor", "self").

    ``noise_tolerance`` (with pixel noise): convergence is judged by :func:`median_convergence_time` against
    it instead of by the fixed tolerance, whose verdict is reported beside (``converged_fixed_tol``).
    ``goals`` (K, 4, 4): the desired camera poses equivalent under the target's K-fold symmetry; the final
    camera pose is compared with the nearest (:func:`vsrun.episode.pose.pose_error`)."""
    ts = ts.trimmed()
    t = ts.t
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    err = ts.feature_error
    tol = settings.convergence_tol
    t_fixed = convergence_time(t, err, tol)
    n_window = max(1, round(settings.noise_window_s / dt)) if dt > 0.0 else 1
    t_conv = t_fixed if noise_tolerance is None else median_convergence_time(t, err, noise_tolerance, n_window)
    relaxed = ts.nu2 > settings.relaxed_nu2
    idx = np.flatnonzero(relaxed)
    t_start = float(t[idx[0]]) if idx.size else None
    t_end = float(t[idx[-1]]) if idx.size else None
    resume = None
    if t_end is not None and t_conv is not None:
        resume = max(0.0, t_conv - t_end)
    finite = np.isfinite(ts.distance)
    min_dist = float(np.min(ts.distance[finite])) if finite.any() else None
    min_link = int(ts.control_link[finite][np.argmin(ts.distance[finite])]) if finite.any() else None
    margin_q = np.minimum(ts.q - q_min, q_max - ts.q)
    retraction = approach = None
    if idx.size:  # camera depth change over the relaxed phase, from its start (the planner's lever)
        window = camera_depth[idx[0]: idx[-1] + 1] - camera_depth[idx[0]]
        retraction, approach = max(0.0, float(np.max(window))), max(0.0, -float(np.min(window)))

    violated = np.flatnonzero(ts.distance < settings.safety_distance_m)
    infeasible = np.flatnonzero(ts.qp_infeasible)

    if early_status is not None:
        status, reason = early_status, early_reason
    elif t_conv is not None and noise_tolerance is not None:
        status = "converged"
        reason = f"median ||s - s_des|| over {n_window} steps <= {noise_tolerance:.3g} (noise) from t = {t_conv:.3f} s"
    elif t_conv is not None:
        status, reason = "converged", f"||s - s_des|| <= {tol:g} from t = {t_conv:.3f} s"
    elif noise_tolerance is not None and err.size >= n_window:
        status = "timeout"
        reason = (f"median ||s - s_des|| over the last {n_window} steps = {np.median(err[-n_window:]):.3g} > "
                  f"{noise_tolerance:.3g} (noise) at the end")
    else:
        status = "timeout"
        reason = f"||s - s_des|| = {err[-1]:.3g} > {tol:g} at the end" if err.size else "no step ran"
    pose_m = pose_deg = None
    if goals is not None and ts.n:
        pose_m, pose_deg = pose_error(ts.camera_pose[-1], goals)
    metrics = {
        "status": status,
        "reason": reason,
        "final_error": float(err[-1]) if err.size else None,
        "converged": status == "converged",
        "convergence_time_s": t_conv,
        "min_distance_m": min_dist,
        "safety_violated": bool(min_dist is not None and min_dist < settings.safety_distance_m),
        "features_left_fov": bool(np.any(ts.fov_margin_px < 0.0)),
        "min_fov_margin_px": float(np.min(ts.fov_margin_px)) if ts.n else None,
        "relaxed_time_s": float(np.count_nonzero(relaxed) * dt),
        "resume_time_s": resume,
        "peak_speed_ratio": float(np.max(np.abs(ts.qd) / qd_max)) if ts.n else 0.0,
        "min_joint_limit_margin_rad": float(np.min(margin_q)) if ts.n else None,
        "duration_s": float(t[-1] + dt) if t.size else 0.0,
        "steps": int(ts.n),
        "interaction_start_s": t_start,
        "interaction_end_s": t_end,
        "min_distance_link": min_link,
        "max_camera_retraction_m": retraction,
        "max_camera_approach_m": approach,
        "final_posture_error_rad": float(np.linalg.norm(ts.q[-1] - q_posture)) if ts.n else None,
        "environment_contact": environment_contact,
        "first_violation_time_s": float(t[violated[0]]) if violated.size else None,
        "qp_infeasible_steps": int(infeasible.size),
        "qp_first_infeasible_s": float(t[infeasible[0]]) if infeasible.size else None,
        "convergence_rule": "fixed" if noise_tolerance is None else "noise",
        "noise_tolerance": noise_tolerance,
        "converged_fixed_tol": early_status is None and t_fixed is not None,
        "convergence_time_fixed_tol_s": t_fixed,
        "target_symmetry_order": None if goals is None else int(goals.shape[0]),
        "pose_error_m": pose_m,
        "pose_error_deg": pose_deg,
        "pose_reached": pose_m is not None and pose_m <= settings.pose_tol_m and pose_deg <= settings.pose_tol_deg,
        **dict.fromkeys(CAMERA_METRIC_KEYS),  # the loop fills them in when a camera renders
        **dict.fromkeys(DEPTH_METRIC_KEYS),  # and when a depth sensor reads
    }
    return {key: _finite_or_none(value) for key, value in metrics.items()}
