import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import make_episode

import vsrun
from vsrun.errors import EpisodeError
from vsrun.outputs.tables import (
    kept_features,
    rotation_to_quaternion_wxyz,
    step_rows,
    timeseries_columns,
    timeseries_to_frame,
    write_timeseries,
)


def test_frame_columns(synthetic_episode):
    ts, scene = synthetic_episode
    ts.n = 250  # a partly filled buffer: only the filled rows are written
    df = timeseries_to_frame(ts, scene)
    assert len(df) == 250
    for name in ["time_s", "q_1", "q_7", "qd_7", "s_x_m", "s_des_mu20", "nu1", "nu2", "distance_m",
                 "control_link", "control_point_z_m", "feature_error", "corner_4_u_px", "corner_1_x",
                 "fov_margin_px", "camera_x_m", "camera_qw", "obstacle_1_z_m"]:
        assert name in df.columns
    assert df["control_link"].dtype == np.int64
    u = scene.fx * ts.image_points[:250, 1, 0] + scene.cx
    np.testing.assert_allclose(df["corner_2_u_px"], u)


def test_quaternions_match_rotations():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(500, 4))
    q[:4] = np.eye(4)  # each pivot branch, including half turns
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, :1]) + (q[:, :1] == 0)
    w, x, y, z = q.T
    R = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    np.testing.assert_allclose(rotation_to_quaternion_wxyz(R), q, atol=1e-12)


def test_parquet_roundtrip_is_deterministic(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    a = write_timeseries(ts, scene, tmp_path / "a.parquet")
    b = write_timeseries(ts, scene, tmp_path / "b.parquet")
    assert a.read_bytes() == b.read_bytes()
    pd.testing.assert_frame_equal(pd.read_parquet(a), timeseries_to_frame(ts, scene))
    assert b"vsrun.scene" in pq.read_schema(a).metadata
    with pytest.raises(EpisodeError, match="already exists"):
        write_timeseries(ts, scene, a)


@pytest.mark.parametrize("overrides", [
    [],  # case 1: moment features s', the LWR 4, one obstacle
    ["features=points", "robot=camera"],  # point features (eq. 3) on the free camera: 6 joints, 8 features
    ["scenario=free", "features=s"],  # no obstacle: no obstacle columns, distance inf, control_link -1
])
def test_parquet_reads_back_as_the_frame(overrides, tmp_path):
    result = vsrun.run_episode(vsrun.compose_spec("case1", ["record=off", *overrides]))
    ts, scene = result.timeseries, result.scene
    path = write_timeseries(ts, scene, tmp_path / "t.parquet")
    frame = timeseries_to_frame(ts, scene)
    pd.testing.assert_frame_equal(pd.read_parquet(path), frame)  # dtypes and the RangeIndex too
    assert list(frame.columns) == [name for name, _ in timeseries_columns(ts, scene)]
    schema = pq.read_schema(path)
    assert schema.names == list(frame.columns)  # plain columns for polars/DuckDB: no stored index
    assert b"pandas" in schema.metadata
    facts = json.loads(schema.metadata[b"vsrun.scene"])
    assert facts["feature_names"] == scene.feature_names and facts["kept_names"] == scene.kept_names
    assert facts["obstacle_radii"] == np.asarray(scene.obstacle_radii).tolist()


def test_parquet_bytes_do_not_depend_on_other_layouts(tmp_path):
    # The schema is cached per column layout: writing another layout in between changes nothing.
    one = make_episode(200)
    other = make_episode(200, nq=6, n_obstacles=2)
    first = write_timeseries(*one, tmp_path / "1.parquet").read_bytes()
    write_timeseries(*other, tmp_path / "2.parquet")
    assert write_timeseries(*one, tmp_path / "3.parquet").read_bytes() == first
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "2.parquet"), timeseries_to_frame(*other))


def test_kept_features_of_point_set(synthetic_episode):
    ts, scene = synthetic_episode
    scene.feature_names = [f"{c}_{k}" for k in range(1, 5) for c in "xy"]
    scene.kept_names = ["x_m", "y_m", "var_x", "var_y"]
    ts.s = ts.image_points.reshape(ts.s.shape[0], -1)
    names, s1, _ = kept_features(ts, scene)
    assert names == scene.kept_names
    np.testing.assert_allclose(s1[:, :2], ts.image_points.mean(axis=1))
    np.testing.assert_allclose(s1[:, 3], ts.image_points[..., 1].var(axis=1))
    scene.kept_names = ["x_m", "y_m", "a"]
    with pytest.raises(EpisodeError, match="not among the features"):
        kept_features(ts, scene)


def test_step_rows_end_on_last_row():
    assert step_rows(10, 3).tolist() == [0, 3, 6, 9]
    assert step_rows(11, 3).tolist() == [0, 3, 6, 9, 10]
    assert step_rows(1, 10).tolist() == [0]
