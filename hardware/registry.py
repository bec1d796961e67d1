"""Backends by name, imported lazily, each with a validated parameter model.

Cameras: ``sim`` (a camera of the simulated rig), ``emulated`` (any exposure served from a real
bracketed stack, hardware/emulated) and ``aravis`` (GigE Vision by IP). Lights:
``sim`` (the simulated LED driver) and ``talon-srx`` (a CTRE Talon SRX over CAN). As python-can
does with its interfaces, a backend's module is imported only when the backend is used, so a
missing optional dependency (PyGObject for Aravis) only matters to the rigs that need it, and
the error says what to install.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

from pydantic import BaseModel

from lightwell.hardware.base import HardwareError, MissingDependency


@dataclass(frozen=True)
class Backend:
    kind: str  # "camera" | "light"
    name: str
    target: str  # "module:attribute" of the class (or factory)
    params: str  # "module:attribute" of its pydantic parameter model
    needs: str  # what to install when the import fails

    def _load(self, ref: str) -> Any:
        module_name, attr = ref.split(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise MissingDependency(
                f"{self.kind} backend {self.name!r} needs {self.needs} ({exc})") from exc
        return getattr(module, attr)

    def params_model(self) -> type[BaseModel]:
        return cast(type[BaseModel], self._load(self.params))

    def factory(self) -> Callable[..., Any]:
        return cast(Callable[..., Any], self._load(self.target))

    def validate(self, params: dict[str, Any]) -> BaseModel:
        return self.params_model().model_validate(params)


_BACKENDS = {
    ("camera", "sim"): Backend("camera", "sim", "lightwell.hardware.sim.camera:SimCamera",
                               "lightwell.hardware.sim.camera:SimCameraConfig", "numpy and opencv"),
    ("camera", "emulated"): Backend(
        "camera", "emulated", "lightwell.hardware.emulated.params:open_camera",
        "lightwell.hardware.emulated.params:EmulatedParams", "numpy and opencv"),
    ("camera", "aravis"): Backend(
        "camera", "aravis", "lightwell.hardware.aravis:open_camera",
        "lightwell.hardware.aravis.params:AravisParams",
        "Aravis and PyGObject: apt-get install libaravis-0.8-0 gir1.2-aravis-0.8 "
        "libgirepository1.0-dev libcairo2-dev pkg-config && pip install 'PyGObject<3.51'"),
    ("light", "sim"): Backend("light", "sim", "lightwell.hardware.sim.light:SimLight",
                              "lightwell.hardware.sim.light:SimLightConfig", "numpy"),
    ("light", "talon-srx"): Backend(
        "light", "talon-srx", "lightwell.hardware.talon.light:TalonSrxLight",
        "lightwell.hardware.talon.light:TalonSrxParams",
        "python-can and cantools: pip install python-can cantools"),
}


def names(kind: str) -> list[str]:
    """Backend names of ``kind`` ("camera" or "light")."""
    return sorted(n for k, n in _BACKENDS if k == kind)


def get(kind: str, name: str) -> Backend:
    try:
        return _BACKENDS[(kind, name)]
    except KeyError:
        raise HardwareError(
            f"unknown {kind} backend {name!r}; choose one of {names(kind)}") from None
