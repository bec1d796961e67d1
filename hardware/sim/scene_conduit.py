"""A procedural conduit: a concrete cylinder the robot drives along, with an optional opening.

Geometry (rig frame, x along the axis): a cylinder of ``diameter_m`` about the x axis; the robot's
cameras and LED sit ``camera_height_m`` above the invert (the lowest line) and ``lateral_offset_m``
left of the axis, so walls are at different distances for different cameras. The wall albedo is a
seeded, periodic concrete texture (grain, stains, cracks) in surface coordinates (axial metres,
arc metres); driving at ``speed_mps`` (changed over time by ``SpeedChange`` events,
:mod:`lightwell.hardware.sim.motion`) slides it past. Ambient light is near dark; an opening (a
disc of
bright ``opening_irradiance_lx`` at an axial position) replaces the wall beyond it and adds a glow
to the walls as the robot approaches.

Each view knows its exact image motion (for blur and for evaluation): the flow of a sample of
visible points (one per 16 × 16 px, within 50 m) per 1 m/s of travel, by projecting each point
moved 1 mm either way (a central difference, in float64).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from lightwell.hardware.sim.events import Event, OpeningAhead, SceneState
from lightwell.hardware.sim.led import LedBar
from lightwell.hardware.sim.motion import MotionProfile
from lightwell.hardware.sim.optics import (
    CameraGeometry,
    bayer_channels,
    cylinder_hits,
    per_site,
)
from lightwell.hardware.sim.scene_base import Scene, SceneView, box_blur
from lightwell.hardware.sim.texture import concrete_albedo

CONCRETE_TINT_RGB = (1.0, 0.97, 0.9)


class _ConduitView(SceneView):
    def __init__(self, scene: ConduitScene, maps: tuple[np.ndarray, np.ndarray],
                 led_map: np.ndarray, amb_map: np.ndarray, u_hit: np.ndarray | None,
                 u_rep_m: float, flow_px_per_m: np.ndarray, site_gain: np.ndarray) -> None:
        self.scene = scene
        self.shape = led_map.shape
        self._m1, self._m2 = maps
        self._led = led_map
        self._amb = amb_map
        self._u_hit = u_hit
        self._u_max = float(u_hit.max()) if u_hit is not None else -math.inf
        self._u_rep = u_rep_m
        self._flow = flow_px_per_m  # (n, 2): (du, dv) of each sampled point per metre
        self._median_flow = (float(np.median(np.abs(flow_px_per_m[:, 0]))),
                             float(np.median(np.abs(flow_px_per_m[:, 1])))) \
            if len(flow_px_per_m) else (0.0, 0.0)
        self._median_speed = float(np.median(np.hypot(flow_px_per_m[:, 0], flow_px_per_m[:, 1])))\
            if len(flow_px_per_m) else 0.0
        self._site = site_gain
        self._alb = np.empty(self.shape, np.float32)
        half = (self.shape[0] // 2, self.shape[1] // 2)
        self._alb_half = np.empty(half, np.float32)
        self._tmp_half = np.empty(half, np.float32)

    def render(self, t_s: float, led_output: float, scale: float, exposure_s: float,
               out: np.ndarray) -> np.ndarray:
        sc = self.scene
        travel = sc.travel_m(t_s)
        st = sc.state(t_s)
        amb = sc.ambient_lx * st.ambient_factor + st.extra_illuminance_lx
        if sc.flicker.active:  # the lamps flicker, the daylight from an opening does not
            amb *= sc.ambient_gain(t_s, exposure_s)
        opening = sc.opening_relative_m(st, travel)
        if opening is not None:
            gap = max(opening - self._u_rep, sc.radius_m)
            amb += st.opening_irradiance_lx * sc.opening_glow * (sc.radius_m / gap) ** 2
        off = round(travel / sc.texel_m) % sc.texture.shape[1]
        view = sc.texture2[:, off : off + sc.texture.shape[1]]
        # the albedo is sampled once per 2×2 Bayer block (texels are coarser than pixels), and
        # only it moves relative to the camera, so motion blur is applied to it alone
        cv2.remap(view, self._m1, self._m2, cv2.INTER_LINEAR, dst=self._alb_half,
                  borderMode=cv2.BORDER_WRAP)
        bx, by = self.blur_px_per_s(t_s)
        alb = box_blur(self._alb_half, (0.5 * bx * exposure_s, 0.5 * by * exposure_s),
                       self._tmp_half)
        cv2.resize(alb, (self.shape[1], self.shape[0]), dst=self._alb,
                   interpolation=cv2.INTER_NEAREST)
        cv2.addWeighted(self._led, scale * led_output, self._amb, scale * amb, 0.0, dst=out)
        cv2.multiply(out, self._alb, dst=out)
        if opening is not None and self._u_hit is not None and self._u_max > opening:
            mask = cv2.compare(self._u_hit, opening, cv2.CMP_GT)  # type: ignore[call-overload]
            bright = cv2.multiply(  # type: ignore[call-overload]
                self._site, scale * st.opening_irradiance_lx)
            cv2.copyTo(bright, mask, out)
        return out

    def blur_px_per_s(self, t_s: float) -> tuple[float, float]:
        v = abs(self.scene.motion.speed_mps(t_s))
        return self._median_flow[0] * v, self._median_flow[1] * v

    def image_speed_px_s(self, t_s: float) -> float:
        return self._median_speed * abs(self.scene.motion.speed_mps(t_s))


class ConduitScene(Scene):
    """A dark concrete conduit (seed 000's 10 m tunnel by default)."""

    def __init__(
        self,
        diameter_m: float = 10.0,
        speed_mps: float = 0.5,
        ambient_lx: float = 0.05,
        camera_height_m: float = 1.0,
        lateral_offset_m: float = 0.0,
        opening_distance_m: float | None = None,
        opening_irradiance_lx: float = 2000.0,
        opening_glow: float = 0.05,
        texel_m: float = 0.01,
        period_m: float = 6.0,
        max_range_m: float = 300.0,
        seed: int = 0,
        events: list[Event] | None = None,
    ) -> None:
        if opening_distance_m is not None:  # an opening from the start: the event, at 0 s
            events = [OpeningAhead(at_s=0.0, distance_m=opening_distance_m,
                                   irradiance_lx=opening_irradiance_lx), *(events or [])]
        super().__init__(events)
        radius = diameter_m / 2.0
        if diameter_m <= 0 or not 0 < camera_height_m < diameter_m:
            raise ValueError(
                f"conduit needs diameter_m > 0 and 0 < camera_height_m < diameter_m, got "
                f"{diameter_m}, {camera_height_m}")
        if math.hypot(lateral_offset_m, camera_height_m - radius) >= radius * 0.95:
            raise ValueError(f"lateral_offset_m={lateral_offset_m} puts the robot in the wall")
        if ambient_lx < 0 or texel_m <= 0 or period_m <= 0 or max_range_m <= 0:
            raise ValueError("ambient_lx must be >= 0 and texel_m, period_m, max_range_m > 0")
        self.diameter_m = float(diameter_m)
        self.radius_m = radius
        self._events = list(events or [])
        self.speed_mps = float(speed_mps)
        self.ambient_lx = float(ambient_lx)
        self.origin_m = np.array([0.0, lateral_offset_m, camera_height_m - radius], np.float32)
        self.opening_glow = float(opening_glow)
        self.texel_m = float(texel_m)
        self.max_range_m = float(max_range_m)
        rows = round(math.pi * diameter_m / texel_m)
        cols = round(period_m / texel_m)
        self.texture = concrete_albedo(rows, cols, self.texel_m, int(seed))
        self.texture2 = np.hstack([self.texture, self.texture])

    @property
    def speed_mps(self) -> float:
        """The speed at the start (``SpeedChange`` events change it from there)."""
        return self._speed_mps

    @speed_mps.setter
    def speed_mps(self, value: float) -> None:
        self._speed_mps = float(value)
        self.motion = MotionProfile(self._speed_mps, 0.0, self._events)
        if self.motion.turns:
            raise ValueError("the conduit scene cannot turn: its SpeedChange events may set "
                             "speed_mps only, not yaw_rate_deg_s")

    def travel_m(self, t_s: float) -> float:
        return self.motion.travel_m(t_s)

    def opening_relative_m(self, st: SceneState, travel_m: float) -> float | None:
        """Distance ahead of the robot to the opening, or ``None``."""
        return None if st.opening_axial_m is None else st.opening_axial_m - travel_m

    def _hits(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return cylinder_hits(self.origin_m, rays, self.radius_m, self.max_range_m)

    def _texture_maps(self, geometry: CameraGeometry) -> tuple[np.ndarray, np.ndarray]:
        """Fixed-point remap maps from 2×2-block centres to texture (axial, arc) texels."""
        _, points = self._hits(geometry.rays(block=2))
        rows, cols = self.texture.shape
        arc = (np.arctan2(points[..., 2], points[..., 1]) % (2 * np.pi)) * self.radius_m
        mx = np.mod((points[..., 0] - self.origin_m[0]) / self.texel_m, cols)
        my = np.mod(arc / self.texel_m, rows)
        return cv2.convertMaps(mx.astype(np.float32), my.astype(np.float32), cv2.CV_16SC2)

    def view(self, geometry: CameraGeometry, site_gain: np.ndarray, led: LedBar) -> SceneView:
        rays = geometry.rays()
        t, points = self._hits(rays)
        yz = points[..., 1:]
        normals = np.zeros_like(points)
        normals[..., 1:] = -yz / np.linalg.norm(yz, axis=-1, keepdims=True)
        led_lx = led.illuminance_lx(points, normals, self.origin_m)
        u_hit = points[..., 0] - self.origin_m[0]
        maps = self._texture_maps(geometry)
        tint = per_site(CONCRETE_TINT_RGB, bayer_channels(geometry.height, geometry.width))
        amb_map = (site_gain * tint).astype(np.float32)
        led_map = (amb_map * led_lx).astype(np.float32)
        sample = (points - self.origin_m)[::16, ::16].reshape(-1, 3).astype(np.float64)
        near = t[::16, ::16].reshape(-1) < 50.0
        flow = _flow_per_m(geometry, sample[near])
        u_rep = float(np.clip(np.median(u_hit[::16, ::16]), -20.0, 20.0))
        keep_u = u_hit.astype(np.float32) if float(u_hit.max()) > 0.5 else None
        return _ConduitView(self, maps, led_map, amb_map, keep_u, u_rep, flow, site_gain)


def _flow_per_m(geometry: CameraGeometry, points: np.ndarray, step_m: float = 1e-3
                ) -> np.ndarray:
    """(du, dv) (n, 2) in px of each point (rig frame, relative to the camera) per metre the
    robot travels forward: the scene moves back by ``step_m`` either way (central difference)."""
    fwd = geometry.axes()[0]
    ok = points @ fwd > 0.05
    back = np.array([step_m, 0.0, 0.0])
    d: NDArray[np.float64] = (geometry.project(points[ok] - back)
                              - geometry.project(points[ok] + back)) / (2 * step_m)
    return d
