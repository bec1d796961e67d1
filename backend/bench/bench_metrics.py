"""Benchmarks of the image metrics (seed 000, Eq. 2; seed 001, Eq. 5)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import cv2
import numpy as np

from lightwell.backend.bench.registry import BenchResult, benchmark, median_ms
from lightwell.controllers.metrics import brightness, gradient_magnitude

SHAPE = (2200, 3208)


def _textured(shape: tuple[int, int]) -> np.ndarray:
    """Smooth blobs plus noise: a histogram wide enough to make the median non-trivial."""
    rng = np.random.default_rng(0)
    h, w = shape
    blobs = cv2.resize(rng.integers(0, 256, (h // 32, w // 32), dtype=np.uint8), (w, h),
                       interpolation=cv2.INTER_CUBIC)
    return np.clip(blobs + rng.normal(0, 10, shape), 0, 255).astype(np.uint8)


def _brightness_bench(method: Literal["mean", "median"], full: np.ndarray,
                      reference: Callable[[np.ndarray], Any]) -> BenchResult:
    fast_ms = median_ms(lambda: brightness(full, method), repeats=200)
    ref_ms = median_ms(lambda: reference(full), repeats=10, warmup=1)
    diff = abs(brightness(full, method) - float(reference(full)))
    return BenchResult(median_ms=fast_ms, reference_median_ms=ref_ms, max_abs_diff=diff)


@benchmark("brightness-mean-3208x2200", target="<= 1 ms (reference: np.mean of every pixel)")
def brightness_mean() -> BenchResult:
    return _brightness_bench("mean", _textured(SHAPE), np.mean)


@benchmark("brightness-median-3208x2200", target="<= 1 ms (reference: np.median of every pixel)")
def brightness_median() -> BenchResult:
    return _brightness_bench("median", _textured(SHAPE), np.median)


@benchmark("gradient-512x384", target="mean Sobel magnitude of a 512x384 luma; < 1 ms")
def gradient_512x384() -> BenchResult:
    image = _textured((384, 512))
    fast_ms = median_ms(lambda: gradient_magnitude(image), repeats=200)
    luma = _textured((1100, 1604))
    with_resize_ms = median_ms(lambda: gradient_magnitude(luma, downsample_to=512), repeats=50)
    return BenchResult(median_ms=fast_ms,
                       extra={"from_1604x1100_ms": round(with_resize_ms, 3)})
