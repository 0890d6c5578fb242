"""Run the installed ``vsrun`` console script in a subprocess, the way a user does (shared by the CLI tests)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

VSRUN = Path(sys.executable).with_name("vsrun")
# Short episodes without the slow writers; tests that check a writer turn it back on.
SHORT = ["scenario.duration_s=0.5", "record=off", "record.figures=false"]


def vsrun_env() -> dict[str, str]:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), CI="true")
    env.pop("HYDRA_FULL_ERROR", None)
    return env


def run_vsrun(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """``vsrun *args`` in ``cwd``; the timeout only guards against a hang, it asserts nothing."""
    assert VSRUN.is_file(), f"the vsrun console script is not installed next to {sys.executable}"
    return subprocess.run([str(VSRUN), *args], cwd=cwd, env=vsrun_env(), capture_output=True, text=True,
                          timeout=timeout, check=False)


def stderr_lines(proc: subprocess.CompletedProcess) -> list[str]:
    return [line for line in proc.stderr.splitlines() if line.strip()]
