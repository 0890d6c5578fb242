"""Controllers registered by name. Each module of this package (one per controller) defines a
:class:`~vsrun.control.controllers.base.Controller` subclass decorated with :func:`register`; the
registry discovers them, so a new controller is one new file here plus one ``conf/controller/*.yaml``."""

from __future__ import annotations

import importlib
import pkgutil

from vsrun.errors import ConfigError

__all__ = ["register", "controller_names", "controller_class"]

_REGISTRY: dict[str, type] = {}
_discovered = False


def register(cls: type) -> type:
    """Class decorator: make ``cls`` available as ``controller.kind = cls.name``."""
    _REGISTRY[cls.name] = cls
    return cls


def _discover() -> None:
    global _discovered
    if not _discovered:
        _discovered = True
        for module in pkgutil.iter_modules(__path__):
            if module.name != "base":
                importlib.import_module(f"{__name__}.{module.name}")


def controller_names() -> tuple[str, ...]:
    _discover()
    return tuple(sorted(_REGISTRY))


def controller_class(name: str) -> type:
    """The controller registered as ``name`` (the one check of ``controller.kind``)."""
    _discover()
    if name not in _REGISTRY:
        raise ConfigError(f"controller.kind: unknown controller {name!r} (valid: {', '.join(controller_names())})")
    return _REGISTRY[name]
