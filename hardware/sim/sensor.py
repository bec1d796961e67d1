"""The sensor: photometric chain from scene irradiance to 12-bit digital numbers (DN).

    electrons   μ_e = E_lx · t_s · S · vignetting · channel QE     (S = sensitivity, e⁻/(lx·s))
    gain        g   = 10^(gain_db / 20)
    DN          μ   = μ_e · g · K,  K = 4095 / full_well_e          (12-bit ADC, clipped at 4095)
    noise       σ²  = μ · g · K  (shot: Poisson, gain-amplified)
                    + (g · K · σ_read)²  (read noise, gain-amplified)
                    + σ_adc²             (ADC/quantisation noise, after the gain)
    pedestal    μ  += black_level · 4095                           (before the noise and ADC)
    output      q   = clip(round(μ + σ · n), 0, 4095),  n ~ N(0, 1)
    image       I   = CRF_LUT[q]  at 8, 12 or 16 bits (see :mod:`lightwell.hardware.sim.response`)

Fixed-pattern noise (PRNU) and a camera's sensitivity mismatch scale the per-site sensitivity
once, when the camera is made (the camera folds them into its per-site gain map).

Scenes deliver ``μ`` directly (the camera passes ``t_s · S · g · K`` as the render scale), so the
per-frame cost is a few fused float32 passes. :func:`to_dn_reference` is the straightforward
float64 version kept beside the fast one, for tests (equality) and the benchmark (ratio).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

ADC_MAX_DN = 4095


class SensorConfig(BaseModel):
    """Noise and sensitivity of the sensor (defaults: a 7 MP global-shutter CMOS, ~4.5 µm)."""

    model_config = ConfigDict(extra="forbid")

    full_well_e: float = Field(10_000.0, gt=0)
    sensitivity_e_per_lx_s: float = Field(1200.0, gt=0)
    """Electrons per (lux-equivalent · second) at a green site on the optical axis: an 18 % grey
    card under 500 lx (90 lx-eq) at 1/60 s gives 0.18 of full scale (mid-grey after gamma 2.2)."""
    read_noise_e: float = Field(3.0, ge=0)
    adc_noise_dn: float = Field(0.5, ge=0)
    channel_gains_rgb: tuple[float, float, float] = (0.8, 1.0, 0.7)
    noise: bool = True
    prnu_pct: float = Field(0.0, ge=0.0, le=20.0)
    """Fixed-pattern gain noise (photo-response non-uniformity): each site's sensitivity is
    multiplied once by 1 + prnu_pct/100 · n, n ~ N(0, 1) drawn from the camera's seed."""
    black_level: float = Field(0.0, ge=0.0, lt=0.5)
    """Pedestal added to the signal before the ADC, as a fraction of its full scale (4095 DN):
    it survives into the output (nothing subtracts it) and costs as much headroom."""

    def dn_per_e(self) -> float:
        return ADC_MAX_DN / self.full_well_e

    @property
    def black_dn(self) -> float:
        return self.black_level * ADC_MAX_DN


def prnu_map(shape: tuple[int, int], prnu_pct: float, seed: int) -> NDArray[np.float32] | None:
    """Per-site fixed-pattern gain 1 + prnu_pct/100 · n (float32), or None without PRNU."""
    if prnu_pct <= 0:
        return None
    rng = np.random.default_rng([0x5F9E, int(seed)])
    gain = 1.0 + (prnu_pct / 100.0) * rng.standard_normal(shape, dtype=np.float32)
    prnu: NDArray[np.float32] = np.maximum(gain, 0.0).astype(np.float32)
    return prnu


@dataclass
class NoiseTerms:
    """Per-frame noise coefficients: σ² = shot_dn · μ + floor_dn2."""

    shot_dn: float
    floor_dn2: float

    @classmethod
    def for_gain(cls, sensor: SensorConfig, gain_linear: float) -> NoiseTerms:
        gk = gain_linear * sensor.dn_per_e()
        return cls(gk, (gk * sensor.read_noise_e) ** 2 + sensor.adc_noise_dn**2)


class Workspace:
    """Reusable float32/uint16 buffers of one frame shape."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.mu = np.empty(shape, np.float32)
        self.tmp = np.empty(shape, np.float32)
        self.q = np.empty(shape, np.uint16)


def to_dn_fast(mu: np.ndarray, terms: NoiseTerms | None, noise: np.ndarray | None,
               sign: float, ws: Workspace, clip: bool = True) -> np.ndarray:
    """Add noise to the mean DN image ``mu`` and quantise to 12 bits.

    Returns ``ws.q`` (uint16, reused by the next frame). ``clip=False`` leaves values above
    4095 (up to 65535) for a caller whose 65536-entry LUT saturates them itself.
    """
    if terms is not None and noise is not None:
        sd = ws.tmp
        cv2.addWeighted(mu, terms.shot_dn, mu, 0.0, terms.floor_dn2, dst=sd)
        cv2.sqrt(sd, dst=sd)
        cv2.multiply(sd, noise, dst=sd, scale=sign)
        cv2.add(mu, sd, dst=ws.q, dtype=cv2.CV_16U)  # adds, rounds, saturates at 0 and 65535
    else:
        cv2.add(mu, 0.0, dst=ws.q, dtype=cv2.CV_16U)  # type: ignore[call-overload]
    if clip:
        cv2.min(ws.q, ADC_MAX_DN, dst=ws.q)  # type: ignore[call-overload]
    return ws.q


def to_dn_reference(mu: np.ndarray, terms: NoiseTerms | None, noise: np.ndarray | None,
                    sign: float) -> np.ndarray:
    """The same as :func:`to_dn_fast`, written plainly in float64 (for tests and the bench)."""
    y = mu.astype(np.float64)
    if terms is not None and noise is not None:
        sigma = np.sqrt(terms.shot_dn * y + terms.floor_dn2)
        y = y + sign * sigma * noise.astype(np.float64)
    return np.clip(np.rint(y), 0, ADC_MAX_DN).astype(np.uint16)
