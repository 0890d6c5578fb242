"""The episode's time series as a table: the one definition of its columns (the Parquet file's, the
DataFrame's) and the conversions they need (pixel coordinates, camera quaternions)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from vsrun.episode.timeseries import SceneInfo, Timeseries

__all__ = ["image_points_px", "rotation_to_quaternion_wxyz", "timeseries_columns", "timeseries_to_frame"]


def image_points_px(image_points: np.ndarray, scene: SceneInfo) -> np.ndarray:
    """Normalised image coordinates (..., 2) → pixel coordinates (u right, v down) by the intrinsics."""
    return image_points * np.array([scene.fx, scene.fy]) + np.array([scene.cx, scene.cy])


def rotation_to_quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) → unit quaternions (..., 4) as (w, x, y, z) with w ≥ 0.

    Shepperd's method, vectorised: each row uses the largest of the four squared components as the
    pivot, so no division by a small number happens for any rotation.
    """
    m = R.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    d = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pivot = np.argmax(d, axis=1)
    q = np.empty((m.shape[0], 4))
    # 4*q_i*q_j products available from the matrix, per pivot.
    sym = {
        (0, 1): m[:, 2, 1] - m[:, 1, 2], (0, 2): m[:, 0, 2] - m[:, 2, 0], (0, 3): m[:, 1, 0] - m[:, 0, 1],
        (1, 2): m[:, 0, 1] + m[:, 1, 0], (1, 3): m[:, 0, 2] + m[:, 2, 0], (2, 3): m[:, 1, 2] + m[:, 2, 1],
    }
    for p in range(4):
        rows = pivot == p
        if not rows.any():
            continue
        diag = 1.0 + (2.0 * d[rows, p] - tr[rows] if p else tr[rows])
        qp = 0.5 * np.sqrt(diag)
        q[rows, p] = qp
        for o in range(4):
            if o != p:
                q[rows, o] = sym[min(p, o), max(p, o)][rows] / (4.0 * qp)
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    return q.reshape(*R.shape[:-2], 4)


def timeseries_columns(ts: Timeseries, scene: SceneInfo) -> list[tuple[str, np.ndarray]]:
    """The filled rows of ``ts`` as ordered ``(name, 1-D array)`` pairs: the one definition of the table's
    columns, used by :func:`timeseries_to_frame` and :func:`write_timeseries`.

    The arrays are float64 except ``control_link`` and ``active_barriers`` (int64) and ``qp_infeasible``
    (bool); many are strided views into ``ts``.
    """
    ts = ts.trimmed()
    cols: list[tuple[str, np.ndarray]] = [("time_s", ts.t)]
    cols += [(f"q_{j + 1}", ts.q[:, j]) for j in range(ts.q.shape[1])]
    cols += [(f"qd_{j + 1}", ts.qd[:, j]) for j in range(ts.qd.shape[1])]
    cols += [(f"s_{name}", ts.s[:, i]) for i, name in enumerate(scene.feature_names)]
    cols += [(f"s_des_{name}", ts.s_des[:, i]) for i, name in enumerate(scene.feature_names)]
    cols += [("feature_error", ts.feature_error), ("nu1", ts.nu1), ("nu2", ts.nu2), ("distance_m", ts.distance),
             ("sensed_distance_m", ts.sensed_distance), ("control_link", ts.control_link)]
    cols += [(f"control_point_{axis}_m", ts.control_point[:, a]) for a, axis in enumerate("xyz")]
    px = image_points_px(ts.image_points, scene)
    for c in range(ts.image_points.shape[1]):
        cols += [(f"corner_{c + 1}_x", ts.image_points[:, c, 0]), (f"corner_{c + 1}_y", ts.image_points[:, c, 1]),
                 (f"corner_{c + 1}_u_px", px[:, c, 0]), (f"corner_{c + 1}_v_px", px[:, c, 1])]
    cols += [("fov_margin_px", ts.fov_margin_px), ("active_barriers", ts.active_barriers),
             ("max_slack_px", ts.max_slack), ("qp_infeasible", ts.qp_infeasible)]
    cols += [(f"camera_{axis}_m", ts.camera_pose[:, a, 3]) for a, axis in enumerate("xyz")]
    quat = rotation_to_quaternion_wxyz(ts.camera_pose[:, :3, :3])
    cols += [(f"camera_q{axis}", quat[:, a]) for a, axis in enumerate("wxyz")]
    for o in range(ts.obstacle_pos.shape[1]):
        cols += [(f"obstacle_{o + 1}_{axis}_m", ts.obstacle_pos[:, o, a]) for a, axis in enumerate("xyz")]
    return cols


def timeseries_to_frame(ts: Timeseries, scene: SceneInfo) -> pd.DataFrame:
    """The filled rows of ``ts`` as a DataFrame of flat, named float/int columns (:func:`timeseries_columns`)."""
    return pd.DataFrame(dict(timeseries_columns(ts, scene)))
