"""Pixels at the camera's true bit depth, for evaluation: full scale, clipped fractions, luma.

The evaluator knows each camera's output bit depth (``camera.bit_depth``: 8, 12 or 16), so it
reads a 12-bit frame in its 16-bit container as 12-bit data — unlike a controller, which is not
told.

Clipped fractions are counted on the frame's gray image — each 2×2 RGGB cell averaged, the image
a visual-odometry consumer reads — not on single sensor sites: at high gain, temporal noise
alone sends dark sites to 0 (dark-conduit at 6000 µs / 17 dB: 4.8 % of sites read 0 while the
noiseless render has none; 0.5 % of the gray pixels do), so a per-site count would measure the
gain's noise rather than the exposure. Thresholds follow
:func:`lightwell.controllers.metrics.saturation_fractions` (≤ 2 and ≥ 253 on the 8-bit scale);
black is
counted above the camera's floor — what it reads without light, its black level through its
response — which evaluation measures on the noiseless render
(:meth:`lightwell.backend.evaluate.reference.ReferenceFinder.measure_floor`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lightwell.controllers import metrics

BLACK_LEVELS_8BIT = 2
"""A pixel within this many 8-bit levels above the black level counts as black."""
SATURATED_LEVEL_8BIT = 253
"""A pixel at or above this 8-bit level counts as saturated."""


def _check(raw: np.ndarray, bit_depth: int) -> None:
    if bit_depth == 8:
        if raw.dtype != np.uint8:
            raise ValueError(f"an 8-bit frame must be uint8, got {raw.dtype}")
    elif 9 <= bit_depth <= 16:
        if raw.dtype != np.uint16:
            raise ValueError(f"a {bit_depth}-bit frame must be uint16, got {raw.dtype}")
    else:
        raise ValueError(f"bit_depth must be 8..16, got {bit_depth}")


def full_scale(raw: np.ndarray, bit_depth: int) -> np.ndarray:
    """``raw`` using its container's full range: uint8 as is; uint16 shifted left by
    ``16 - bit_depth`` bits (a 12-bit frame's 4095 becomes 65520)."""
    _check(raw, bit_depth)
    shift = 16 - bit_depth if raw.dtype == np.uint16 else 0
    return np.left_shift(raw, shift) if shift else raw


def gray_levels(raw: np.ndarray, bit_depth: int) -> np.ndarray:
    """The frame's gray image on the 8-bit scale (uint8): each 2×2 Bayer cell averaged, read at
    its true bit depth."""
    return metrics.luma_from_bayer(full_scale(raw, bit_depth))


def clip_fractions(raw: np.ndarray, bit_depth: int, floor_level: int = 0
                   ) -> tuple[float, float]:
    """(black, saturated) fractions of the gray pixels of ``raw`` (:func:`gray_levels`).

    Black: at most :data:`BLACK_LEVELS_8BIT` above ``floor_level`` (what the camera reads
    without light, 8-bit scale); saturated: at least :data:`SATURATED_LEVEL_8BIT`.
    """
    if not 0 <= floor_level < 255:
        raise ValueError(f"floor_level must be within 0..254, got {floor_level}")
    gray = gray_levels(raw, bit_depth)
    n = float(gray.size)
    black = np.count_nonzero(gray <= np.uint8(min(255, floor_level + BLACK_LEVELS_8BIT))) / n
    saturated = np.count_nonzero(gray >= np.uint8(SATURATED_LEVEL_8BIT)) / n
    return float(black), float(saturated)


def evaluation_luma(raw: np.ndarray, bit_depth: int, *,
                    correct: Callable[[np.ndarray], np.ndarray] | None = None,
                    max_side: int = 512) -> np.ndarray:
    """8-bit luma of a Bayer frame read at its true bit depth, optionally vignette-corrected
    first (``correct`` maps a full-scale raw image to its corrected copy), ≤ ``max_side`` px."""
    image = full_scale(raw, bit_depth)
    if correct is not None:
        image = correct(image)
    return metrics.luma_from_bayer(image, max_side)
