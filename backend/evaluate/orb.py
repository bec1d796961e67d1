"""ORB features of the standard frames on a common time grid, without a ceiling.

Modes publish standard frames at different rates (30 Hz, 15 Hz for bracketing's SUSO, gaps for
Kim's seeds), so every mode is sampled at the same instants: a grid with a step of two frame
periods (15 Hz at 30 Hz, seed 001's published rate). Each grid instant takes the standard frame
nearest to it (within half a step; ties to the earlier); an instant without one counts 0
features. ``tracked`` counts matches between the frames of consecutive grid instants.

Detection keeps up to :data:`ORB_FEATURE_CAP` features per frame, far above what any scenario
gives (about 1400 on a 200×138 luma); if a frame reaches it, ``cap_hit`` says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

ORB_FEATURE_CAP = 50_000
MATCH_MAX_HAMMING = 50
MATCH_MAX_SHIFT_PX = 30.0
_EPS = 1e-9


def grid_index(t_s: float, step_s: float) -> int:
    """The grid instant nearest ``t_s`` (ties to the earlier)."""
    return math.floor(t_s / step_s + 0.5 - _EPS)


@dataclass
class FrameGrid:
    """Collects, per camera, the standard frame nearest each grid instant (as luma).

    Frames must be offered in time order; a held frame is converted by ``to_luma`` once the
    next instant's first frame arrives, so only one raw frame per camera is kept at a time.
    """

    step_s: float
    to_luma: Callable[[str, np.ndarray], np.ndarray]
    lumas: dict[str, dict[int, np.ndarray]] = field(default_factory=dict)
    _held: dict[str, tuple[int, float, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.step_s > 0:
            raise ValueError(f"step_s must be > 0, got {self.step_s}")

    def _finalize(self, cam: str) -> None:
        k, _, raw = self._held.pop(cam)
        self.lumas.setdefault(cam, {})[k] = self.to_luma(cam, raw)

    def offer(self, cam: str, t_s: float, raw: np.ndarray) -> None:
        k = grid_index(t_s, self.step_s)
        distance = abs(t_s - k * self.step_s)
        held = self._held.get(cam)
        if held is not None and held[0] != k:
            self._finalize(cam)
            held = None
        if held is None or distance < held[1] - _EPS:
            self._held[cam] = (k, distance, raw.copy())

    def finish(self) -> None:
        for cam in list(self._held):
            self._finalize(cam)

    def instants(self, t_first_s: float, t_last_s: float) -> range:
        """Grid instants within the run (both ends included)."""
        return range(math.ceil(t_first_s / self.step_s - _EPS),
                     math.floor(t_last_s / self.step_s + _EPS) + 1)


@dataclass(frozen=True)
class OrbStats:
    detected: float
    """Mean ORB keypoints per grid instant and camera (0 where no standard frame)."""
    tracked: float
    """Mean matches between consecutive grid instants' frames (0 where either is missing)."""
    max_detected: int
    cap_hit: bool


def _detect(orb: cv2.ORB, image: np.ndarray) -> tuple[list[cv2.KeyPoint], np.ndarray | None]:
    kps, desc = orb.detectAndCompute(image, None)
    return list(kps), desc


def match_count(a: tuple[list[cv2.KeyPoint], np.ndarray | None],
                b: tuple[list[cv2.KeyPoint], np.ndarray | None]) -> int:
    """Cross-checked Hamming matches closer than :data:`MATCH_MAX_HAMMING` whose keypoints
    moved less than :data:`MATCH_MAX_SHIFT_PX`."""
    if a[1] is None or b[1] is None:
        return 0
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
    good = 0
    for m in matcher.match(a[1], b[1]):
        pa, pb = a[0][m.queryIdx].pt, b[0][m.trainIdx].pt
        if m.distance < MATCH_MAX_HAMMING and math.hypot(pa[0] - pb[0],
                                                         pa[1] - pb[1]) < MATCH_MAX_SHIFT_PX:
            good += 1
    return good


def orb_stats(lumas: Mapping[str, Mapping[int, np.ndarray]], instants: range,
              cameras: list[str]) -> OrbStats:
    """Detection and tracking counts over ``instants`` for every camera in ``cameras``."""
    orb = cv2.ORB.create(nfeatures=ORB_FEATURE_CAP, fastThreshold=10)
    detected: list[int] = []
    tracked: list[int] = []
    for cam in cameras:
        frames = lumas.get(cam, {})
        prev = None
        for k in instants:
            image = frames.get(k)
            found = _detect(orb, image) if image is not None else None
            detected.append(len(found[0]) if found is not None else 0)
            if k != instants.start:
                tracked.append(match_count(prev, found) if prev and found else 0)
            prev = found
    most = max(detected, default=0)
    return OrbStats(float(np.mean(detected)) if detected else 0.0,
                    float(np.mean(tracked)) if tracked else 0.0, most, most >= ORB_FEATURE_CAP)
