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

from vsrun.episode.frame import image_points_px, rotation_to_quaternion_wxyz, timeseries_columns, timeseries_to_frame
from vsrun.episode.timeseries import SceneInfo, Timeseries
from vsrun.errors import EpisodeError
from vsrun.outputs.io import atomic_path

__all__ = [
    "image_points_px",
    "kept_features",
    "rotation_to_quaternion_wxyz",
    "step_rows",
    "timeseries_columns",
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


def _scene_facts(scene: SceneInfo) -> bytes:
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
    schema = pa.schema(list(schema), metadata={**schema.metadata, _SCENE_METADATA_KEY: _scene_facts(scene)})
    # pa.array wraps a contiguous column without copying; the strided views (q[:, j], ...) are copied.
    table = pa.Table.from_arrays([pa.array(a) for _, a in cols], schema=schema)
    with atomic_path(path, overwrite=overwrite, sync_dir=sync_dir) as tmp:  # sync_dir: see vsrun.outputs.io
        # Buffered: the writer's ~200 small writes and seeks (a few per column) become one write at close.
        with pa.output_stream(tmp, compression=None, buffer_size=_WRITE_BUFFER_BYTES) as sink:
            # Byte-stream-split floats (their exponent bytes side by side) compress well even with fast
            # LZ4, which writes faster than zstd (docs/performance.md).
            # Dictionaries would not pay: float columns hardly repeat a value.
            pq.write_table(table, sink, compression="lz4", use_dictionary=False,
                           use_byte_stream_split=float_names, write_statistics=True)
    return Path(path)
