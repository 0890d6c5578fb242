import subprocess

import pytest

from vsrun.errors import EpisodeError
from vsrun.outputs.record import write_recording
from vsrun.outputs.view import open_viewer, verify_recording


@pytest.fixture
def recording(synthetic_episode, tmp_path):
    ts, scene = synthetic_episode
    return write_recording(ts, scene, tmp_path / "episode.rrd")


def test_missing_and_empty(tmp_path):
    with pytest.raises(EpisodeError, match="does not exist"):
        verify_recording(tmp_path / "nope.rrd")
    (tmp_path / "empty.rrd").write_bytes(b"")
    with pytest.raises(EpisodeError, match="is empty"):
        verify_recording(tmp_path / "empty.rrd")


@pytest.mark.parametrize("damage", ["truncate", "garbage", "header_only"])
def test_corrupt(recording, damage):
    data = recording.read_bytes()
    recording.write_bytes({"truncate": data[: len(data) // 2], "garbage": b"not a recording" * 100,
                           "header_only": data[:4]}[damage])
    with pytest.raises(EpisodeError, match="corrupt or incomplete") as err:
        verify_recording(recording)
    assert "\n" not in str(err.value)


def test_no_display_says_how_to_view(recording, monkeypatch):
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(EpisodeError, match="no display") as err:
        open_viewer(recording)
    assert f"rerun --web-viewer {recording}" in str(err.value)


def test_spawns_detached_viewer(recording, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    calls = []
    real_popen = subprocess.Popen

    def fake_popen(args, **kw):  # `rrd verify` still runs for real
        if "verify" in args:
            return real_popen(args, **kw)
        calls.append((args, kw))

    monkeypatch.setattr(subprocess, "Popen", fake_popen)
    open_viewer(recording)
    (args, kw), = calls
    assert args[0].name == "rerun" and args[1:] == [str(recording)]
    assert kw["start_new_session"]


def test_cli_view_web_serves_the_recording_to_a_browser(recording, tmp_path):
    """`vsrun view --web FILE` serves the bundled web viewer over HTTP and the recording over gRPC until
    interrupted, and prints the address to open."""
    import signal
    import socket
    import time
    import urllib.request

    from cli_helpers import VSRUN, vsrun_env

    def free_port() -> int:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    web, grpc = free_port(), free_port()
    proc = subprocess.Popen([str(VSRUN), "view", "--web", "--web-port", str(web), "--grpc-port", str(grpc),
                             str(recording)], cwd=tmp_path, env=vsrun_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read().decode()
                socket.create_connection(("127.0.0.1", grpc), timeout=1).close()
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
                time.sleep(0.2)
        assert "<html" in page.lower()
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    assert f"open http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy" in out
