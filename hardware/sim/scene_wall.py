"""A flat wall facing each camera: uniform or procedural-concrete albedo under ambient light.

The simplest physical scene: each camera looks straight at its own wall ``distance_m`` away, lit
by ``ambient_lx`` (illuminance, changed by light-switch events) and by the LED (inverse square and
beam angle from the bar's heads). Used for seed 001's light-on/light-off test and physics tests.
"""

from __future__ import annotations

import cv2
import numpy as np

from lightwell.hardware.sim.events import Event
from lightwell.hardware.sim.led import LedBar
from lightwell.hardware.sim.optics import CameraGeometry
from lightwell.hardware.sim.scene_base import Scene, SceneView
from lightwell.hardware.sim.texture import concrete_albedo


class _WallView(SceneView):
    def __init__(self, scene: WallScene, a_map: np.ndarray, b_map: np.ndarray) -> None:
        self.scene = scene
        self.shape = a_map.shape
        self._a = a_map  # albedo × site gain
        self._b = b_map  # albedo × LED illuminance per unit output × site gain

    def render(self, t_s: float, led_output: float, scale: float, exposure_s: float,
               out: np.ndarray) -> np.ndarray:
        st = self.scene.state(t_s)
        amb = self.scene.ambient_lx * st.ambient_factor + st.extra_illuminance_lx
        if self.scene.flicker.active:
            amb *= self.scene.ambient_gain(t_s, exposure_s)
        cv2.addWeighted(self._a, scale * amb, self._b, scale * led_output, 0.0, dst=out)
        return out


class WallScene(Scene):
    """Each camera faces a wall at ``distance_m``; ``textured`` uses seeded concrete albedo."""

    def __init__(
        self,
        ambient_lx: float = 500.0,
        distance_m: float = 3.0,
        albedo: float = 0.5,
        textured: bool = True,
        texel_m: float = 0.004,
        seed: int = 0,
        events: list[Event] | None = None,
    ) -> None:
        super().__init__(events)
        if ambient_lx < 0 or distance_m <= 0 or not 0 < albedo <= 1 or texel_m <= 0:
            raise ValueError(
                "WallScene needs ambient_lx >= 0, distance_m > 0, 0 < albedo <= 1, texel_m > 0; "
                f"got {ambient_lx}, {distance_m}, {albedo}, {texel_m}"
            )
        self.ambient_lx = float(ambient_lx)
        self.distance_m = float(distance_m)
        self.albedo = float(albedo)
        self.textured = textured
        self.texel_m = float(texel_m)
        self.seed = int(seed)

    def view(self, geometry: CameraGeometry, site_gain: np.ndarray, led: LedBar) -> SceneView:
        rays = geometry.rays()
        fwd, right, down = (a.astype(np.float32) for a in geometry.axes())
        t = self.distance_m / np.maximum(rays @ fwd, 1e-6)
        points = rays * t[..., None]
        normals = np.broadcast_to(-fwd, points.shape)
        led_lx = led.illuminance_lx(points, normals, np.zeros(3, np.float32))
        if self.textured:
            rows = cols = 1024
            tex = concrete_albedo(rows, cols, self.texel_m, self.seed, self.albedo)
            # each camera's wall is a different patch of the texture
            shift = (geometry.yaw_deg * 7.3 + geometry.pitch_deg * 3.1) % cols
            mx = ((points @ right) / self.texel_m + shift).astype(np.float32)
            my = ((points @ down) / self.texel_m + 0.61 * shift).astype(np.float32)
            alb = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        else:
            alb = np.full(geometry.height * geometry.width, self.albedo, np.float32).reshape(
                geometry.height, geometry.width)
        del rays, points, normals
        a_map = (alb * site_gain).astype(np.float32)
        b_map = (a_map * led_lx).astype(np.float32)
        return _WallView(self, a_map, b_map)
