"""Lazy import of Aravis through PyGObject, with install instructions when it is missing."""

from __future__ import annotations

from functools import cache
from typing import Any

from lightwell.hardware.base import MissingDependency

INSTALL_HINT = (
    "the 'aravis' camera backend needs Aravis 0.8 and PyGObject:\n"
    "  apt-get install libaravis-0.8-0 gir1.2-aravis-0.8 "
    "libgirepository1.0-dev libcairo2-dev pkg-config\n"
    "  pip install 'PyGObject<3.51'"
)


@cache
def load_aravis() -> Any:
    """Return the ``gi.repository.Aravis`` module (0.8), or raise :class:`MissingDependency`."""
    try:
        import gi
    except ImportError as exc:
        raise MissingDependency(f"PyGObject is not installed; {INSTALL_HINT}") from exc
    try:
        gi.require_version("Aravis", "0.8")
        from gi.repository import Aravis
    except (ValueError, ImportError) as exc:
        raise MissingDependency(f"Aravis 0.8 typelib not found ({exc}); {INSTALL_HINT}") from exc
    return Aravis


@cache
def load_gio() -> Any:
    """Return ``gi.repository.Gio`` (imported after :func:`load_aravis` succeeded)."""
    load_aravis()
    from gi.repository import Gio

    return Gio


def glib_error_type() -> type[BaseException]:
    """``GLib.Error``, the exception type of every Aravis failure."""
    load_aravis()
    from gi.repository import GLib

    return GLib.Error  # type: ignore[no-any-return]  # gi.repository is untyped
