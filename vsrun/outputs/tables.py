"""An episode's Timeseries as one flat table (one row per control step) and its Parquet file.

Column names are plain identifiers with units in the name where they are not obvious, so the file can be
read by pandas, polars or DuckDB without knowing vsrun. Joint, corner and obstacle indices are 1-based,
as in the paper (joint_1..joint_7).
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from vsrun.episode.timeseries import SceneInfo, Timeseries
from vsrun.errors import EpisodeError
from vsrun.outputs.io import atomic_path

__all__ = [
    "image_points_px",
    "kept_features",
    "rotation_to_quaternion_wxyz",
    "step_rows",
    "timeseries_to_frame",
    "write_timeseries",
]

_SCENE_METADATA_KEY = b"vsrun.scene"
_WRITE_BUFFER_BYTES = 1 << 20  # a case-1 file is ~0.5 MB: written in one go


def kept_features(ts: Timeseries, scene: SceneInfo) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The kept task s1 (names, values (T, k), desired values (T, k)), centroid first then variance.

    Moment feature sets contain their kept features, so they are columns of ``s``. The point feature
    set (x_1, y_1, ..., eq. 3) does not: there s1 is the centroid and variance of the points, eqs. (11)
    and (14), computed here from ``s`` and ``s_des``.

    Raises:
        EpisodeError: the kept features are neither in ``s`` nor derivable from image points.
    """
    names = list(scene.kept_names)
    if all(name in scene.feature_names for name in names):
        idx = [scene.feature_names.index(name) for name in names]
        return names, ts.s[:, idx], ts.s_des[:, idx]
    if len(names) != 4 or len(scene.feature_names) % 2:
        raise EpisodeError(f"kept features {names} are not among the features {scene.feature_names}")

    def centroid_variance(flat: np.ndarray) -> np.ndarray:
        p = flat.reshape(len(flat), -1, 2)
        m = p.mean(axis=1)
        return np.hstack([m, ((p - m[:, None]) ** 2).mean(axis=1)])

    return names, centroid_variance(ts.s), centroid_variance(ts.s_des)


def step_rows(n: int, stride: int) -> np.ndarray:
    """Every ``stride``-th row of ``n`` (n ≥ 1), always ending with the last one: final values matter."""
    rows = np.arange(0, n, stride)
    return rows if rows[-1] == n - 1 else np.append(rows, n - 1)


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


def _scene_metadata(scene: SceneInfo) -> bytes:
    facts = {
        "feature_names": scene.feature_names, "kept_names": scene.kept_names,
        "rho1": scene.rho1, "rho2": scene.rho2,
        "intrinsics": {"fx": scene.fx, "fy": scene.fy, "cx": scene.cx, "cy": scene.cy,
                       "width": scene.image_width, "height": scene.image_height},
        "target_corners_world": np.asarray(scene.target_corners_world).tolist(),
        "obstacle_radii": np.asarray(scene.obstacle_radii).tolist(),
        "capsule_names": scene.capsule_names, "capsule_radii": np.asarray(scene.capsule_radii).tolist(),
    }
    return json.dumps(facts, sort_keys=True).encode()


@functools.lru_cache(maxsize=8)
def _layout_schema(layout: tuple[tuple[str, str], ...]) -> tuple[pa.Schema, tuple[str, ...]]:
    """The Arrow schema of a column layout (``(name, numpy dtype string)`` pairs) and its float columns.

    pyarrow writes the pandas metadata (what lets ``pd.read_parquet`` give back the frame, dtypes and
    RangeIndex) from the column names and dtypes alone, so an empty frame of the layout gives the same
    schema as the full frame: built once per layout instead of converting every episode through pandas.
    """
    schema = pa.Schema.from_pandas(pd.DataFrame({name: np.empty(0, dtype) for name, dtype in layout}),
                                   preserve_index=False)
    return schema, tuple(f.name for f in schema if pa.types.is_floating(f.type))


def write_timeseries(ts: Timeseries, scene: SceneInfo, path: str | os.PathLike[str], *,
                     overwrite: bool = False, sync_dir: bool = True) -> Path:
    """Write the episode table to Parquet atomically, with the scene facts in the schema metadata.

    Same input gives a bit-identical file: the writer options are fixed and neither pandas nor Arrow
    puts a timestamp in the metadata (only library versions, which are fixed in one environment). The
    table is built from the columns directly, not through a DataFrame: ``pd.read_parquet`` still gives
    :func:`timeseries_to_frame`'s frame, from the pandas metadata of :func:`_layout_schema`.
    """
    cols = timeseries_columns(ts, scene)
    schema, float_names = _layout_schema(tuple((name, a.dtype.str) for name, a in cols))
    schema = schema.with_metadata({**schema.metadata, _SCENE_METADATA_KEY: _scene_metadata(scene)})
    # pa.array wraps a contiguous column without copying; the strided views (q[:, j], ...) are copied.
    table = pa.Table.from_arrays([pa.array(a) for _, a in cols], schema=schema)
    with atomic_path(path, overwrite=overwrite, sync_dir=sync_dir) as tmp:  # sync_dir: see vsrun.outputs.io
        # Buffered: the writer's ~200 small writes and seeks (a few per column) become one write at close.
        with pa.output_stream(tmp, compression=None, buffer_size=_WRITE_BUFFER_BYTES) as sink:
            # Byte-stream-split floats (their exponent bytes side by side) compress well even with fast
            # LZ4: for case 1, 2.5 x faster to write than zstd level 3 on plain floats, and 15 % smaller.
            # Dictionaries would not pay: float columns hardly repeat a value.
            pq.write_table(table, sink, compression="lz4", use_dictionary=False,
                           use_byte_stream_split=float_names, write_statistics=True)
    return Path(path)
