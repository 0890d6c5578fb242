"""Composition and validation of the Hydra configs (vsrun/app/config.py, conf/)."""

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf.errors import OmegaConfBaseException

from vsrun.app.config import controller_params
from vsrun.app.inspect import compose_config
from vsrun.errors import ConfigError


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
    ("task.ramp_s=-1", "task.ramp_s"),
    ("controller.anticipation_s=-1", "controller.anticipation_s"),
])
def test_impossible_values_name_their_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        compose_config("case1", [override])


@pytest.mark.parametrize("override", ["gains.gamma1=abc", "nokey=1", "features=foo", "sim.physics_dt=[1]"])
def test_wrong_types_and_unknown_keys_fail_at_composition(override):
    with pytest.raises((ConfigCompositionException, OmegaConfBaseException)):
        compose_config("case1", [override])
