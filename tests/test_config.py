"""Composition and validation of the Hydra configs (vsrun/app/config.py, conf/)."""

import dataclasses

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

from vsrun.app.config import (
    compose_config,
    controller_params,
    episode_spec,
    params_of,
    plain_config,
    register_configs,
    validate,
)
from vsrun.control.params import ControllerParams, Gains
from vsrun.errors import ConfigError, VsrunError


def compose_unchecked(overrides, preset="case1", hydra=False):
    """The composed config before :func:`validate` (compose_config validates), optionally with ``hydra``."""
    register_configs()
    with initialize_config_module("vsrun.conf", version_base="1.3"):
        return compose("config", overrides=[f"experiment={preset}", *overrides], return_hydra_config=hydra)


def assert_same(a, b, where="spec"):
    """Equal values, field by field down to the arrays (EpisodeSpec holds arrays and a Planner object)."""
    assert type(a) is type(b), where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif hasattr(a, "__dict__"):  # the planners: their parameters and precomputed tables
        assert_same(vars(a), vars(b), f"{where}.{type(a).__name__}")
    else:
        assert a == b, where


@pytest.mark.parametrize("preset", ["case1", "case2"])
def test_presets_hold_the_paper_settings(preset):
    cfg = compose_config(preset, [])
    p = controller_params(cfg)
    assert (p.gains.gamma1, p.gains.gamma2, p.repulsion.v_max) == (3.0, 3.0, 5.0)
    assert (p.nu1.rho1, p.nu1.rho2, p.nu1.alpha) == (0.3, 0.05, 7.0)
    assert cfg.features.name == "s_prime" and cfg.fuzzy.enabled and cfg.scenario.name == preset
    assert p.kind == "paper" and p.posture_gain == 0.0 and p.anticipation_s == 0.0 and not p.repulsion.pivot


@pytest.mark.parametrize("group", ["controller=ibvs", "controller=abandon", "controller=additive",
                                   "controller=extended", "features=s", "features=points", "estimator=desired",
                                   "robot=camera", "target=quad", "fuzzy=aggressive", "record=off"])
def test_every_group_option_composes(group):
    compose_config("case1", [group])


@pytest.mark.parametrize("preset,overrides", [
    ("case1", []), ("case2", []), ("case1", ["features=s"]), ("case1", ["controller=qp"]),
    ("case1", ["robot=camera"]), ("case1", ["planner=gradient"]), ("case1", ["fuzzy=aggressive"]),
    ("case1", ["fuzzy=off"]), ("case1", ["target=quad", "record=off"]), ("case2", ["target.center=[0.6,0.05,0.32]"]),
])
def test_the_plain_config_gives_the_same_episode(preset, overrides):
    cfg = compose_config(preset, overrides)
    plain = plain_config(cfg)
    assert isinstance(plain, dict) and "hydra" not in plain
    validate(plain)
    assert_same(episode_spec(plain), episode_spec(cfg))


def test_the_plain_config_leaves_out_hydra_and_reports_a_missing_value_by_its_key():
    cfg = compose_unchecked([], hydra=True)
    assert "hydra" in cfg and plain_config(cfg) == plain_config(compose_unchecked([]))
    validate(cfg)  # the run callback validates the config with its hydra node
    for what in (plain_config, validate):
        with pytest.raises(MissingMandatoryValue, match=r"full_key: robot\.model"):
            what(compose_unchecked(["robot.model=???"]))


@pytest.mark.parametrize("override,key", [
    ("gains.gamma1=-1", "gains.gamma1"),
    ("controller.nu1.rho2=0.5", "controller.nu1"),
    ("controller.nu2.alpha=0", "controller.nu2"),
    ("features.name=foo", "features.name"),
    ("planner=nope", "planner"),
    ("record.mode=tape", "record.mode"),
    ("sim.control_rate_hz=300", "sim.control_rate_hz"),
    ("scenario.duration_s=0", "scenario.duration_s"),
    ("camera.source=lidar", "camera.source"),
    ("estimator.depth=0", "estimator.depth"),
    ("estimator.mode=x", "estimator.mode"),
    ("task.ramp_s=-1", "task.ramp_s"),
    ("controller.anticipation_s=-1", "controller.anticipation_s"),
])
def test_impossible_values_name_their_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        compose_config("case1", [override])


@pytest.mark.parametrize("overrides", [
    ["gains.gamma1=-1"], ["controller.nu1.rho2=0.5"], ["controller.nu2.alpha=0"], ["controller.kind=x"],
    ["features.name=foo"], ["planner=nope"], ["record.mode=tape"], ["record.decimate=0"], ["seed=-1"],
    ["sim.control_rate_hz=300"], ["sim.physics_dt=0.003"], ["scenario.duration_s=0"], ["scenario.duration_s=1e9"],
    ["camera.source=lidar"], ["estimator.depth=0"], ["camera.width=0"], ["camera.fovy_deg=180"],
    ["camera.pixel_noise_std=-1"], ["camera.offset=[0,0]"], ["target.width=0"], ["target.depth_des=0"],
    ["target.corners=[[0,0],[1,0]]"], ["task.ramp_s=-1"], ["metrics.convergence_tol=0"], ["camera.rate_hz=-1"],
    ["camera.fovy_deg=175"], ["robot.ik_seed=[]", "target.center=[0.6,0.05,0.32]"], ["estimator.mode=x"],
    ["controller.anticipation_s=-1"], ["gains.gamma2=inf"], ["fuzzy.gain=nan"], ["fuzzy.gain=-1"],
    ["fuzzy.enabled=1"], ["fuzzy=off", "planner=fuzzy"], ["robot.name=''"], ["robot.model=nope.xml"],
    ["robot.q_des=[]"], ["record.snapshots.lookat=[1,2]"], ["record.snapshots.count=0"],
    ["scenario.obstacles=[{radius:0.05,waypoints:[[0,1,2]]}]"], ["scenario.obstacles=[{radius:0.05,waypoints:[]}]"],
    ["scenario.obstacles=[{radius:0.05,waypoints:[[0,1,2,x]]}]"],
])
def test_a_bad_value_gives_the_same_error_from_the_plain_config(overrides):
    cfg = compose_unchecked(overrides)

    def outcome(check, given):
        try:
            check(given)
        except VsrunError as e:
            return type(e), str(e)
        return None

    for check in (validate, episode_spec):
        assert outcome(check, plain_config(cfg)) == outcome(check, cfg)
    assert outcome(validate, cfg) or outcome(episode_spec, cfg), "every value here is bad"


@pytest.mark.parametrize("preset,overrides", [
    ("case1", []), (None, ["camera=image30", "target=quad", "sensing=tracked", "record=off"]),
    ("case1", ["scenario=arm_reach", "robot=panda", "controller=qp"]),
])
def test_every_node_is_its_parameter_class(preset, overrides):
    """Each node of the composed config builds its parameter class, and the class gives the node back: the
    generated schema has every field of the class, with the class's types (arrays, tuples, nested lists)."""
    from vsrun.app.config import _NODES, _node_value, schema_of

    plain = plain_config(compose_config(preset, overrides))
    for key, params in (*_NODES, ("controller", ControllerParams), ("gains", Gains)):
        built = params_of(params, plain[key], key, **({"gains": Gains()} if params is ControllerParams else {}))
        node = _node_value(built)
        assert plain_config(OmegaConf.create({key: OmegaConf.structured(node)}))[key] == plain[key], key
        schema = schema_of(params)
        assert {f.name for f in dataclasses.fields(schema)} == set(plain[key]), key


@pytest.mark.parametrize("override", ["gains.gamma1=abc", "nokey=1", "features=foo", "sim.physics_dt=[1]"])
def test_wrong_types_and_unknown_keys_fail_at_composition(override):
    with pytest.raises((ConfigCompositionException, OmegaConfBaseException)):
        compose_config("case1", [override])
