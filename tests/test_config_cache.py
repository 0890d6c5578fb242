"""The caches of vsrun.app.config_cache: a composition from cached files, a cached defaults list and a
cached merged config equals, key for key and type for type, one Hydra makes afresh (group, value,
append, delete and Hydra overrides, in several orders); a cached file or config comes back as a copy the
caller may change."""

from __future__ import annotations

import contextlib

import pytest
from hydra import compose, initialize_config_module
from hydra._internal import config_loader_impl as hydra_loader
from hydra._internal.core_plugins import importlib_resources_config_source as hydra_pkg
from hydra._internal.sources_registry import SourcesRegistry
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict
from omegaconf.errors import ConfigAttributeError

from vsrun.app import config_cache
from vsrun.app.config import register_configs

OVERRIDES = [["experiment=case1"], ["experiment=case2", "controller=qp", "fuzzy=aggressive"], ["robot=camera"]]


def _compose(overrides: list[str]) -> dict:
    with initialize_config_module("vsrun.conf", version_base="1.3"):
        return OmegaConf.to_container(compose("config", overrides=overrides, return_hydra_config=True))


# Group overrides (the defaults list changes), value overrides only (it does not), appends, deletions,
# Hydra's own groups and keys, a sweep directory: each list is composed twice with the caches (the second
# time from them) and once without.
JOBS = [
    ["experiment=case1", "gains.gamma1=1"],
    ["experiment=case1", "gains.gamma1=2", "gains.gamma2=4"],
    ["gains.gamma1=2", "experiment=case1"],
    ["experiment=case2", "fuzzy=on", "gains.gamma1=2"],
    ["experiment=case1", "fuzzy=off", "controller=qp", "controller.nu1.rho2=0.04", "record=off"],
    ["experiment=case2", "fuzzy=aggressive", "record.figures=false", "+extra_key=3"],
    ["experiment=case1", "~fuzzy", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
    ["experiment=case1", "scenario.obstacles=[{radius:0.05,waypoints:[[0,0.6,-0.5,0.9],[6,0.6,0.5,0.9]]}]"],
    ["robot=camera", "hydra.sweep.dir=somewhere", "hydra.job.chdir=true"],
    ["experiment=case1", "hydra.searchpath=[pkg://vsrun.conf]", "gains.gamma1=3"],
]


def _types(node, path="") -> dict:
    """The object type of every container node (the structured schema's dataclasses), by path."""
    out = {path: (type(node).__name__, OmegaConf.get_type(node), OmegaConf.is_struct(node))}
    if node._is_none() or node._is_missing() or node._is_interpolation():  # e.g. case1's ${robot.cases.case1}
        return out
    items = node.items_ex(resolve=False) if isinstance(node, DictConfig) else enumerate(node)
    for k, v in items:
        if isinstance(v, DictConfig | ListConfig):
            out.update(_types(v, f"{path}.{k}"))
    return out


def _compose_node(overrides: list[str]):
    with initialize_config_module("vsrun.conf", version_base="1.3"):
        return compose("config", overrides=overrides, return_hydra_config=True)


_LOADER = hydra_loader.ConfigLoaderImpl
_PATCHED = [(hydra_loader, "create_defaults_list"), (_LOADER, "_compose_config_from_defaults_list"),
            (_LOADER, "_process_config_searchpath"), (OverridesParser, "parse_rule")]


@contextlib.contextmanager
def _uncached():
    types = SourcesRegistry.instance().types
    saved = types["pkg"], [getattr(owner, name) for owner, name in _PATCHED]
    types["pkg"] = hydra_pkg.ImportlibResourcesConfigSource
    for (owner, name), patched in zip(_PATCHED, saved[1], strict=True):
        setattr(owner, name, patched.__wrapped__)
    try:
        yield
    finally:
        types["pkg"] = saved[0]
        for (owner, name), patched in zip(_PATCHED, saved[1], strict=True):
            setattr(owner, name, patched)


def test_cached_composition_equals_a_fresh_one():
    register_configs()
    assert SourcesRegistry.instance().types["pkg"] is config_cache.ImportlibResourcesConfigSource
    cached = [_compose(o) for o in OVERRIDES + OVERRIDES]  # the second round reads only the cache
    with _uncached():
        fresh = [_compose(o) for o in OVERRIDES]
    assert cached == fresh + fresh


def test_cached_defaults_lists_and_merges_equal_hydras_key_for_key():
    register_configs()
    assert all(getattr(owner, name).vsrun_cached for owner, name in _PATCHED)
    cached = [_compose_node(o) for o in JOBS + JOBS]
    with _uncached():
        assert not any(hasattr(getattr(owner, name), "vsrun_cached") for owner, name in _PATCHED)
        fresh = [_compose_node(o) for o in JOBS]
    for overrides, a, b, c in zip(JOBS, cached[:len(JOBS)], cached[len(JOBS):], fresh, strict=True):
        expected = OmegaConf.to_container(c)
        assert OmegaConf.to_container(a) == expected, overrides
        assert OmegaConf.to_container(b) == expected, overrides
        assert _types(b) == _types(c), overrides
        assert OmegaConf.to_yaml(b) == OmegaConf.to_yaml(c), overrides
        with open_dict(b), open_dict(c):  # the job's config as run_job sees it (the hydra node needs a job)
            del b["hydra"], c["hydra"]
        assert OmegaConf.to_yaml(b, resolve=True) == OmegaConf.to_yaml(c, resolve=True), overrides


def test_a_cached_composition_is_a_copy_and_stays_typed():
    register_configs()
    first = _compose_node(["experiment=case1", "gains.gamma1=7"])
    first.gains.gamma1 = 99.0
    again = _compose_node(["experiment=case1", "gains.gamma1=5"])
    assert again.gains.gamma1 == 5.0 and again.hydra.overrides.task == ["experiment=case1", "gains.gamma1=5"]
    with pytest.raises(ConfigAttributeError):  # struct mode and the schema come with the copy
        again.gains.unknown = 1.0
    with pytest.raises(Exception, match="gamma1"):
        _compose_node(["experiment=case1", "gains.gamma1=abc"])


def test_hydra_rescanning_its_plugins_keeps_the_cache():
    """What a joblib worker does after restoring Hydra's state from the parent."""
    from hydra.core.plugins import Plugins
    from hydra.core.singleton import Singleton

    register_configs()
    Singleton.set_state(Singleton.get_state())  # rescans the plugins, registering Hydra's own pkg:// source
    assert Plugins.instance() is not None
    assert SourcesRegistry.instance().types["pkg"] is config_cache.ImportlibResourcesConfigSource
    assert SourcesRegistry.instance().types["structured"] is config_cache.StructuredConfigSource


def test_a_cached_file_is_returned_as_a_copy():
    source = config_cache.ImportlibResourcesConfigSource(provider="test", path="pkg://vsrun.conf")
    first = source.load_config("controller/paper.yaml")
    first.config.clear()
    first.header["package"] = "changed"
    again = source.load_config("controller/paper.yaml")
    assert len(again.config) > 0 and again.header.get("package") != "changed"


def test_a_cached_parse_is_a_copy_and_errors_are_not_cached():
    from hydra.errors import OverrideParseException

    register_configs()
    parser = OverridesParser.create()
    first, again = (parser.parse_overrides(["gains.gamma1=1,2", "+x=[1,2]"]) for _ in range(2))
    assert first == again and all(a is not b and a._value is not b._value for a, b in zip(first, again, strict=True))
    first[1]._value.append(3)
    assert parser.parse_overrides(["+x=[1,2]"])[0].value() == [1, 2]
    for _ in range(2):
        with pytest.raises(OverrideParseException):
            parser.parse_overrides(["gains.gamma1=[1"])


def test_the_parse_cache_is_bounded(monkeypatch):
    register_configs()
    monkeypatch.setattr(config_cache, "_PARSED_MAX", 3)
    config_cache._PARSED.clear()
    parser = OverridesParser.create()
    for value in range(10):
        [parsed] = parser.parse_overrides([f"gains.gamma1={value}"])
        assert parsed.value() == value and len(config_cache._PARSED) <= 3
