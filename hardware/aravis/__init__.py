"""The ``aravis`` camera backend: GigE Vision cameras through Aravis 0.8 and PyGObject.

Importing this package does not import ``gi``; opening a camera does, and raises
:class:`lightwell.hardware.base.MissingDependency` with the apt/pip lines when Aravis is missing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from lightwell.hardware.aravis.frames import AravisFrame
from lightwell.hardware.aravis.params import AravisParams

if TYPE_CHECKING:
    from lightwell.hardware.aravis.camera import AravisCamera

__all__ = ["AravisCamera", "AravisFrame", "AravisParams", "open_camera"]


def __getattr__(name: str) -> Any:
    if name == "AravisCamera":
        from lightwell.hardware.aravis.camera import AravisCamera

        return AravisCamera
    raise AttributeError(name)


def open_camera(params: AravisParams | dict[str, Any]) -> AravisCamera:
    """Open one camera from validated params (or a rig-file mapping)."""
    from lightwell.hardware.aravis.camera import AravisCamera

    return AravisCamera(params if isinstance(params, AravisParams) else AravisParams(**params))
