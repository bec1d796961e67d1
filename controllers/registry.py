"""Controllers registered by name (``pid-consensus``, ``bracketing``, ``manual``, ...).

Modules register their classes on import; :func:`names` and :func:`get` import the built-in
modules on first use, so importing this module stays cheap.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from lightwell.controllers.base import ControlConfig, Controller

_BUILTIN_MODULES = (
    "lightwell.controllers.consensus",
    "lightwell.controllers.builtin",
    "lightwell.controllers.manual",
    "lightwell.controllers.bracketing",
    "lightwell.controllers.baselines.shim",
    "lightwell.controllers.baselines.kim",
)

_registry: dict[str, type[Controller]] = {}
_loaded = False


def register(cls: type[Controller]) -> type[Controller]:
    """Class decorator: make ``cls`` available under ``cls.name``."""
    existing = _registry.get(cls.name)
    if existing is not None and existing is not cls:
        raise ValueError(f"controller name {cls.name!r} registered twice")
    _registry[cls.name] = cls
    return cls


def unregister(name: str) -> None:
    """Remove a registered controller (plugins and tests that register their own)."""
    _registry.pop(name, None)


def _load_builtins() -> None:
    global _loaded
    if not _loaded:
        for module in _BUILTIN_MODULES:
            importlib.import_module(module)
        _loaded = True


def names() -> list[str]:
    """Every registered controller name, sorted."""
    _load_builtins()
    return sorted(_registry)


def get(name: str) -> type[Controller]:
    """The controller class registered as ``name``; ``KeyError`` naming the choices otherwise."""
    _load_builtins()
    try:
        return _registry[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; choose one of {sorted(_registry)}") from None


def create(
    name: str, config: ControlConfig, params: Mapping[str, Any] | None = None
) -> Controller:
    """Instantiate controller ``name`` with validated parameters."""
    cls = get(name)
    return cls(config, cls.Params.model_validate(dict(params or {})))
