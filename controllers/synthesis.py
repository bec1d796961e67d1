"""Photometric image synthesis S(I0, e0, e1) (seed 001, Section IV-B, Eq. 4).

    I1 = max(0, min(255, G⁻¹(G(I0) − ln e0 + ln e1)))

Because I0 takes only 256 values per channel, S is a 256-entry table per (channel, target): the
fast path builds the table once per target exposure and applies it with ``cv2.LUT``. The float
reference evaluates the same expression per pixel; both round to the nearest level with
``np.rint`` from the same float operations, so their uint8 outputs are identical.

Exposures e0 and e1 are exposure values in any one unit (e.g. ``exposure_value_us``): only their
ratio enters.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from lightwell.controllers.crf import N_LEVELS, ResponseCurve


def _check_exposure(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite exposure, got {value!r}")
    return value


def _check_image(image: np.ndarray, curve: ResponseCurve) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim not in (2, 3):
        raise ValueError(f"image must be H×W or H×W×C, got shape {image.shape}")
    n_img = 1 if image.ndim == 2 else image.shape[2]
    if curve.n_channels not in (1, n_img):
        raise ValueError(f"curve has {curve.n_channels} channels but image has {n_img}; "
                         "use curve.luma() for single-channel images")
    return image


def _map_levels(curve: ResponseCurve, channel: int, log_values: np.ndarray,
                e0: float, e1: float | np.ndarray) -> np.ndarray:
    """Eq. 4 on G values: shift by ln e1 − ln e0, invert, clip, round (shared by both paths)."""
    shifted = log_values - np.log(e0) + np.log(e1)  # seed 001, Eq. 4
    level: NDArray[np.float64] = np.interp(shifted, curve.log_g[channel],
                                           np.arange(N_LEVELS, dtype=np.float64))
    return np.rint(np.clip(level, 0.0, 255.0)).astype(np.uint8)


def synthesis_luts(curve: ResponseCurve, e0: float,
                   targets: Sequence[float] | NDArray[np.float64]) -> NDArray[np.uint8]:
    """Lookup tables of S for each target exposure.

    Shape (n, 256) for a single-channel curve, (n, 256, C) for a C-channel curve (the layout
    ``cv2.LUT`` takes for a C-channel image).
    """
    e0 = _check_exposure("e0", e0)
    e1s = [_check_exposure(f"targets[{k}]", t) for k, t in enumerate(targets)]
    luts = np.empty((len(e1s), N_LEVELS, curve.n_channels), dtype=np.uint8)
    e1_column = np.asarray(e1s, dtype=np.float64)[:, None]  # all targets in one vectorised pass
    for c in range(curve.n_channels):
        luts[:, :, c] = _map_levels(curve, c, curve.log_g[c][None, :], e0, e1_column)
    return luts[:, :, 0] if curve.n_channels == 1 else luts


def apply_lut(image: np.ndarray, lut: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Apply one table from :func:`synthesis_luts` to a uint8 image with ``cv2.LUT`` (into
    ``out``, a C-contiguous uint8 array of the image's shape, when given)."""
    if lut.ndim == 1:
        return cv2.LUT(image, lut, dst=out)
    if image.ndim == 2:
        raise ValueError("a multi-channel table needs a multi-channel image")
    return cv2.LUT(image, np.ascontiguousarray(lut.reshape(N_LEVELS, 1, lut.shape[-1])), dst=out)


def synthesize(image: np.ndarray, curve: ResponseCurve, e0: float,
               targets: Sequence[float]) -> np.ndarray:
    """Synthesise ``image`` (exposed at e0) at each target exposure: array (n, *image.shape).

    A single-channel curve is applied to every channel of a multi-channel image.
    """
    image = _check_image(image, curve)
    luts = synthesis_luts(curve, e0, targets)
    out = np.empty((len(luts), *image.shape), dtype=np.uint8)
    for k, lut in enumerate(luts):
        apply_lut(image, lut, out=out[k])  # straight into the result: no copy per target
    return out


def synthesize_reference(image: np.ndarray, curve: ResponseCurve, e0: float,
                         e1: float) -> np.ndarray:
    """Eq. 4 evaluated per pixel in float (no table): the reference for tests and benchmarks."""
    image = _check_image(image, curve)
    e0 = _check_exposure("e0", e0)
    e1 = _check_exposure("e1", e1)
    if image.ndim == 2:
        return _map_levels(curve, 0, curve.log_exposure(image, 0), e0, e1)
    out = np.empty_like(image)
    for c in range(image.shape[2]):
        ch = c if curve.n_channels > 1 else 0
        out[:, :, c] = _map_levels(curve, ch, curve.log_exposure(image[:, :, c], ch), e0, e1)
    return out
