"""A per-process cache of the config files Hydra reads from packages (``pkg://vsrun.conf``, ``pkg://hydra.conf``).

Hydra reads and parses every file of the defaults list again for each composition, and a sweep composes
every job at least once in its worker (and the covering jobs once more in the parent): at 0.2-0.3 s of
CPU each, as much as a case-1 episode (issue 13). Parsing the YAML into an OmegaConf node is most of
it; a file read once is deep-copied instead (the caller mutates the result: Hydra pops its defaults
list), several times cheaper. The files are package data: they do not change while a process runs.

:func:`install` replaces Hydra's ``pkg://`` source type by the caching one in Hydra's registry, whose
state the joblib launcher ships to its workers with the rest of Hydra's singletons, so the jobs
composed there use it too. The class keeps the name of Hydra's: a worker rescans Hydra's plugins after
restoring that state, and the registry keeps a registered source whose class has the same name (it
refuses one of another name).
"""

from __future__ import annotations

import copy

from hydra._internal.core_plugins import importlib_resources_config_source as hydra_pkg
from hydra.plugins.config_source import ConfigResult

__all__ = ["ImportlibResourcesConfigSource", "install"]

_CACHE: dict[tuple[str, str], ConfigResult] = {}


class ImportlibResourcesConfigSource(hydra_pkg.ImportlibResourcesConfigSource):
    """Hydra's ``pkg://`` config source, each file read and parsed once per process."""

    def load_config(self, config_path: str) -> ConfigResult:
        key = (self.path, config_path)
        if key not in _CACHE:
            _CACHE[key] = super().load_config(config_path)
        return copy.deepcopy(_CACHE[key])


def install() -> None:
    """Make every ``pkg://`` search path of later compositions in this process (and in the workers a
    launcher starts from it) use the caching :class:`ImportlibResourcesConfigSource`."""
    from hydra._internal.sources_registry import SourcesRegistry

    SourcesRegistry.instance().types[ImportlibResourcesConfigSource.scheme()] = ImportlibResourcesConfigSource
