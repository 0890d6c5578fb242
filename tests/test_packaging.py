"""The installed (non-editable) package carries its configs and the robot model."""

import subprocess
import sys
import zipfile

import pytest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out),
                    "."], check=True, capture_output=True)
    (path,) = out.glob("vsrun-*.whl")
    return zipfile.ZipFile(path)


def test_wheel_has_configs_and_model(wheel):
    names = set(wheel.namelist())
    for f in ("vsrun/conf/config.yaml", "vsrun/conf/experiment/case1.yaml", "vsrun/conf/fuzzy/on.yaml",
              "vsrun/conf/scenario/case2.yaml", "vsrun/conf/robot/lwr4.yaml", "vsrun/robot/assets/lwr4.xml",
              "vsrun/conf/__init__.py", "vsrun/campaign/passes.py", "vsrun/campaign/worker.py"):
        assert f in names, f
    entry = wheel.read([n for n in names if n.endswith("entry_points.txt")][0]).decode()
    assert "vsrun = vsrun.app.cli:main" in entry


def test_wheel_ships_nothing_in_hydras_plugin_namespace(wheel):
    # sweeps run on Hydra's own launchers; a hydra_plugins/__init__.py would even hide them (joblib, Ray)
    assert not [n for n in wheel.namelist() if n.startswith("hydra_plugins/")]
