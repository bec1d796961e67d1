"""JPEG thumbnails of raw Bayer frames (demosaiced), rate-limited per camera."""

from __future__ import annotations

import cv2
import numpy as np


def bayer_thumbnail_jpeg(raw: np.ndarray, max_side: int = 320, quality: int = 80,
                         bit_depth: int = 8) -> bytes:
    """A small colour JPEG of an RGGB raw image of ``bit_depth`` bits: each output pixel takes
    R, the mean of the two G and B of one 2×2 cell, picking every s-th cell so the longer side
    is at most ``max_side`` (a decimating demosaic: cheap, and plenty for a thumbnail)."""
    if bit_depth > 8:
        raw = (raw >> (bit_depth - 8)).astype(np.uint8)
    h, w = raw.shape[0] // 2 * 2, raw.shape[1] // 2 * 2
    step = 2 * max(1, -(-max(h, w) // (2 * max_side)))  # even: whole cells
    r = raw[0:h:step, 0:w:step]
    g = ((raw[0:h:step, 1:w:step].astype(np.uint16) + raw[1:h:step, 0:w:step]) // 2)
    b = raw[1:h:step, 1:w:step]
    bgr = np.dstack([b, g.astype(np.uint8), r])
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


def preview_jpeg(image: np.ndarray, max_side: int = 320, quality: int = 80) -> bytes:
    """A JPEG of an 8-bit grey or BGR preview, shrunk (area average) to at most ``max_side``."""
    height, width = image.shape[:2]
    if max(height, width) > max_side:
        scale = max_side / max(height, width)
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


class RateLimiter:
    """True at most once per ``period_s`` per key, on the loop's clock (``rate_factor`` < 1
    slows it down: load shedding)."""

    def __init__(self, hz: float) -> None:
        self.period_s = 1.0 / hz if hz > 0 else float("inf")
        self._last: dict[str, float] = {}

    def ready(self, key: str, now_s: float, rate_factor: float = 1.0) -> bool:
        last = self._last.get(key)
        if last is not None and now_s - last < self.period_s / rate_factor - 1e-9:
            return False
        self._last[key] = now_s
        return True
