"""Bad input never reaches the internals: generated overrides through the CLI entry point, in process.

Keys are those of the real composed config (every leaf of ``vsrun run fuzzy=on scenario=case1``, and
every config group); values are of every kind (numbers, huge numbers, non-finite numbers, strings, lists,
dicts, nested, empty, garbage); overrides of every form (``key=value``, deletions ``~key`` and
``~key=value``, appends ``+key=value`` and ``++key=value``, also of unknown keys), one or two per run. Every
example must end without a traceback, with exit code 0 or 1 (the episode ran) or 2 (bad input) and, on 2,
one error line that names a key of the run's overrides. Exit 3 means a vsrun bug.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf
from typer.testing import CliRunner

from vsrun.app.cli import app
from vsrun.app.config import compose_config

EXAMPLES = int(os.environ.get("VSRUN_FUZZ_EXAMPLES", "200"))
SHORT = ["scenario.duration_s=0.05", "record=off", "record.figures=false"]
GROUPS = ("features", "scenario", "controller", "gains", "fuzzy", "estimator", "robot", "camera", "target",
          "record", "sim", "experiment")
# Values that would make a valid episode long (not wrong, only slow): the test skips them.
COSTLY = {"scenario.duration_s": lambda x: x > 0.3, "sim.physics_dt": lambda x: 0.0 < x < 1e-4,
          "sim.control_rate_hz": lambda x: 0.0 < x < 10.0}


def _leaves(node, prefix: str = "") -> list[str]:
    if OmegaConf.is_dict(node):
        return list(itertools.chain.from_iterable(_leaves(node[k], f"{prefix}{k}.") for k in node))
    return [prefix.rstrip(".")]


def schema_keys() -> list[str]:
    cfg = compose_config(None, ["fuzzy=on", "scenario=case1"])
    return sorted(set(_leaves(cfg)) | set(GROUPS))


KEYS = schema_keys()

_atoms = st.one_of(
    st.integers(-(10**20), 10**20).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["1e308", "-1e308", "1e400", "99999999999", "-0", "0", "1", "0.0", "true", "false", "null",
                     "nan", "inf", "-inf", "''", "\"\"", "abc", "s", "on", "off", "lwr4", "camera", "quad",
                     "${oops}", "${seed}", "a b", "=", ",", "[", "]", "{", "}", "::", "\\"]),
    st.text(alphabet=st.characters(codec="ascii", exclude_categories=("Cc",)), max_size=8),
)
_values = st.recursive(
    _atoms,
    lambda inner: st.one_of(
        st.lists(inner, max_size=8).map(lambda xs: "[" + ",".join(xs) + "]"),
        st.dictionaries(st.sampled_from(["radius", "waypoints", "x", "a", "name"]), inner, max_size=3).map(
            lambda d: "{" + ",".join(f"{k}:{v}" for k, v in d.items()) + "}"),
    ),
    max_leaves=10,
)


def _costly(key: str, value: str) -> bool:
    try:
        x = float(value)
    except ValueError:
        return False
    return key in COSTLY and math.isfinite(x) and COSTLY[key](x)


def _names_key(key: str, message: str) -> bool:
    """The message names the key: its group and its last part (``controller.nu1: rho2 ...`` for
    ``controller.nu1.rho2``), or the whole key."""
    parts = key.split(".")
    return key in message or (parts[0] in message and re.sub(r"\[\d+\]$", "", parts[-1]) in message)


def invoke(override: str | list[str], run_dir: Path):
    overrides = [override] if isinstance(override, str) else override
    return CliRunner().invoke(app, ["run", *SHORT, f"hydra.run.dir={run_dir}", *overrides])


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad")
    return (root / str(i) for i in itertools.count())


_keys = st.sampled_from(KEYS)
_override = st.one_of(
    st.tuples(st.just(""), _keys, _values),
    st.tuples(st.just("~"), _keys, st.none()),
    st.tuples(st.just("~"), _keys, _values),
    st.tuples(st.sampled_from(["+", "++"]), st.one_of(_keys, st.sampled_from(["nope", "scenario.nope", "a.b.c"])),
              _values),
)


def _text(prefix: str, key: str, value: str | None) -> str:
    return f"{prefix}{key}" if value is None else f"{prefix}{key}={value}"


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(overrides=st.lists(_override, min_size=1, max_size=2))
def test_generated_overrides_are_a_clean_outcome(run_dirs, overrides):
    if any(value is not None and _costly(key, value) for _, key, value in overrides):
        return
    texts = [_text(*o) for o in overrides]
    res = invoke(texts, next(run_dirs))
    assert res.exception is None or isinstance(res.exception, SystemExit), (texts, repr(res.exception))
    assert "Traceback" not in res.output, (texts, res.output)
    assert res.exit_code in (0, 1, 2), (texts, res.output)
    if res.exit_code == 2:
        errors = [line for line in res.stderr.splitlines() if line.startswith("vsrun: error:")]
        assert len(errors) == 1, (texts, res.stderr)
        assert any(_names_key(key, errors[0]) for _, key, _ in overrides), (texts, errors[0])


@pytest.mark.parametrize("override", [
    "features=1e308", "features=[0,0,0,0,0,0,0]", "robot.q_init=[{radius:0.05}]", "camera.width=99999999999",
    "scenario.duration_s=1e308", "controller.v_max=nan", "seed=-1",
    "~gains=-1", "~features=[1]", "~seed", "~scenario.obstacles", "~controller.nu1.rho2=0.1", "+seed=1", "+nope=1",
    "++scenario.nope=1", "~nope",
])
def test_reported_bad_overrides_are_exit_2_naming_the_key(tmp_path, override):
    res = invoke(override, tmp_path / "run")
    assert res.exit_code == 2, res.output
    [line] = [line for line in res.stderr.splitlines() if line.startswith("vsrun: error:")]
    assert _names_key(override.partition("=")[0].lstrip("+~"), line), line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("override", ["scenario.obstacles=[{radius:0.05}]", "robot.model=???"])
def test_a_missing_mandatory_value_is_one_line_naming_its_key(tmp_path, override):
    """An obstacle's waypoints have no default (ObstacleSpec): left out, they are one line, no Hydra warning."""
    res = invoke(override, tmp_path / "run")
    key = "scenario.obstacles[0].waypoints" if override.startswith("scenario") else "robot.model"
    assert res.exit_code == 2 and res.stderr.strip().splitlines() == [f"vsrun: error: {key}: missing (the config "
                                                                      "must give it)"], res.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("command", [["inspect", "case1"], ["bench"], ["fuzzy-plot"]])
def test_other_commands_check_overrides_too(command):
    res = CliRunner().invoke(app, [*command, "features=[0,0,0]"])
    assert res.exit_code == 2 and "features: takes an option name" in res.stderr, res.output


@pytest.mark.parametrize("overrides", [
    ["robot.model=nope.xml"],  # robot: the model file, found when the spec is built
    ["target.center=[0.5,0.1,0.3]", "robot.ik_seed=[]"],  # robot: the moved target's pose is solved by IK
    ["controller=qp", "controller.barriers.gamma=500"],  # controller: γΔt > 1, checked when the episode is built
    ["camera=image30", "camera.rate_hz=500"],  # camera: faster than the control loop
    ["camera=image30", "features=points"],  # features: the segmented region gives moments only
    ["scenario=case1", "sensing=depth", "controller.barriers.los=true"],  # sensing: no radius for the LOS barrier
])
def test_a_value_only_the_episode_refuses_is_one_line_before_any_directory(tmp_path, overrides):
    """Values whose checks run beyond the config's own (building the spec, the episode): stderr is exactly one
    line naming the key, exit 2, and no run directory: Hydra's job runner never sees them."""
    res = invoke(overrides, tmp_path / "run")
    assert res.exit_code == 2, res.output
    [line] = res.stderr.splitlines()
    key = overrides[-1].partition("=")[0]
    assert line.startswith("vsrun: error: ") and _names_key(key, line), line
    assert not (tmp_path / "run").exists()


def test_a_good_run_beside_them_is_unaffected(tmp_path):
    res = invoke(["controller=qp", "camera=image30"], tmp_path / "run")
    assert res.exit_code == 1, res.output  # the episode's own outcome: too short to converge
    assert res.stderr.splitlines() == ["vsrun: episode ended with status timeout: "
                                       + json.loads((tmp_path / "run" / "metrics.json").read_text())["reason"]]
