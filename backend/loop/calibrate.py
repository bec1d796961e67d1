"""Calibration captures run by the worker on one camera: a bracketed stack, or a flat field.

``capture_response``: exposures ``step_stops`` apart around the current one, each frame taken
only once the frame's own metadata shows the requested exposure (settings apply frames later);
the inverse response is recovered from the stack with Debevec's method (seed 001, Eq. 3).
``capture_flat_field``: the mean of a few raw frames of a uniformly lit target, fitted per Bayer
channel (seed 000, Eq. 3). Both pause control for the duration (seconds) and restore the
camera's settings after.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers.crf import ResponseCurve
from controllers.metrics import luma_from_bayer
from controllers.types import CameraSettings
from controllers.vignette import VignetteModel, calibrate_flat_field
from hardware.base import Camera, CameraError, Frame


def _frame_with(cam: Camera, settings: CameraSettings, timeout_s: float, tries: int) -> Frame:
    cam.apply(settings)
    for _ in range(tries):
        frame = cam.grab(timeout_s)
        if abs(frame.exposure_us - settings.exposure_us) <= 0.02 * settings.exposure_us + 1:
            return frame
    raise CameraError(f"{cam}: exposure {settings.exposure_us} us never took effect")


def capture_response(cam: Camera, current: CameraSettings, *, frames: int = 9,
                     step_stops: float = 1.0, timeout_s: float = 1.0,
                     progress: Callable[[int, int], None] | None = None) -> ResponseCurve:
    if frames < 3:
        raise ValueError("frames: need at least 3 exposures for a response curve")
    centre = current.exposure_us
    offsets = (np.arange(frames) - frames // 2) * step_stops
    images, times_s = [], []
    try:
        for off in offsets:
            s = CameraSettings(float(centre * 2.0**off), 0.0)
            frame = _frame_with(cam, s, timeout_s, tries=12)
            images.append(luma_from_bayer(frame.raw, 512, frame.bit_depth)
                          if frame.raw.ndim == 2 else frame.raw)
            times_s.append(frame.settings.exposure_value_us * 1e-6)
            if progress is not None:
                progress(len(images), frames)
    finally:
        cam.apply(current)
    return ResponseCurve.calibrate(images, times_s)


def capture_flat_field(cam: Camera, current: CameraSettings, *, frames: int = 4,
                       timeout_s: float = 1.0,
                       progress: Callable[[int, int], None] | None = None) -> VignetteModel:
    raws, bit_depth, dtype = [], 8, np.dtype(np.uint8)
    try:
        for _ in range(frames):
            frame = cam.grab(timeout_s)
            bit_depth, dtype = frame.bit_depth, frame.raw.dtype  # from the metadata, not values
            raws.append(frame.raw.astype(np.float32))
            if progress is not None:
                progress(len(raws), frames)
    finally:
        cam.apply(current)
    mean = np.mean(raws, axis=0)
    return calibrate_flat_field(np.rint(mean).astype(dtype), bit_depth=bit_depth)
