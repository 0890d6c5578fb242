import socket
import subprocess
import time

import pytest
import rerun as rr

from vsrun.errors import ConfigError, EpisodeError
from vsrun.outputs.record import write_recording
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


def test_connect_streams_to_a_server(synthetic_episode):
    ts, scene = synthetic_episode
    with socket.socket() as s:  # a free port for a private server
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([rerun_executable(), "--serve-grpc", "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)  # let it bind
        assert write_recording(ts, scene, mode="connect", url=f"rerun+http://127.0.0.1:{port}/proxy") is None
        assert server.poll() is None
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_rendered_frames_are_recorded(synthetic_episode, tmp_path):
    import numpy as np

    from vsrun.episode.loop import encode_jpeg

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
