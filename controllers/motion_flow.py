"""Image speed from the frames themselves, for when nobody tells the loop how the robot moves.

Seed 001, Section IV-F-1, cites Han et al., who "use the median of optical flow motion as an
indicator to limit the maximum exposure time". Here corners (Shi–Tomasi) of one standard frame —
the strongest in each cell of a ``grid`` × ``grid`` division of the image, so that the median
weighs the image's area as the exposure cap's image speed does
(:mod:`lightwell.controllers.motion_blur`),
not only its brightest, most textured (nearest) parts — are tracked from each standard frame to
the next with pyramidal Lucas–Kanade and back again; tracks that do not return within
``fb_tol_px`` are dropped (occlusions, noise, the aperture problem). After ``span`` frames the
median length of the surviving tracks over their time is one estimate of the image speed, and a
new set of corners starts. Tracking over several frames rather than one pair matters: the
length of a noisy displacement is biased upwards (by ≈ σ²/d for a small displacement d), and a
texture that moves by whole texels per frame (the simulator's) alternates between two lengths;
over ``span`` frames both shrink against the displacement. The estimate is the mean of the last
``window`` such estimates; between spans the estimator rests ``pause_s``: in the loop it costs
≈ 0.6 ms per camera and cycle on average (four 802 × 550 cameras at 30 Hz: 2.4 ms of a 38 ms
cycle's CPU, measured on the 2-core development machine).

Frames are binned to at most ``max_side`` pixels (the cost is per frame) and smoothed
(Gaussian, σ = ``smooth_px``): pixel noise at high gain and texture
finer than a pixel (aliased, it does not move coherently) otherwise make corners that do not
track. Brightness constancy is helped by scaling the earlier frame to the later one's mean (the
controller changes the exposure between them). Lengths are in the image's pixels times
``px_scale`` (sensor pixels per image pixel: the luma a controller sees is binned).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

_LK = {"winSize": (11, 11), "maxLevel": 3,
       "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 0.03)}


@dataclass
class _Tracks:
    start: np.ndarray  # (n, 1, 2) float32: where each track began
    now: np.ndarray  # (n, 1, 2): where it is in ``image``
    t0_s: float
    image: np.ndarray  # the newest frame tracked into
    t_s: float
    frames: int = 0


class FlowEstimator:
    def __init__(self, *, grid: int = 12, min_tracks: int = 20, span: int = 6,
                 pause_s: float = 0.5, max_gap_s: float = 0.5, window: int = 3,
                 fb_tol_px: float = 1.0, smooth_px: float = 1.0, max_side: int = 256,
                 min_mean: float = 4.0) -> None:
        if grid * grid < min_tracks or min_tracks < 1:
            raise ValueError("need grid² >= min_tracks >= 1")
        if not (max_gap_s > 0 and fb_tol_px > 0 and window >= 1 and span >= 1
                and pause_s >= 0):
            raise ValueError("need max_gap_s > 0, fb_tol_px > 0, window >= 1, span >= 1 and "
                             "pause_s >= 0")
        self.grid = grid
        self.min_tracks = min_tracks
        self.span = span
        self.pause_s = pause_s
        self._resume_s = -math.inf
        self.max_gap_s = max_gap_s
        self.fb_tol_px = fb_tol_px
        self.min_mean = min_mean
        self.smooth_px = smooth_px
        self.max_side = max_side
        self._tracks: _Tracks | None = None
        self._speeds: deque[float] = deque(maxlen=window)
        self.last_time_s: float | None = None  # time of the newest estimate
        self.tracks = 0  # tracks alive after the newest frame

    def reset(self) -> None:
        self._tracks = None
        self._speeds.clear()
        self.last_time_s = None
        self.tracks = 0
        self._resume_s = -math.inf

    @property
    def speed_px_s(self) -> float | None:
        """Mean of the recent estimates (px/s), None before the first."""
        return float(np.mean(self._speeds)) if self._speeds else None

    def add(self, image: np.ndarray, time_s: float, px_scale: float = 1.0) -> float | None:
        """Feed the next standard frame (8-bit luma); the new estimate when this frame ends a
        span, else None."""
        if image.ndim != 2 or image.dtype != np.uint8:
            raise ValueError(f"image: need 8-bit single-channel luma, got {image.dtype} "
                             f"{image.shape}")
        if not (math.isfinite(time_s) and math.isfinite(px_scale) and px_scale > 0):
            raise ValueError(f"time_s and px_scale must be finite (px_scale > 0), got "
                             f"{time_s!r}, {px_scale!r}")
        if time_s < self._resume_s:
            return None
        image, px_scale = self._prepared(image, px_scale)
        tr = self._tracks
        dt = time_s - tr.t_s if tr is not None else 0.0
        if tr is None or tr.image.shape != image.shape or not 0 < dt <= self.max_gap_s:
            self._start(image, time_s)
            return None
        alive = self._follow(tr, image)
        self.tracks = int(alive.sum())
        if self.tracks < self.min_tracks:
            self._start(image, time_s)
            return None
        tr.start, tr.now = tr.start[alive], tr.now[alive]
        tr.image, tr.t_s, tr.frames = image, float(time_s), tr.frames + 1
        if tr.frames < self.span:
            return None
        lengths = np.linalg.norm((tr.now - tr.start).reshape(-1, 2), axis=1)
        self._speeds.append(float(np.median(lengths)) * px_scale / (time_s - tr.t0_s))
        self.last_time_s = float(time_s)
        self._tracks = None
        self._resume_s = time_s + self.pause_s  # rest before the next span: CPU for control
        return self.speed_px_s

    def _prepared(self, image: np.ndarray, px_scale: float) -> tuple[np.ndarray, float]:
        """``image`` binned to at most ``max_side`` and smoothed (a new array: the caller's
        buffer may be reused), and the sensor px per px of the result."""
        k = 1
        while max(image.shape) // k > self.max_side:
            k += 1
        if k > 1:
            size = (image.shape[1] // k, image.shape[0] // k)
            image = cv2.resize(image[: size[1] * k, : size[0] * k], size,
                               interpolation=cv2.INTER_AREA)
            px_scale *= k
        if self.smooth_px > 0:
            return cv2.GaussianBlur(image, (0, 0), self.smooth_px), px_scale
        return (image.copy() if k == 1 else image), px_scale

    def _start(self, image: np.ndarray, time_s: float) -> None:
        corners = self._corners(image) if image.mean() >= self.min_mean else None
        if corners is None or len(corners) < self.min_tracks:
            self._tracks = None  # nothing to track here: try again on the next frame
            return
        self._tracks = _Tracks(corners, corners.copy(), float(time_s), image,
                               float(time_s))

    def _follow(self, tr: _Tracks, image: np.ndarray) -> np.ndarray:
        """Move the tracks into ``image``; which of them came back (bool per track)."""
        m_before, m_after = float(tr.image.mean()), float(image.mean())
        if m_after < self.min_mean:
            return np.zeros(len(tr.now), bool)
        before = cv2.convertScaleAbs(tr.image, alpha=m_after / m_before)
        # cv2's stubs type nextPts as an array, not None (an output: None asks cv2 to make it)
        ahead, ok_a, _ = cv2.calcOpticalFlowPyrLK(  # type: ignore[call-overload]
            before, image, tr.now, None, **_LK)
        back, ok_b, _ = cv2.calcOpticalFlowPyrLK(  # type: ignore[call-overload]
            image, before, ahead, None, **_LK)
        returned = np.linalg.norm((back - tr.now).reshape(-1, 2), axis=1) < self.fb_tol_px
        tr.now = ahead
        came_back: np.ndarray = ok_a.ravel().astype(bool) & ok_b.ravel().astype(bool) & returned
        return came_back

    def _corners(self, image: np.ndarray) -> np.ndarray:
        """The strongest corner of each grid cell that has one, (n, 1, 2) float32."""
        h, w = image.shape
        found = cv2.goodFeaturesToTrack(image, 8 * self.grid * self.grid, 0.001, 3, blockSize=5)
        if found is None:
            return np.empty((0, 1, 2), np.float32)
        xy = found.reshape(-1, 2)  # strongest first
        cell = (np.minimum(xy[:, 1] * self.grid // h, self.grid - 1) * self.grid
                + np.minimum(xy[:, 0] * self.grid // w, self.grid - 1)).astype(int)
        _, first = np.unique(cell, return_index=True)
        return found[np.sort(first)]
