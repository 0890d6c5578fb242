"""Checking and opening a saved Rerun recording (``vsrun view``).

Both use the ``rerun`` executable that ships inside the rerun-sdk wheel (package ``rerun_cli``), so the
viewer and the verifier are always the version that wrote the file. The ``python -m rerun_cli`` wrapper
is not used: it drops the executable's exit code.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import rerun_cli

from vsrun.errors import EpisodeError

__all__ = ["WEB_PORTS", "open_viewer", "rerun_executable", "serve_web", "verify_recording", "web_url"]

WEB_PORTS = (9090, 9876)  # Rerun's defaults: the web viewer over HTTP, the recording over gRPC
_VERIFIED = re.compile(r"(\d+) files? verified without error")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def rerun_executable() -> Path:
    """The `rerun` CLI of the installed rerun-sdk."""
    exe = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform == "win32" else "rerun")
    if not exe.is_file():
        raise EpisodeError(f"the Rerun executable is missing from the rerun-sdk install ({exe})")
    return exe


def verify_recording(path: str | os.PathLike[str]) -> None:
    """Check that ``path`` is a complete .rrd file this Rerun version can load (``rerun rrd verify``).

    Raises:
        EpisodeError: the file is missing, empty, not an RRD file, truncated (no footer) or corrupt.
    """
    path = Path(path)
    if not path.is_file():
        raise EpisodeError(f"recording {path} does not exist")
    if path.stat().st_size == 0:
        raise EpisodeError(f"recording {path} is empty")
    proc = subprocess.run([rerun_executable(), "rrd", "verify", str(path)], capture_output=True, text=True,
                          check=False)
    lines = [_ANSI.sub("", line).strip() for line in proc.stderr.splitlines() if line.strip()]
    counts = [int(m.group(1)) for line in lines if (m := _VERIFIED.search(line))]
    # A file that is not RRD at all is skipped with exit code 0 and "0 files verified", so the count
    # is what tells success, not the exit code alone.
    if proc.returncode == 0 and counts == [1]:
        return
    reason = next((line for line in lines if str(path) in line), lines[-1] if lines else "no output")
    reason = reason.replace(f'"{path}"', "").strip(" :") or "unreadable"
    raise EpisodeError(f"recording {path} is corrupt or incomplete: {reason}")


def open_viewer(path: str | os.PathLike[str]) -> None:
    """Verify ``path`` and open it in a detached native Rerun viewer.

    Raises:
        EpisodeError: the recording is invalid (see :func:`verify_recording`), or there is no display
            (Linux without DISPLAY or WAYLAND_DISPLAY); the message says how to view it elsewhere.
    """
    path = Path(path)
    verify_recording(path)
    has_display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if sys.platform.startswith("linux") and not has_display:
        raise EpisodeError(
            f"no display here (DISPLAY and WAYLAND_DISPLAY unset): run `rerun {path}` on a machine with a "
            f"display, or `vsrun view --web {path}` (or `rerun --web-viewer {path}`) here and open the URL it "
            "prints in a browser (web viewer on port 9090, data on gRPC port 9876: forward both if remote)"
        )
    # Detached: the viewer outlives this command, like `rerun file.rrd` from a shell.
    subprocess.Popen([rerun_executable(), str(path)], start_new_session=True, stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The address a browser opens to see what :func:`serve_web` serves."""
    return f"http://{host}:{web_port}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A{grpc_port}%2Fproxy"


def serve_web(path: str | os.PathLike[str], web_port: int = WEB_PORTS[0], grpc_port: int = WEB_PORTS[1]) -> None:
    """Verify ``path`` and serve it with the web viewer of the installed rerun-sdk (nothing is downloaded):
    the viewer over HTTP on ``web_port``, the recording over gRPC on ``grpc_port``, in the foreground until
    interrupted. For a machine without a display, or a remote one (forward both ports).

    Raises:
        EpisodeError: the recording is invalid, or the server stops with an error (a port in use...).
    """
    path = Path(path)
    verify_recording(path)
    print(f"serving {path}: open {web_url(web_port, grpc_port)} (Ctrl-C stops)", flush=True)
    try:
        proc = subprocess.run([rerun_executable(), "--serve-web", str(path), "--web-viewer-port", str(web_port),
                               "--port", str(grpc_port), "--hide-welcome-screen"], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=False)
    except KeyboardInterrupt:
        return
    if proc.returncode not in (0, -2, 130):  # SIGINT ends it as a user means to
        lines = [_ANSI.sub("", line).strip() for line in proc.stderr.splitlines() if line.strip()]
        raise EpisodeError(f"the Rerun web viewer stopped: {lines[-1] if lines else f'exit {proc.returncode}'}")
