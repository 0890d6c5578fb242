"""The snapshot figure: instants picked from the logged series, frames rendered from the rebuilt scene
(a real, trimmed case-1 episode), and ``figures/snapshots.png`` written by the CLI."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from cli_helpers import SHORT, run_vsrun, stderr_lines
from conftest import make_episode
from PIL import Image

import vsrun
from vsrun.app.config import compose_config, snapshot_settings
from vsrun.errors import ConfigError, EpisodeError
from vsrun.outputs.figures import write_figures
from vsrun.outputs.snapshots import (
    SnapshotSettings,
    SnapshotView,
    render_snapshots,
    snapshot_figure,
    snapshot_instants,
)

PNG = b"\x89PNG\r\n\x1a\n"
CASE1_SHORT = ["scenario.duration_s=6.5"]  # the whole interaction (ν2 > 0.5 from 4.6 s to 6.3 s)


@pytest.fixture(scope="module")
def case1():
    spec = vsrun.compose_spec("case1", CASE1_SHORT)
    result = vsrun.run_episode(spec)
    return result, result.timeseries.trimmed()


def _red(frame: np.ndarray) -> np.ndarray:
    """Pixels of the obstacle's colour (red, g ≈ b), not the arm's orange (g well above b)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 1.5 * g + 20) & (np.abs(g - b) < 30)


def _orange(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 1.5 * g + 20) & (g > b + 30)


def test_instants_are_the_interaction_of_the_metrics(case1):
    result, ts = case1
    m = result.metrics
    instants = snapshot_instants(ts, result.spec.metrics.relaxed_nu2)
    assert [s.label for s in instants] == ["interaction start", "closest approach", "interaction end", "final"]
    start, closest, end, final = (s.index for s in instants)
    assert ts.t[start] == pytest.approx(m["interaction_start_s"])
    assert ts.t[end] == pytest.approx(m["interaction_end_s"])
    assert ts.distance[closest] == pytest.approx(m["min_distance_m"])
    assert start < closest < end < final == ts.n - 1


def test_instants_without_obstacles_or_given_times():
    ts, _ = make_episode(101, dt=0.01)
    ts.distance[:] = np.inf
    assert [s.index for s in snapshot_instants(ts, settings=SnapshotSettings(count=5))] == [0, 25, 50, 75, 100]
    picked = snapshot_instants(ts, settings=SnapshotSettings(times_s=(0.5, 0.1, 0.104, 9.0)))
    assert [s.index for s in picked] == [10, 50, 100]  # sorted, nearest step, once each, clamped to the end
    ts.distance[:] = 0.3  # an obstacle that never relaxes the task
    ts.distance[40] = 0.2
    ts.nu2[:] = 0.0
    assert [(s.index, s.label) for s in snapshot_instants(ts)] == [(0, "start"), (40, "closest approach"),
                                                                   (100, "final")]


def test_frames_differ_and_show_the_obstacle_and_the_whole_arm(case1):
    result, ts = case1
    instants = snapshot_instants(ts, result.spec.metrics.relaxed_nu2)
    frames = render_snapshots(ts, result.spec.scene, instants)
    view = SnapshotView()
    assert frames.shape == (4, view.height, view.width, 3) and frames.dtype == np.uint8
    assert np.array_equal(render_snapshots(ts, result.spec.scene, instants), frames)  # reruns: same bytes
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.mean(np.any(frames[i] != frames[j], axis=-1)) > 0.01, (i, j)
    # The same instants with the obstacle sent far away: what disappears is the obstacle, and it is red.
    gone = replace(ts, obstacle_pos=ts.obstacle_pos + 50.0)
    without = render_snapshots(gone, result.spec.scene, instants)
    closest = 1
    assert _red(frames[closest]).sum() - _red(without[closest]).sum() > 800
    for k in range(3):  # the interaction's three instants: the obstacle is in view
        assert np.any(frames[k] != without[k], axis=-1).sum() > 800, instants[k]
    for frame in frames:  # the arm is not cut off by the frame's border
        arm = _orange(frame)
        assert arm.sum() > 5000
        assert not (arm[0].any() or arm[-1].any() or arm[:, 0].any() or arm[:, -1].any())


def test_figure_has_one_captioned_frame_per_instant(case1):
    result, ts = case1
    instants = snapshot_instants(ts, result.spec.metrics.relaxed_nu2)
    frames = render_snapshots(ts, result.spec.scene, instants, SnapshotView(width=200, height=150))
    fig = snapshot_figure(ts, instants, frames)
    captions = [ax.get_xlabel() for ax in fig.axes]
    assert len(captions) == 4 and "obstacle (red)" in fig.texts[0].get_text()
    assert captions[1].startswith(f"t = {ts.t[instants[1].index]:.2f} s\n")
    assert f"d = {100 * result.metrics['min_distance_m']:.1f} cm" in captions[1]
    assert captions[1].endswith("(closest approach)")


def test_write_figures_adds_snapshots_and_never_overwrites(case1, tmp_path):
    result, ts = case1
    paths = write_figures(result.timeseries, result.scene, tmp_path, spec=result.spec)
    assert [p.name for p in paths][-1] == "snapshots.png" and len(paths) == 5
    data = paths[-1].read_bytes()
    assert data.startswith(PNG) and _png_width(paths[-1]) > 4 * 300
    with pytest.raises(EpisodeError, match="already exists"):
        write_figures(result.timeseries, result.scene, tmp_path, spec=result.spec)
    assert paths[-1].read_bytes() == data


def test_bad_settings_name_the_key():
    with pytest.raises(ConfigError, match="record.snapshots.distance"):
        SnapshotView(distance=0.0)
    with pytest.raises(ConfigError, match="record.snapshots.count"):
        SnapshotSettings(count=0)
    with pytest.raises(ConfigError, match="record.snapshots.times_s"):
        SnapshotSettings(times_s=(1.0, float("nan")))


def test_config_defaults_are_the_settings_defaults_and_overrides_reach_them():
    assert snapshot_settings(compose_config(None, [])) == SnapshotSettings()
    cfg = compose_config("case1", ["record.snapshots.times_s=[4,5.5,7]", "record.snapshots.azimuth=60"])
    settings = snapshot_settings(cfg)
    assert settings.times_s == (4.0, 5.5, 7.0) and settings.view.azimuth == 60.0


def _out_dir(proc) -> str:
    return proc.stdout.strip().splitlines()[-1].removeprefix("outputs: ")


def _png_width(path) -> int:
    with Image.open(path) as im:
        return im.size[0]


def test_cli_writes_snapshots_unless_figures_are_off(tmp_path):
    proc = run_vsrun("case1", *CASE1_SHORT, "record=off", cwd=tmp_path)
    png = tmp_path / _out_dir(proc) / "figures" / "snapshots.png"
    assert png.is_file() and png.read_bytes().startswith(PNG), proc.stderr
    assert _png_width(png) > 4 * 300  # four frames of 3 in at 120 dpi (360 px) side by side
    proc = run_vsrun("case1", "scenario.duration_s=0.5", "record=off", "record.figures=false", cwd=tmp_path)
    assert not (tmp_path / _out_dir(proc) / "figures").exists(), proc.stderr


def test_cli_bad_snapshot_value_is_one_line(tmp_path):
    proc = run_vsrun("case1", *SHORT, "record.snapshots.distance=0", cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("vsrun: error:") and "record.snapshots.distance" in lines[0]
    assert not (tmp_path / "outputs").exists()


def test_figure_without_obstacles_says_so():
    ts, _ = make_episode(50)
    ts.distance[:] = np.inf
    instants = snapshot_instants(ts, settings=SnapshotSettings(count=3))
    fig = snapshot_figure(ts, instants, np.zeros((3, 30, 40, 3), dtype=np.uint8))
    assert fig.texts[0].get_text() == "Third-person view"
    assert all(ax.get_xlabel().endswith("no obstacle") for ax in fig.axes)


def test_arm_is_posed_by_its_motion_at_each_instant():
    """An arm scenario renders (its capsules placed from the arm's own motion at each instant): the reaching
    arm is in the closest-approach frame, and gone from the same frame of a scene without it."""
    spec = vsrun.compose_spec("case1", ["scenario=arm_reach", "scenario.duration_s=5", "controller=qp"])
    result = vsrun.run_episode(spec)
    ts = result.timeseries.trimmed()
    instants = snapshot_instants(ts, spec.metrics.relaxed_nu2)
    frames = render_snapshots(ts, spec.scene, instants)
    bare = replace(ts, obstacle_pos=ts.obstacle_pos[:, :0], distance=np.full_like(ts.distance, np.inf))
    no_arm = render_snapshots(bare, replace(spec.scene, arms=[]), instants)
    closest = [s.label for s in instants].index("closest approach")
    assert np.any(frames[closest] != no_arm[closest], axis=-1).sum() > 2000
