"""Camera models for the closed-loop controller tests, none of which the controllers are told.

A :class:`CameraModel` turns the linear signal of :class:`tests.controllers.minicam.MiniCamera`
(levels of a linear 8-bit camera at full scale 255) into an 8-bit frame:

1. vignetting: the signal is multiplied by the cos⁴ law, 1 / (1 + (r / r0)²)², r the distance
   from the image centre over the half-diagonal, r0 set so the corners get ``vignetting_corner``
   of the centre's light;
2. sensitivity mismatch: camera k's signal is scaled by 1 + ``gain_mismatch`` · MISMATCH[k % 4];
3. temporal noise (``full_well_e`` set): the exposure time collects electrons = level / G ·
   full_well_e / 255 at gain G = 10^(g/20); shot noise (variance = electrons, Gaussian
   approximation of Poisson) and read noise (``read_noise_e`` rms) are added, then the gain;
4. response: linear, gamma 2.2 (255 · v^(1/2.2)) or the sRGB curve (IEC 61966-2-1), v the signal
   as a fraction of full scale, clipped to 0..1; rounded to the nearest level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lightwell.controllers.exposure import gain_factor

Response = Literal["linear", "gamma-2.2", "srgb"]

#: Per-camera sensitivity pattern (camera k gets entry k % 4), scaled by ``gain_mismatch``.
MISMATCH = (1.0, -1.0, 0.5, -0.5)


@dataclass(frozen=True)
class CameraModel:
    name: str = "linear"
    response: Response = "linear"
    full_well_e: float | None = None  # electrons at full scale (0 dB); None: no temporal noise
    read_noise_e: float = 0.0  # rms electrons
    vignetting_corner: float = 1.0  # relative illumination at the corners, 0 < c <= 1
    gain_mismatch: float = 0.0  # ± fraction of sensitivity between cameras

    def __post_init__(self) -> None:
        if not 0.0 < self.vignetting_corner <= 1.0:
            raise ValueError(f"vignetting_corner must be in (0, 1], got {self.vignetting_corner}")
        if not 0.0 <= self.gain_mismatch < 1.0:
            raise ValueError(f"gain_mismatch must be in [0, 1), got {self.gain_mismatch}")
        if self.full_well_e is not None and self.full_well_e <= 0:
            raise ValueError(f"full_well_e must be positive, got {self.full_well_e}")

    @property
    def noisy(self) -> bool:
        return self.full_well_e is not None

    def sensitivity(self, camera_index: int) -> float:
        return 1.0 + self.gain_mismatch * MISMATCH[camera_index % len(MISMATCH)]

    def falloff(self, shape: tuple[int, int]) -> np.ndarray:
        """cos⁴ relative illumination, 1 at the centre, ``vignetting_corner`` at the corners."""
        if self.vignetting_corner == 1.0:
            return np.ones(shape)
        h, w = shape
        yy, xx = np.mgrid[0:h, 0:w]
        r = np.hypot(yy - (h - 1) / 2, xx - (w - 1) / 2) / math.hypot((h - 1) / 2, (w - 1) / 2)
        # 1 / (1 + 1/r0²)² = corner  =>  1/r0² = corner^(-1/2) − 1
        inv_r0_sq = self.vignetting_corner**-0.5 - 1.0
        return 1.0 / (1.0 + r**2 * inv_r0_sq) ** 2

    def respond(self, fraction: np.ndarray) -> np.ndarray:
        """Response curve on the linear signal as a fraction of full scale (clipped to 0..1)."""
        v = np.clip(fraction, 0.0, 1.0)
        if self.response == "linear":
            return v
        if self.response == "gamma-2.2":
            return v ** (1.0 / 2.2)
        return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1.0 / 2.4) - 0.055)

    def inverse_response(self, level: float) -> float:
        """Linear fraction of full scale that the response maps to output ``level``."""
        y = min(max(level / 255.0, 0.0), 1.0)
        if self.response == "linear":
            return y
        if self.response == "gamma-2.2":
            return y**2.2
        return y / 12.92 if y <= 0.04045 else ((y + 0.055) / 1.055) ** 2.4

    def add_noise(self, linear_levels: np.ndarray, gain_db: float,
                  rng: np.random.Generator) -> np.ndarray:
        """Shot and read noise on a linear signal in levels (before the response)."""
        if self.full_well_e is None:
            return linear_levels
        g = gain_factor(gain_db)
        per_electron = g * 255.0 / self.full_well_e  # output levels per electron
        electrons = np.maximum(linear_levels / per_electron, 0.0)
        sigma_e = np.sqrt(electrons + self.read_noise_e**2)
        return (electrons + sigma_e * rng.standard_normal(electrons.shape)) * per_electron

    def pixel_sigma(self, linear_levels: np.ndarray, gain_db: float) -> np.ndarray:
        """Per-pixel standard deviation of the output levels of a linear signal (in levels).

        Temporal noise (shot + read, through the local slope of the response, to first order)
        and the rounding to levels (1/√12, dithered by the noise); 0 without temporal noise,
        where the rounding is not random.
        """
        if self.full_well_e is None:
            return np.zeros(np.shape(linear_levels))
        per_electron = gain_factor(gain_db) * 255.0 / self.full_well_e
        electrons = np.maximum(linear_levels, 0.0) / per_electron
        sigma_linear = np.sqrt(electrons + self.read_noise_e**2) * per_electron
        v = np.clip(np.asarray(linear_levels, dtype=np.float64) / 255.0, 0.0, 1.0 - 1e-6)
        dv = 1e-6
        slope = (self.respond(v + dv) - self.respond(v)) / dv  # output per linear fraction
        return np.sqrt((slope * sigma_linear) ** 2 + 1.0 / 12.0)

LINEAR = CameraModel()

#: The models the closed-loop tests run on: today's linear noiseless camera, each departure from
#: it alone, and all of them at once.
MODELS: dict[str, CameraModel] = {
    m.name: m
    for m in (
        LINEAR,
        CameraModel("gamma-2.2", response="gamma-2.2"),
        CameraModel("srgb", response="srgb"),
        # a small-pixel sensor: 4000 e⁻ full well, 5 e⁻ read noise (at 17 dB and level 64 of a
        # linear camera, 5.8 levels rms per pixel)
        CameraModel("shot-read-noise", full_well_e=4000.0, read_noise_e=5.0),
        # strong wide-angle vignetting: the corners get 45 % of the centre's light
        CameraModel("vignetting", vignetting_corner=0.45),
        CameraModel("gain-mismatch", gain_mismatch=0.2),
        CameraModel("srgb-noise-vignetting-mismatch", response="srgb", full_well_e=4000.0,
                    read_noise_e=5.0, vignetting_corner=0.45, gain_mismatch=0.2),
    )
}
