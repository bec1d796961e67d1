"""What every scene offers a camera: a view that renders irradiance per Bayer site.

Units: irradiance is in **lux-equivalent** (lx): for a diffuse surface of albedo ρ under
illuminance E it is ρ·E (π × luminance in cd/m²); emitters and radiance maps are scaled to the same
unit. A view folds the camera's static per-site gain (vignetting × channel sensitivity) into the
maps it precomputes, so that per frame only a few fused float32 operations remain.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import cv2
import numpy as np

from lightwell.hardware.sim.events import Event, SceneState, Timeline
from lightwell.hardware.sim.flicker import Flicker
from lightwell.hardware.sim.led import LedBar
from lightwell.hardware.sim.optics import CameraGeometry


class SceneView(ABC):
    """One camera's view of a scene."""

    shape: tuple[int, int]

    @abstractmethod
    def render(self, t_s: float, led_output: float, scale: float, exposure_s: float,
               out: np.ndarray) -> np.ndarray:
        """Write ``scale × irradiance_lx × site_gain`` at time ``t_s`` into ``out`` (h, w) float32.

        ``led_output`` is the LED's relative luminous output (1 = one light at full duty);
        ``exposure_s`` sets the motion blur (what moves relative to the camera is blurred by
        ``exposure_s × image speed``). May return another buffer than ``out``.
        """

    def blur_px_per_s(self, t_s: float) -> tuple[float, float]:
        """Image motion (|du|/s, |dv|/s in px) at ``t_s``, for motion blur. Static by default."""
        return 0.0, 0.0

    def image_speed_px_s(self, t_s: float) -> float:
        """The median over the image of the image motion's magnitude (px/s) at ``t_s``: a
        frame's blur in px is this times its exposure time (evaluation reads it; controllers
        never do). Static by default."""
        return 0.0


def box_blur(img: np.ndarray, length_px: tuple[float, float], tmp: np.ndarray) -> np.ndarray:
    """Motion blur: a box filter of the given (u, v) lengths when either spans >= 2 px.

    Returns ``img`` untouched or ``tmp`` holding the blurred image.
    """
    kx, ky = (max(1, round(v)) for v in length_px)
    if kx < 2 and ky < 2:
        return img
    cv2.blur(img, (kx, ky), dst=tmp, borderType=cv2.BORDER_REFLECT)
    return tmp


class Scene(ABC):
    """A world shared by every camera of a rig; events change it over time.

    ``flicker``: mains flicker of the lamps that give the scene's ambient light (off by default;
    a lamp-lit scenario's camera variant sets it). Views multiply their ambient (lamp) light,
    not the LED's or daylight's, by :meth:`ambient_gain`.
    """

    def __init__(self, events: list[Event] | None = None) -> None:
        self.timeline = Timeline(events)
        self.flicker = Flicker()

    def ambient_gain(self, t_s: float, exposure_s: float) -> float:
        """Mean flicker factor of the lamps over the exposure starting at ``t_s`` (1: none)."""
        return self.flicker.gain(t_s, exposure_s) if self.flicker.active else 1.0

    def travel_m(self, t_s: float) -> float:
        """Robot's axial position at ``t_s`` (scenes where the robot moves override)."""
        return 0.0

    def state(self, t_s: float) -> SceneState:
        return self.timeline.state(t_s, self.travel_m)

    @abstractmethod
    def view(self, geometry: CameraGeometry, site_gain: np.ndarray, led: LedBar) -> SceneView:
        """Precompute what one camera (``geometry``, per-site gain map) sees."""
