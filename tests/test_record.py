import json
import re
import signal
import socket
import subprocess
import time
from collections import Counter

import numpy as np
import pandas as pd
import pytest
import rerun as rr
from cli_helpers import run_vsrun, stderr_lines
from recordings import chunks_of, latest, view_names

from vsrun.errors import ConfigError, EpisodeError
from vsrun.outputs.record import CONNECT_TIMEOUT_S, write_recording
from vsrun.outputs.view import rerun_executable, verify_recording


@pytest.fixture(autouse=True)
def strict_rerun():
    # Data Rerun cannot log raises instead of being dropped with a warning.
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def test_saved_recording_verifies(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    path = write_recording(ts, scene, tmp_path / "episode.rrd", decimate=7)
    assert path == tmp_path / "episode.rrd"
    verify_recording(path)
    assert [p.name for p in tmp_path.iterdir()] == ["episode.rrd"]


def test_recordings_in_one_process_are_separate(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    small = write_recording(ts, scene, tmp_path / "a.rrd", application_id="a", decimate=1)
    ts.n = 100
    smaller = write_recording(ts, scene, tmp_path / "b.rrd", application_id="b", decimate=1)
    verify_recording(small)
    verify_recording(smaller)
    assert smaller.stat().st_size < small.stat().st_size


def test_no_obstacle_and_no_control_point(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    ts.distance[:] = float("inf")
    ts.control_link[:] = -1
    ts.obstacle_pos = ts.obstacle_pos[:, :0]
    scene.obstacle_radii = scene.obstacle_radii[:0]
    verify_recording(write_recording(ts, scene, tmp_path / "free.rrd"))


def test_refusals(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    assert write_recording(ts, scene, tmp_path / "x.rrd", mode="off") is None
    assert not (tmp_path / "x.rrd").exists()
    with pytest.raises(ConfigError, match="record mode"):
        write_recording(ts, scene, tmp_path / "x.rrd", mode="stream")
    with pytest.raises(ConfigError, match="decimate"):
        write_recording(ts, scene, tmp_path / "x.rrd", decimate=0)
    with pytest.raises(ConfigError, match="needs a path"):
        write_recording(ts, scene, None)
    (tmp_path / "x.rrd").write_bytes(b"keep")
    with pytest.raises(EpisodeError, match="already exists"):
        write_recording(ts, scene, tmp_path / "x.rrd")
    assert (tmp_path / "x.rrd").read_bytes() == b"keep"


def _free_port() -> int:
    with socket.socket() as s:  # bound then closed: nothing listens there
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_CHUNK = re.compile(r"with (\d+) rows .* - (/(?:world|plots)\S*) - data columns: \[(.*)\]")


def _datachunks_of(path) -> Counter:
    """(rows, entity, columns) of every data chunk of a recording, read back by Rerun's own CLI (works
    on a stream saved by a server, which has no RRD footer)."""
    proc = subprocess.run([rerun_executable(), "rrd", "print", str(path)], capture_output=True, text=True,
                          check=True)
    return Counter(m.groups() for line in proc.stdout.splitlines() if (m := _CHUNK.search(line)))


def test_connect_streams_the_whole_recording_to_a_server(synthetic_episode, tmp_path):
    """A local Rerun server (`rerun --save`: a headless gRPC server writing what it receives) gets every
    chunk of the episode that record=save writes to a file."""
    ts, scene = synthetic_episode
    port, received = _free_port(), tmp_path / "received.rrd"
    server = subprocess.Popen([rerun_executable(), "--port", str(port), "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while True:  # until it listens
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert server.poll() is None and time.monotonic() < deadline, "the Rerun server did not start"
                time.sleep(0.1)
        assert write_recording(ts, scene, mode="connect", url=f"rerun+http://127.0.0.1:{port}/proxy") is None
        time.sleep(0.5)  # the server writes what it got
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=120)  # it flushes what it received first; slow on a loaded machine
    saved = _datachunks_of(write_recording(ts, scene, tmp_path / "saved.rrd"))
    got = _datachunks_of(received)
    assert ("300", "/plots/distance/distance", "Scalars:scalars") in got  # every step's distance arrived
    assert got == saved and len(saved) > 20


def test_connect_to_nothing_fails_at_once_in_one_line(synthetic_episode):
    ts, scene = synthetic_episode
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    t0 = time.monotonic()
    with pytest.raises(EpisodeError, match=f"record=connect: nothing listens at {re.escape(url)}") as e:
        write_recording(ts, scene, mode="connect", url=url)
    assert time.monotonic() - t0 < CONNECT_TIMEOUT_S  # refused, not retried for seconds
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="record.url"):
        write_recording(ts, scene, mode="connect", url="rerun+http://127.0.0.1/proxy")


def test_cli_connect_to_nothing_names_the_recording_and_keeps_the_episode(tmp_path):
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    out = tmp_path / "run"
    proc = run_vsrun("case1", "scenario.duration_s=0.2", "record.figures=false", "record=connect",
                     f"record.url={url}", f"hydra.run.dir={out}", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr  # the short episode's own outcome (timeout)
    assert stderr_lines(proc) == [
        f"vsrun: output recording (record=connect) failed: EpisodeError: record=connect: nothing listens at {url} "
        "(Connection refused); start a viewer (`rerun`) or a server (`rerun --serve-grpc`) there, or record to a "
        "file (record=save)",
        "vsrun: episode ended with status timeout: ||s - s_des|| = 0.319 > 0.001 at the end"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "timeout" and "nothing listens" in metrics["failed_outputs"]
    assert (out / "timeseries.parquet").is_file()


def test_rendered_frames_are_recorded(synthetic_episode, tmp_path):
    import numpy as np

    from vsrun.episode.sensor import encode_jpeg

    ts, scene = synthetic_episode
    rng = np.random.default_rng(0)
    shape = (scene.image_height, scene.image_width, 3)
    # noise: JPEGs that the recording's own compression cannot shrink, so their bytes must all be there
    jpegs = [encode_jpeg(rng.integers(0, 256, shape, dtype=np.uint8)) for _ in range(3)]
    frames = (np.array([0.0, 0.1, 0.2]), jpegs)
    plain = write_recording(ts, scene, tmp_path / "plain.rrd")
    with_frames = write_recording(ts, scene, tmp_path / "frames.rrd", frames=frames)
    verify_recording(with_frames)
    assert with_frames.stat().st_size > plain.stat().st_size + 0.9 * sum(map(len, jpegs))


def test_sensed_distance_is_plotted_beside_the_true_one_when_they_differ(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode

    def entities(path):
        out = subprocess.run([rerun_executable(), "rrd", "print", str(path)], capture_output=True, text=True,
                             check=True).stdout
        return {line.split("plots/distance/")[1].split()[0].strip("'\",") for line in out.splitlines()
                if "plots/distance/" in line}

    assert "sensed" not in entities(write_recording(ts, scene, tmp_path / "oracle.rrd"))  # the same: one line
    ts.sensed_distance[:] = ts.distance + 0.01
    assert {"distance", "sensed", "rho"} <= entities(write_recording(ts, scene, tmp_path / "tracked.rrd"))


def test_cli_recording_holds_scene_metadata_desired_points_and_growing_paths(tmp_path):
    """`vsrun case1` with the default controller (paper, no QP): the scene, the desired view, the episode's facts,
    paths that hold at t only what happened up to t, and no Barrier QP plot."""
    out = tmp_path / "run"
    proc = run_vsrun("case1", "scenario.duration_s=1.5", "record.figures=false", f"hydra.run.dir={out}", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr  # the short episode's own outcome (timeout)
    chunks = chunks_of(out / "recording.rrd")
    for entity in ("/world/robot", "/world/obstacles", "/world/target", "/world/environment", "/world/camera",
                   "/world/camera/image/corners", "/world/camera/image/trajectories", "/world/camera/image/desired",
                   "/world/desired_camera", "/world/camera_path", "/episode/summary", "/plots/distance/distance"):
        assert entity in chunks, entity
    assert "/plots/qp" not in chunks and "/world/sensed/obstacles" not in chunks  # no QP, oracle sensing
    assert "Barrier QP" not in view_names(out / "recording.rrd") and "Scene" in view_names(out / "recording.rrd")

    props = {k: latest(chunks, "/__properties/episode", k) for k in ("case", "controller", "features", "sensing",
                                                                       "status", "min_distance_m")}
    assert props["case"] == ["case1"] and props["controller"] == ["paper"] and props["features"] == ["s_prime"]
    assert props["sensing"] == ["oracle"] and props["status"] == ["timeout"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert props["min_distance_m"] == [pytest.approx(metrics["min_distance_m"])]
    summary = latest(chunks, "/episode/summary", "TextDocument:text")[0]
    assert "case1 · paper · timeout" in summary

    # the desired points: the view whose features are s* (their centroid is s*'s x_m, y_m)
    frame = pd.read_parquet(out / "timeseries.parquet")
    desired = np.array(latest(chunks, "/world/camera/image/desired", "Points2D:positions"))
    intrinsics = np.array(latest(chunks, "/world/camera/image", "Pinhole:image_from_camera")).reshape(3, 3).T
    xy = (desired - intrinsics[:2, 2]) / np.diag(intrinsics)[:2]
    assert desired.shape == (4, 2)
    assert xy.mean(axis=0) == pytest.approx(frame[["s_des_x_m", "s_des_y_m"]].to_numpy()[-1], abs=1e-3)

    t = frame["time_s"].to_numpy()
    px = np.stack([frame[[f"corner_{c}_u_px", f"corner_{c}_v_px"]].to_numpy() for c in (1, 2, 3, 4)], axis=1)
    early = latest(chunks, "/world/camera/image/trajectories", "LineStrips2D:strips", 0.3)
    late = latest(chunks, "/world/camera/image/trajectories", "LineStrips2D:strips", t[-1])
    for c in range(4):
        path = np.array(early[c])
        # every vertex is where corner c was at some step up to 0.3 s, and it ends where it is at 0.3 s
        d = np.linalg.norm(path[:, None] - px[None, :, c], axis=-1)
        assert np.all(t[d.argmin(axis=1)] <= 0.3 + 1e-9) and d.min(axis=1).max() < 1e-3
        assert np.linalg.norm(path[-1] - px[np.flatnonzero(t <= 0.3 + 1e-9)[-1], c]) < 1e-3
        assert np.linalg.norm(np.array(late[c])[-1] - px[-1, c]) < 1e-3 and len(late[c]) > len(early[c])
    camera_path = np.array(latest(chunks, "/world/camera_path", "LineStrips3D:strips", 0.3)[0])
    assert np.linalg.norm(camera_path[-1] - frame[["camera_x_m", "camera_y_m", "camera_z_m"]].to_numpy()[30]) < 1e-6


def test_cli_recording_of_a_qp_controller_with_a_sensed_arm_and_the_camera_in_the_loop(tmp_path):
    """`controller=qp` (a barrier QP: its plot), a human arm (capsules, not spheres) seen by a tracker (the
    estimate and its uncertainty beside the truth, the sensed distance beside the true one), and the camera in
    the loop (the rendered frames, segmented region tinted, in the image plane)."""
    out = tmp_path / "run"
    proc = run_vsrun("case1", "controller=qp", "scenario=arm_reach", "sensing=tracked", "camera=image30",
                     "scenario.duration_s=1.0", "record.figures=false", f"hydra.run.dir={out}", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr  # timeout: too short to converge
    path = out / "recording.rrd"
    chunks = chunks_of(path)
    assert "/plots/qp" in chunks and "Barrier QP" in view_names(path)
    assert latest(chunks, "/__properties/episode", "controller") == ["qp"]
    assert latest(chunks, "/__properties/episode", "sensing") == ["tracked"]
    assert latest(chunks, "/__properties/episode", "camera") == ["image (region)"]
    lengths = np.array(latest(chunks, "/world/obstacles", "Capsules3D:lengths", 0.5))
    assert len(lengths) == 3 and np.all(lengths > 0.05)  # upper arm, forearm, hand: capsules
    truth = np.array(latest(chunks, "/world/obstacles", "Capsules3D:translations", 0.5))
    sensed = np.array(latest(chunks, "/world/sensed/obstacles", "Capsules3D:translations", 0.5))
    assert sensed.shape == truth.shape and 0.0 < np.abs(sensed - truth).max() < 0.1  # an estimate, near the truth
    sigma = np.array(latest(chunks, "/world/sensed/uncertainty", "Ellipsoids3D:half_sizes", 0.5))
    assert sigma.shape == (6, 3) and np.all(sigma > 0.0)  # 3σ around each estimated capsule end
    assert "/plots/distance/sensed" in chunks and "/plots/distance/distance" in chunks
    assert latest(chunks, "/world/camera/image/rgb", "EncodedImage:blob", 0.5) is not None


def test_a_sensing_logger_gets_the_stream_and_a_sensing_view(synthetic_episode, tmp_path):
    """What an obstacle sensor saw is logged by the caller's ``sensing`` function under sensing/**, and shown in
    the Sensing view, which only such a recording has."""
    ts, scene = synthetic_episode

    def depth(rec):
        rec.set_time("time", duration=0.1)
        rec.log("sensing/depth", rr.DepthImage(np.full((4, 6), 1.5, dtype=np.float32), meter=1.0))

    path = write_recording(ts, scene, tmp_path / "depth.rrd", sensing=depth)
    assert "/sensing/depth" in chunks_of(path) and "Sensing" in view_names(path)
    assert "Sensing" not in view_names(write_recording(ts, scene, tmp_path / "plain.rrd"))


def test_an_episode_is_recorded_with_its_depth_frames_thinned_to_the_decimation(synthetic_episode, tmp_path):
    """record_episode (a single run's recording and a campaign's worst passes alike) logs what the depth sensor
    read beside the scene, its 30 Hz frames thinned to the interval of the 3-D entities (decimate control
    steps), and the facts it is given first among the properties."""
    from vsrun.episode.depth import DepthFrame, DepthRecording
    from vsrun.episode.loop import EpisodeResult
    from vsrun.outputs.record import record_episode
    from vsrun.outputs.settings import RecordSettings

    ts, scene = synthetic_episode  # 300 steps of 1 ms
    frames = [DepthFrame(t=float(t), depth_mm=np.full((3, 4), 1500, dtype=np.uint16),
                         points=np.full((2, 3), 0.5, dtype=np.float32), sensed=np.zeros(1), true=np.zeros(1))
              for t in np.arange(10) / 30.0]
    depth = DepthRecording(origin=np.zeros(3), rotation=np.eye(3), focal_px=100.0, width=4, height=3, frames=frames)
    result = EpisodeResult(metrics={"status": "timeout"}, timeseries=ts, scene=scene, phase_seconds=None, depth=depth)
    counts = {}
    for decimate in (1, 100):  # 1 ms: every frame; 100 ms: every third frame (one each 1/30 s)
        path = record_episode(result, tmp_path / f"{decimate}.rrd", RecordSettings(decimate=decimate), case="x")
        chunks = chunks_of(path)
        counts[decimate] = sum(c.to_record_batch().num_rows for c in chunks["/sensing/depth"] if not c.is_static)
        assert "/world/sensed/depth_points" in chunks and "/world/sensed/depth_sensor" in chunks
        assert "Sensing" in view_names(path) and latest(chunks, "/__properties/episode", "case") == ["x"]
    assert counts == {1: 10, 100: 4}
