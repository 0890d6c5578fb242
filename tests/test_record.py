import json
import re
import signal
import socket
import subprocess
import time
from collections import Counter

import pytest
import rerun as rr
from cli_helpers import run_vsrun, stderr_lines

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


def _data_chunks(path) -> Counter:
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
    saved = _data_chunks(write_recording(ts, scene, tmp_path / "saved.rrd"))
    got = _data_chunks(received)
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
