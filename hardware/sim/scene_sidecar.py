"""The JSON sidecar next to a captured radiance map (``lightwell capture-scene``).

``scene.hdr`` (or ``scene.exr``) comes with ``scene.hdr.json``: the capturing camera's geometry
(resolution, field of view, pixel pitch where known), how the map was made (bracket, response,
vignette) and its ``projection``. A captured map is what one camera saw through its pinhole, a
``planar`` image, not a 360° latitude–longitude panorama; :func:`scene_params` turns the sidecar
into the :class:`~lightwell.hardware.sim.scene_hdr.HdrScene` parameters that say so, so
``lightwell evaluate --scenario hdr-panorama --scene scene.hdr`` shows every simulated camera the
captured view (cropped to its aspect) instead of wrapping it round the robot. A map without a
sidecar is left as the scenario says.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

SIDECAR_FORMAT = "lightwell-scene/1"
"""The ``format`` field of every sidecar this version writes."""


def sidecar_path(path: str | Path) -> Path:
    """Where the sidecar of the radiance map ``path`` lives: ``<file name>.json`` beside it."""
    p = Path(path)
    return p.with_name(p.name + ".json")


def read_sidecar(path: str | Path) -> dict[str, Any] | None:
    """The sidecar of radiance map ``path`` as a dict; None when there is none. ValueError
    naming the file when it is not a JSON object."""
    side = sidecar_path(path)
    if not side.is_file():
        return None
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{side}: not a readable JSON sidecar ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{side}: a scene sidecar must be a JSON object")
    return data


def scene_params(path: str | Path) -> dict[str, Any]:
    """HdrScene parameters the sidecar of ``path`` implies (empty without one): a ``planar``
    capture is a static view, so the robot does not turn through it."""
    data = read_sidecar(path)
    if data is None:
        return {}
    projection = data.get("projection")
    if projection not in (None, "planar", "equirect"):
        raise ValueError(f"{sidecar_path(path)}: projection must be 'planar' or 'equirect', "
                         f"got {projection!r}")
    if projection == "planar":
        return {"projection": "planar", "yaw_rate_deg_s": 0.0}
    if projection == "equirect":
        return {"projection": "equirect"}
    return {}
