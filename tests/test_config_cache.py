"""The cached reading of conf/ (vsrun.app.config_cache): a composition from cached files equals one that
reads every file afresh, and a cached file comes back as a copy the caller may change."""

from __future__ import annotations

import contextlib

from hydra import compose, initialize_config_module
from hydra._internal.core_plugins import importlib_resources_config_source as hydra_pkg
from hydra._internal.sources_registry import SourcesRegistry
from omegaconf import OmegaConf

from vsrun.app import config_cache
from vsrun.app.config import register_configs

OVERRIDES = [["experiment=case1"], ["experiment=case2", "controller=qp", "fuzzy=aggressive"], ["robot=camera"]]


def _compose(overrides: list[str]) -> dict:
    with initialize_config_module("vsrun.conf", version_base="1.3"):
        return OmegaConf.to_container(compose("config", overrides=overrides, return_hydra_config=True))


@contextlib.contextmanager
def _uncached():
    types = SourcesRegistry.instance().types
    saved = types["pkg"]
    types["pkg"] = hydra_pkg.ImportlibResourcesConfigSource
    try:
        yield
    finally:
        types["pkg"] = saved


def test_cached_composition_equals_a_fresh_one():
    register_configs()
    assert SourcesRegistry.instance().types["pkg"] is config_cache.ImportlibResourcesConfigSource
    cached = [_compose(o) for o in OVERRIDES + OVERRIDES]  # the second round reads only the cache
    with _uncached():
        fresh = [_compose(o) for o in OVERRIDES]
    assert cached == fresh + fresh


def test_hydra_rescanning_its_plugins_keeps_the_cache():
    """What a joblib worker does after restoring Hydra's state from the parent."""
    from hydra.core.plugins import Plugins
    from hydra.core.singleton import Singleton

    register_configs()
    Singleton.set_state(Singleton.get_state())  # rescans the plugins, registering Hydra's own pkg:// source
    assert Plugins.instance() is not None
    assert SourcesRegistry.instance().types["pkg"] is config_cache.ImportlibResourcesConfigSource


def test_a_cached_file_is_returned_as_a_copy():
    source = config_cache.ImportlibResourcesConfigSource(provider="test", path="pkg://vsrun.conf")
    first = source.load_config("controller/paper.yaml")
    first.config.clear()
    first.header["package"] = "changed"
    again = source.load_config("controller/paper.yaml")
    assert len(again.config) > 0 and again.header.get("package") != "changed"
