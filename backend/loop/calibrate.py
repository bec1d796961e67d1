"""Calibration captures run by the worker on one camera: a bracketed stack, or a flat field.

``capture_response``: exposure values ``step_stops`` apart around the current one, within the
rig's limits and split by its stage plan, each frame taken only once the frame's own metadata
shows the requested settings (settings apply frames later);
the inverse response is recovered from the stack with Debevec's method (seed 001, Eq. 3).
``capture_flat_field``: the mean of a few raw frames of a uniformly lit target, fitted per Bayer
channel (seed 000, Eq. 3). Both pause control for the duration (seconds) and restore the
camera's settings after.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from lightwell.controllers.crf import ResponseCurve
from lightwell.controllers.exposure import ExposurePlan
from lightwell.controllers.metrics import luma_from_bayer
from lightwell.controllers.types import CameraSettings
from lightwell.controllers.vignette import VignetteModel, calibrate_flat_field
from lightwell.hardware.base import Camera, CameraError, Frame


def _frame_with(cam: Camera, settings: CameraSettings, timeout_s: float, tries: int) -> Frame:
    cam.apply(settings)
    for _ in range(tries):
        frame = cam.grab(timeout_s)
        if (abs(frame.exposure_us - settings.exposure_us) <= 0.02 * settings.exposure_us + 1
                and abs(frame.gain_db - settings.gain_db) <= 0.05):
            return frame
    name = getattr(cam, "camera_id", type(cam).__name__)  # never the object's repr (an address)
    raise CameraError(f"{name}: settings {settings} never took effect")


def bracket_values_us(centre_us: float, frames: int, step_stops: float,
                      plan: ExposurePlan) -> list[float]:
    """``frames`` exposure values ``step_stops`` apart around ``centre_us``, all within the
    plan's range: the window is shifted to fit, and the step shrinks when even the whole range
    is narrower than the bracket (never a value the rig's limits forbid)."""
    lo, hi = plan.min_value_us, plan.max_value_us
    span_stops = math.log2(hi / lo)
    step = min(step_stops, span_stops / (frames - 1)) if frames > 1 else 0.0
    half = step * (frames - 1) / 2.0
    centre = min(max(math.log2(centre_us), math.log2(lo) + half), math.log2(hi) - half)
    return [2.0 ** (centre + (k - (frames - 1) / 2.0) * step) for k in range(frames)]


def capture_response(cam: Camera, current: CameraSettings, *, frames: int = 9,
                     step_stops: float = 1.0, timeout_s: float = 1.0,
                     plan: ExposurePlan | None = None,
                     progress: Callable[[int, int], None] | None = None) -> ResponseCurve:
    """A bracketed stack around the current exposure value, each split into exposure time and
    gain by ``plan`` (the rig's limits and stage plan; default: seed 000's limits), then the
    inverse response by Debevec's method on exposure values e = t · 10^(g/20)."""
    if frames < 3:
        raise ValueError("frames: need at least 3 exposures for a response curve")
    plan = plan or ExposurePlan()
    values = bracket_values_us(current.exposure_value_us, frames, step_stops, plan)
    images, times_s = [], []
    try:
        for value in values:
            frame = _frame_with(cam, plan.split(value), timeout_s, tries=12)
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
