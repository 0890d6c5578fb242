"""Headless by default: with MUJOCO_GL unset and no display, vsrun picks EGL (then OSMesa) before MuJoCo is
imported, in a library user's process, in the CLI and in campaign workers. Each in a fresh subprocess
whose environment has neither MUJOCO_GL nor a display, as after ``. .venv/bin/activate`` over SSH."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from cli_helpers import VSRUN

from vsrun.gl import HEADLESS, choose_gl, egl_works, osmesa_works

GL_VARIABLES = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")
AVAILABLE = egl_works() or osmesa_works()
needs_headless_gl = pytest.mark.skipif(not AVAILABLE, reason="neither EGL nor OSMesa on this machine")

# Renders one frame of a small scene through MuJoCo and prints the platform and the frame's brightness.
RENDER = textwrap.dedent("""
    import os
    import mujoco
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><light pos="0 0 2"/><geom type="box" size=".2 .2 .2" rgba="1 1 1 1"/>'
        '</worldbody></mujoco>')
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, 32, 32) as renderer:
        renderer.update_scene(data)
        frame = renderer.render()
    print(os.environ.get("MUJOCO_GL"), int(frame.sum()))
""")


def bare_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in GL_VARIABLES}
    env.pop("HYDRA_FULL_ERROR", None)
    return env


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=bare_env(), capture_output=True, text=True,
                          timeout=300, check=False)


def test_choose_gl_keeps_a_users_choice_and_a_display():
    assert choose_gl({"MUJOCO_GL": "osmesa"}) == "osmesa"
    env = {"DISPLAY": ":0"}
    assert choose_gl(env) is None and "MUJOCO_GL" not in env  # GLFW, MuJoCo's default, has a display


@needs_headless_gl
def test_import_vsrun_then_mujoco_renders_headless(tmp_path):
    proc = _python("import vsrun\n" + RENDER, tmp_path)
    assert proc.returncode == 0, proc.stderr
    platform, brightness = proc.stdout.split()
    assert platform in HEADLESS and int(brightness) > 0


@needs_headless_gl
def test_cli_draws_the_snapshots_headless(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([str(VSRUN), "case1", "scenario.duration_s=0.3", "record=off", f"hydra.run.dir={out}"],
                          cwd=tmp_path, env=bare_env(), capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 1, proc.stderr  # 1: the short episode does not converge; nothing else failed
    assert "failed" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert (out / "figures" / "snapshots.png").stat().st_size > 10_000


@needs_headless_gl
def test_campaign_workers_render_headless(tmp_path):
    """A joblib worker (the campaign's backend) started from a process that has not imported vsrun."""
    code = textwrap.dedent(f"""
        from joblib import Parallel, delayed

        def render():
            import vsrun.sim.world  # a worker's first vsrun import: the platform is chosen here
            import contextlib, io
            with contextlib.redirect_stdout(io.StringIO()) as printed:
                exec({RENDER!r})
            return printed.getvalue()

        print("".join(Parallel(n_jobs=2)(delayed(render)() for _ in range(2))), end="")
    """)
    proc = _python(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines()]
    assert len(rows) == 2 and all(p in HEADLESS and int(b) > 0 for p, b in rows), proc.stdout
