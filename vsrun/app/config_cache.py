"""Per-process caches of what Hydra recomputes for every composition: the config files it reads from
packages (``pkg://vsrun.conf``, ``pkg://hydra.conf``), the defaults list and the merged config.

Hydra reads and parses every file of the defaults list again for each composition, and a sweep composes
every job at least once in its worker (and the covering jobs once more in the parent): at 0.2-0.3 s of
CPU each, as much as a case-1 episode (issue 13). Three layers, each returning a copy the caller may
mutate (Hydra pops a file's defaults list, sets flags and applies overrides on the merged config):

- a file, read and parsed once (:class:`ImportlibResourcesConfigSource`);
- the defaults list, built once per set of *group* overrides (``fuzzy=on``, ``hydra/launcher=joblib``):
  Hydra builds it from the group choices alone and passes the value overrides (``gains.gamma1=2``)
  through untouched, so a job that differs from an earlier one only in values reuses its list;
- the config merged from a defaults list (before the value overrides), kept pickled and unpickled for
  each use instead of merged again from its 25 files (1.3 ms, where a deep copy of the same config
  takes 10 ms: OmegaConf's ``__deepcopy__`` walks every node in Python);
- and no copy of Hydra's ConfigStore: each composition deep-copies the config repository, whose
  ``structured://`` source holds the store (every schema node: 10 ms a copy). The store is a
  singleton that hands out copies of its nodes anyway (``ConfigStore.load``), so the source's copy
  shares it (:class:`StructuredConfigSource`).

Two more per composition: each override string parsed once by Hydra's ANTLR grammar (about 0.2 ms a
string, every job parses all of its sweep's overrides), a copy of the parse handed out; and the primary
config's ``hydra.searchpath``, which Hydra reads by loading (copying) the primary config each time,
remembered per config and sources while no override sets it (1.5-2.5 ms a job).

The jobs of a grid over values therefore cost one unpickling and the value overrides each, not a
composition. The package files do not change while a process runs, and the keys hold the config
sources, so a ``hydra.searchpath`` override gets its own entries.

:func:`install` replaces Hydra's ``pkg://`` and ``structured://`` source types by these in Hydra's
registry, whose state the joblib launcher ships to its workers with the rest of Hydra's singletons, so
the jobs composed there use them too. The classes keep the names of Hydra's: a worker rescans Hydra's
plugins after restoring that state, and the registry keeps a registered source whose class has the
same name (it refuses one of another name). It also wraps the two functions of Hydra's config loader that build and
merge the defaults list (in this process and in the workers the ``vsrun`` launcher forks from it).
"""

from __future__ import annotations

import copy
import functools
import pickle
from typing import Any

from hydra._internal import config_loader_impl as hydra_loader
from hydra._internal.core_plugins import importlib_resources_config_source as hydra_pkg
from hydra._internal.core_plugins import structured_config_source as hydra_structured
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.plugins.config_source import ConfigResult
from omegaconf import OmegaConf

__all__ = ["ImportlibResourcesConfigSource", "StructuredConfigSource", "install"]

_CACHE: dict[tuple[str, str], ConfigResult] = {}
_DEFAULTS: dict[tuple, Any] = {}
_MERGED: dict[tuple, Any] = {}  # pickled bytes, or the config itself
_PARSED: dict[str, Any] = {}  # override string -> Hydra's Override
_PARSED_MAX = 4096  # bounds the memory of a sweep of 10^5 values; the strings every job shares come back
_NO_SEARCHPATH: set[tuple] = set()  # (config name, sources) whose primary config sets no hydra.searchpath


class ImportlibResourcesConfigSource(hydra_pkg.ImportlibResourcesConfigSource):
    """Hydra's ``pkg://`` config source, each file read and parsed once per process."""

    def load_config(self, config_path: str) -> ConfigResult:
        key = (self.path, config_path)
        if key not in _CACHE:
            _CACHE[key] = super().load_config(config_path)
        return copy.deepcopy(_CACHE[key])


class StructuredConfigSource(hydra_structured.StructuredConfigSource):
    """Hydra's ``structured://`` source, whose copies share the ConfigStore singleton."""

    def __deepcopy__(self, memo: dict) -> StructuredConfigSource:
        return copy.copy(self)


def _sources(repo: Any) -> tuple:
    return tuple((s.provider, s.path) for s in repo.get_sources())


def _is_value_override(repo: Any, override: Any) -> bool:
    """What Hydra's ``defaults_list.Overrides`` passes through as a config (value) override."""
    return isinstance(override.value(), dict) or not repo.group_exists(override.key_or_group)


def _cached_defaults_list(build: Any) -> Any:
    """``create_defaults_list`` once per (config, group overrides, sources); the value overrides of the
    call replace the cached ones (the list itself does not depend on them)."""

    @functools.wraps(build)
    def create_defaults_list(repo, config_name, overrides_list, prepend_hydra, skip_missing):
        is_value = [not o.is_sweep_override() and _is_value_override(repo, o) for o in overrides_list]
        values = [o for o, v in zip(overrides_list, is_value, strict=True) if v]
        groups = tuple(o.input_line for o, v in zip(overrides_list, is_value, strict=True) if not v)
        key = (config_name, groups, bool(prepend_hydra), bool(skip_missing), _sources(repo))
        if key not in _DEFAULTS:
            _DEFAULTS[key] = build(repo=repo, config_name=config_name, overrides_list=overrides_list,
                                   prepend_hydra=prepend_hydra, skip_missing=skip_missing)
        cached = _DEFAULTS[key]
        return hydra_loader.DefaultsList(defaults=cached.defaults, config_overrides=values,
                                         defaults_tree=cached.defaults_tree, overrides=cached.overrides)

    return create_defaults_list


def _cached_merge(merge: Any) -> Any:
    """``ConfigLoaderImpl._compose_config_from_defaults_list`` once per (defaults list, sources), then a
    fresh copy from its pickle (OmegaConf pickles flags, parents and the structured schema's types). A
    config that does not pickle is deep-copied instead: in a process that restored Hydra's state from
    another (a spawned worker), the schema's classes are not the ones its modules now hold."""

    @functools.wraps(merge)
    def compose(self, defaults, repo):
        key = (tuple(repr(d) for d in defaults), _sources(repo))
        if key not in _MERGED:
            merged = merge(self, defaults=defaults, repo=repo)
            try:
                _MERGED[key] = pickle.dumps(merged, protocol=pickle.HIGHEST_PROTOCOL)
            except pickle.PicklingError:
                _MERGED[key] = merged
        cached = _MERGED[key]
        return pickle.loads(cached) if isinstance(cached, bytes) else copy.deepcopy(cached)

    return compose


def _cached_parse(parse_rule: Any) -> Any:
    """``OverridesParser.parse_rule`` of a whole override once per string, a deep copy each time (the loader
    sets fields of the Override it gets); other rules, and strings that fail to parse, go to the parser."""

    @functools.wraps(parse_rule)
    def parse(self, s, rule_name):
        if rule_name != "override":
            return parse_rule(self, s, rule_name)
        if s not in _PARSED:
            if len(_PARSED) >= _PARSED_MAX:  # a sweep over many values: each string is new once per job
                _PARSED.clear()
            _PARSED[s] = parse_rule(self, s, rule_name)
        return copy.deepcopy(_PARSED[s])

    return parse


def _cached_searchpath(process: Any) -> Any:
    """``ConfigLoaderImpl._process_config_searchpath`` skipped where it would find nothing to do: no
    ``hydra.searchpath`` override, and a primary config (per name and sources) already seen to set none."""

    @functools.wraps(process)
    def process_config_searchpath(self, config_name, parsed_overrides, repo):
        if any(o.get_key_element() == "hydra.searchpath" for o in parsed_overrides):
            return process(self, config_name, parsed_overrides, repo)
        key = (config_name, _sources(repo))
        if key not in _NO_SEARCHPATH:
            process(self, config_name, parsed_overrides, repo)
            # the repository keeps what process loaded: this reads it again without a copy from the source
            loaded = repo.load_config(config_path=config_name) if config_name is not None else None
            if loaded is None or OmegaConf.select(loaded.config, "hydra.searchpath") is None:
                _NO_SEARCHPATH.add(key)
        return None

    return process_config_searchpath


def install() -> None:
    """Make every later composition in this process (and in the workers a launcher starts from it) use
    the caches above."""
    from hydra._internal.sources_registry import SourcesRegistry

    for source in (ImportlibResourcesConfigSource, StructuredConfigSource):
        SourcesRegistry.instance().types[source.scheme()] = source
    impl = hydra_loader.ConfigLoaderImpl
    for owner, name, cached in ((hydra_loader, "create_defaults_list", _cached_defaults_list),
                                (impl, "_compose_config_from_defaults_list", _cached_merge),
                                (impl, "_process_config_searchpath", _cached_searchpath),
                                (OverridesParser, "parse_rule", _cached_parse)):
        if not getattr(getattr(owner, name), "vsrun_cached", False):
            wrapped = cached(getattr(owner, name))
            wrapped.vsrun_cached = True
            setattr(owner, name, wrapped)
