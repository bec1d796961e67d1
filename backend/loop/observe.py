"""From a raw frame to what a controller sees: vignette-corrected luma and the frame's settings."""

from __future__ import annotations

import os
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from lightwell.controllers.metrics import luma_from_bayer, to_8bit
from lightwell.controllers.types import Observation
from lightwell.controllers.vignette import VignetteCorrector, VignetteModel
from lightwell.hardware.base import Frame


class Observer:
    """Per-camera vignette correction (cached per shape and mode) and luma extraction."""

    def __init__(self, luma_max_side: int = 512) -> None:
        self.luma_max_side = luma_max_side
        self.models: dict[str, tuple[VignetteModel, str]] = {}
        self.enabled = True
        self.mode = "exact"
        self._correctors: dict[tuple[str, tuple[int, ...], str], VignetteCorrector] = {}
        self._default = VignetteModel.default()
        self._buffers: dict[str, np.ndarray] = {}
        self._pool = ThreadPoolExecutor(max(1, min(4, os.cpu_count() or 1)),
                                        thread_name_prefix="observe")

    def set_vignette(self, enabled: bool, mode: str) -> None:
        if mode not in ("exact", "paper"):
            raise ValueError(f"vignette mode must be 'exact' or 'paper', got {mode!r}")
        self.enabled, self.mode = enabled, mode

    def set_model(self, camera_id: str, model: VignetteModel) -> None:
        self.models[camera_id] = (model, model.to_json())  # serialised once, as the cache key

    def corrected(self, frame: Frame) -> np.ndarray:
        """The raw Bayer image with the vignette filter applied (seed 000, Eq. 4)."""
        return self.corrected_raw(frame.camera_id, frame.raw)

    def corrected_raw(self, camera_id: str, raw: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return raw
        model, model_key = self.models.get(camera_id) or (self._default, "default")
        # cameras with the same model share one gain map: one 4-byte map per pixel, not four
        key = (model_key, raw.shape, self.mode)
        corrector = self._correctors.get(key)
        if corrector is None:
            # one thread per correction: observe_many runs the cameras side by side instead
            corrector = VignetteCorrector(model, raw.shape, self.mode,  # type: ignore[arg-type]
                                          threads=1)
            self._correctors[key] = corrector
        # the corrected image lives until this camera's next frame: reuse its buffer rather
        # than fault in fresh pages for every frame
        out = self._buffers.get(camera_id)
        if out is None or out.shape != raw.shape or out.dtype != raw.dtype:
            out = self._buffers[camera_id] = np.empty(raw.shape, raw.dtype)
        return corrector.apply(raw, out=out)

    def observe(self, frame: Frame, duty: float | None) -> tuple[Observation, np.ndarray]:
        """(observation, corrected raw) for one frame."""
        raw = self.corrected(frame)
        if frame.pixel_format.startswith("Mono"):
            luma = to_8bit(raw, frame.bit_depth)
            if max(luma.shape) > self.luma_max_side:
                scale = self.luma_max_side / max(luma.shape)
                size = (max(1, round(luma.shape[1] * scale)), max(1, round(luma.shape[0] * scale)))
                luma = cv2.resize(luma, size, interpolation=cv2.INTER_AREA)
        else:
            luma = luma_from_bayer(raw, self.luma_max_side, frame.bit_depth)
        obs = Observation(frame.camera_id, luma, frame.settings, frame.timestamp_s,
                          frame.sequence, duty)
        return obs, raw

    def observe_many(self, frames: Mapping[str, Frame], duty: float | None
                     ) -> dict[str, tuple[Observation, np.ndarray]]:
        """:meth:`observe` for every frame, the cameras in parallel on the observer's threads
        (OpenCV releases the GIL), so correction and binning of four cameras take the time of
        two on a 2-core machine."""
        if len(frames) <= 1:
            return {c: self.observe(f, duty) for c, f in frames.items()}
        futures = {c: self._pool.submit(self.observe, f, duty) for c, f in frames.items()}
        return {c: fut.result() for c, fut in futures.items()}

