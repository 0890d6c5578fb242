"""The installed (non-editable) package carries its configs, the robot model and the launcher plugin."""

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
              "vsrun/conf/scenario/case2.yaml", "vsrun/conf/__init__.py",
              *(f for r in ("lwr4", "panda", "ur5e")
                for f in (f"vsrun/conf/robot/{r}.yaml", f"vsrun/robot/assets/{r}.xml"))):
        assert f in names, f
    entry = wheel.read([n for n in names if n.endswith("entry_points.txt")][0]).decode()
    assert "vsrun = vsrun.app.cli:main" in entry


def test_wheel_ships_the_launcher_plugin_in_hydras_namespace(wheel):
    names = set(wheel.namelist())
    assert {"hydra_plugins/vsrun_launcher/__init__.py", "hydra_plugins/vsrun_launcher/vsrun_launcher.py"} <= names
    # no hydra_plugins/__init__.py: it would turn Hydra's namespace package into a regular one and hide
    # the other installed plugins (joblib, Ray)
    assert "hydra_plugins/__init__.py" not in names
