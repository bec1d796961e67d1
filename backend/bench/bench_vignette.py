"""Benchmark of the vignette filter (seed 000, Eq. 4) on a full-size raw Bayer frame."""

from __future__ import annotations

import time

import numpy as np

from lightwell.backend.bench.registry import BenchResult, benchmark, median_ms
from lightwell.controllers.vignette import VignetteCorrector, VignetteModel, apply_reference

SHAPE = (2200, 3208)


@benchmark("vignette-3208x2200",
           target="<= 4 ms, >= 10x the float64 reference, max diff <= 1 level (paper: 30 ms)")
def vignette_3208x2200() -> BenchResult:
    rng = np.random.default_rng(0)
    raw = rng.integers(0, 256, SHAPE, dtype=np.uint8)
    start = time.perf_counter()
    corrector = VignetteCorrector(VignetteModel.default(), SHAPE, "exact")
    build_ms = (time.perf_counter() - start) * 1e3
    out = np.empty_like(raw)
    fast_ms = median_ms(lambda: corrector.apply(raw, out=out), repeats=50)
    ref_ms = median_ms(lambda: apply_reference(raw, corrector.gain_map), repeats=10, warmup=1)
    diff = int(np.abs(corrector.apply(raw).astype(np.int64) - apply_reference(
        raw, corrector.gain_map)).max())
    raw16 = rng.integers(0, 65536, SHAPE, dtype=np.uint16)
    out16 = np.empty_like(raw16)
    fast16_ms = median_ms(lambda: corrector.apply(raw16, out=out16), repeats=30)
    return BenchResult(median_ms=fast_ms, reference_median_ms=ref_ms, max_abs_diff=diff,
                       extra={"uint16_ms": round(fast16_ms, 3), "build_ms": round(build_ms, 1)})
