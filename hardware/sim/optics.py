"""Camera geometry (pinhole rays in the rig frame), lens vignetting and the Bayer RGGB layout.

Rig frame: x forward (the conduit axis, direction of travel), y left, z up; the cameras sit at
the robot's centre. A camera's yaw turns it left from forward, pitch tilts it up. Image axes:
u to the right, v down, pixel centres at (i + 0.5).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

BAYER_RGGB = np.array([[0, 1], [1, 2]], dtype=np.int8)
"""Channel index (0 R, 1 G, 2 B) of each site of the 2×2 RGGB tile."""


class Vignetting(BaseModel):
    """Lens vignetting: ``cos4`` (natural cos⁴ law from the field angle), ``poly`` (radial
    polynomial 1 + k1 r² + k2 r⁴ + k3 r⁶, r = 1 at the image corner) or ``none``."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["cos4", "poly", "none"] = "cos4"
    coeffs: tuple[float, float, float] = (-0.5, 0.0, 0.0)


class CameraGeometry(BaseModel):
    """Resolution, horizontal field of view and pointing of one camera."""

    model_config = ConfigDict(extra="forbid")

    width: int = Field(1604, ge=2)
    height: int = Field(1100, ge=2)
    hfov_deg: float = Field(70.0, gt=1.0, lt=170.0)
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0

    def model_post_init(self, _ctx: object) -> None:
        if self.width % 2 or self.height % 2:
            raise ValueError(
                f"Bayer resolution must be even, got {self.width}×{self.height}"
            )

    @property
    def focal_px(self) -> float:
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit vectors (forward, right, down) of the camera in the rig frame."""
        yaw, pitch = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        fwd = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch),
                        math.sin(pitch)])
        right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
        down = np.cross(fwd, right)
        return fwd, right, down

    def pixel_offsets(self, block: int = 1
                      ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(x, y) offsets from the principal point, in px (float32), of every pixel centre —
        or, with ``block`` > 1, of the centre of every block × block tile."""
        x = (np.arange(self.width // block, dtype=np.float32) + 0.5) * block - self.width / 2.0
        y = (np.arange(self.height // block, dtype=np.float32) + 0.5) * block - self.height / 2.0
        return np.meshgrid(x, y)

    def rays(self, block: int = 1) -> NDArray[np.float32]:
        """Unit ray directions in the rig frame of every pixel (or block), (h, w, 3) float32."""
        fwd, right, down = (a.astype(np.float32) for a in self.axes())
        xs, ys = self.pixel_offsets(block)
        f = np.float32(self.focal_px)
        rays: NDArray[np.float32] = f * fwd + xs[..., None] * right + ys[..., None] * down
        rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
        return rays

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (…, 2) (u, v, pixel-centre convention) of rig-frame points (…, 3)."""
        fwd, right, down = self.axes()
        z = points @ fwd
        u = self.focal_px * (points @ right) / z + self.width / 2.0
        v = self.focal_px * (points @ down) / z + self.height / 2.0
        return np.stack([u, v], axis=-1)


def cylinder_hits(origin_m: np.ndarray, rays: np.ndarray, radius_m: float,
                  max_range_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Where rays from ``origin_m`` (inside a cylinder of ``radius_m`` about the x axis) meet
    its wall: the range t (…,) float32, capped at ``max_range_m``, and the points (…, 3)."""
    o = np.asarray(origin_m, dtype=np.float32)
    dy, dz = rays[..., 1], rays[..., 2]
    a = np.maximum(dy * dy + dz * dz, 1e-12)
    b = 2.0 * (o[1] * dy + o[2] * dz)
    c = o[1] ** 2 + o[2] ** 2 - radius_m**2
    t = (-b + np.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    t = np.minimum(t, max_range_m).astype(np.float32)
    return t, o + rays * t[..., None]


def vignetting_map(geometry: CameraGeometry, vignetting: Vignetting) -> NDArray[np.float32]:
    """Relative illumination per pixel (1 at the optical centre), float32 (h, w)."""
    xs, ys = geometry.pixel_offsets()
    r2 = xs * xs + ys * ys
    if vignetting.kind == "none":
        return np.ones_like(r2)
    if vignetting.kind == "cos4":
        # cos θ = f / sqrt(f² + r²) for the field angle θ of a pinhole lens
        f2 = np.float32(geometry.focal_px**2)
        return ((f2 / (f2 + r2)) ** 2).astype(np.float32)
    half_diag2 = (geometry.width / 2.0) ** 2 + (geometry.height / 2.0) ** 2
    rn2 = r2 / np.float32(half_diag2)
    k1, k2, k3 = vignetting.coeffs
    v = 1.0 + rn2 * (k1 + rn2 * (k2 + rn2 * k3))
    if np.any(v <= 0):
        raise ValueError(f"vignetting coeffs {vignetting.coeffs} give non-positive illumination")
    return v.astype(np.float32)


def bayer_channels(height: int, width: int) -> NDArray[np.int8]:
    """Channel index (0 R, 1 G, 2 B) of every site of an RGGB mosaic, int8 (h, w)."""
    return np.tile(BAYER_RGGB, (height // 2, width // 2))


def per_site(values_rgb: tuple[float, float, float], channels: NDArray[np.integer[Any]]
             ) -> NDArray[np.float32]:
    """A per-site float32 map holding ``values_rgb[channel]``."""
    site_values: NDArray[np.float32] = np.asarray(values_rgb, dtype=np.float32)[channels]
    return site_values


def mosaic_from_bgr(image_bgr: np.ndarray) -> np.ndarray:
    """Pick each site's channel from an (h, w, 3) BGR image: the RGGB mosaic, float32 (h, w)."""
    h, w = image_bgr.shape[:2]
    out = np.empty((h, w), dtype=np.float32)
    out[0::2, 0::2] = image_bgr[0::2, 0::2, 2]
    out[0::2, 1::2] = image_bgr[0::2, 1::2, 1]
    out[1::2, 0::2] = image_bgr[1::2, 0::2, 1]
    out[1::2, 1::2] = image_bgr[1::2, 1::2, 0]
    return out

