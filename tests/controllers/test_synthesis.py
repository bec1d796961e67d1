"""Image synthesis S(I0, e0, e1) (seed 001, Eq. 4).

Both synthesis paths (the LUT and ``synthesize_reference``) go through ``_map_levels``, so they are
checked here against Eq. 4 written out independently in :func:`_eq4_levels`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightwell.controllers.crf import N_LEVELS, ResponseCurve, make_monotone
from lightwell.controllers.synthesis import synthesis_luts, synthesize, synthesize_reference


def _film_like_curve(seed: int, channels: tuple[str, ...]) -> ResponseCurve:
    rng = np.random.default_rng(seed)
    rows = []
    for _ in channels:
        steps = rng.uniform(0.005, 0.08, 256)
        rows.append(make_monotone(np.cumsum(steps) - steps.sum() / 2, 24, 245))
    return ResponseCurve(np.stack(rows), channels)


def _eq4_levels(image: np.ndarray, curve: ResponseCurve, e0: float, e1: float) -> np.ndarray:
    """Seed 001, Eq. 4 per pixel in float, before rounding: max(0, min(255, G⁻¹(G(I0) − ln e0 +
    ln e1))), with G the curve's table and G⁻¹ its piecewise-linear inverse, written plainly
    (bracketing table entries, linear interpolation between them) without the module's code."""
    planes = image[:, :, None] if image.ndim == 2 else image
    out = np.empty(planes.shape, dtype=np.float64)
    for c in range(planes.shape[2]):
        table = curve.log_g[c if curve.n_channels > 1 else 0]
        g = table[planes[:, :, c].astype(np.intp)] - math.log(e0) + math.log(e1)
        # the table entry k at or below g (k in 0..254), then interpolate towards k + 1
        k = np.clip(np.searchsorted(table, g, side="right") - 1, 0, N_LEVELS - 2)
        level = k + (g - table[k]) / (table[k + 1] - table[k])
        out[:, :, c] = np.minimum(np.maximum(level, 0.0), 255.0)
    return out[:, :, 0] if image.ndim == 2 else out


def _assert_nearest_level(synthesised: np.ndarray, levels: np.ndarray) -> None:
    """Each output is the level nearest the float Eq. 4 value: |out − value| ≤ 0.5 (plus float
    rounding at an exact half, where either neighbour is the nearest)."""
    assert synthesised.dtype == np.uint8 and synthesised.shape == levels.shape
    error = np.abs(synthesised.astype(np.float64) - levels)
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error[worst] <= 0.5 + 1e-9, (worst, synthesised[worst], levels[worst])


CURVES = [ResponseCurve.gamma(2.2), ResponseCurve.gamma(1.8, channels=("b", "g", "r")),
          _film_like_curve(0, ("y",)), _film_like_curve(1, ("b", "g", "r"))]


@settings(max_examples=60, deadline=None)
@given(
    curve_index=st.integers(0, len(CURVES) - 1),
    seed=st.integers(0, 2**31 - 1),
    log2_ratio=st.floats(-6.0, 6.0, allow_nan=False),
    e0=st.floats(10.0, 10_000.0),
)
def test_both_paths_are_eq4(curve_index: int, seed: int, log2_ratio: float, e0: float) -> None:
    curve = CURVES[curve_index]
    rng = np.random.default_rng(seed)
    shape = (37, 53) if curve.n_channels == 1 else (37, 53, 3)
    image = rng.integers(0, 256, shape, dtype=np.uint8)
    e1 = e0 * 2.0**log2_ratio
    expected = _eq4_levels(image, curve, e0, e1)
    fast = synthesize(image, curve, e0, [e1])[0]
    _assert_nearest_level(fast, expected)
    _assert_nearest_level(synthesize_reference(image, curve, e0, e1), expected)
    # and the two paths agree bit for bit, as the module promises
    np.testing.assert_array_equal(fast, synthesize_reference(image, curve, e0, e1))


def test_lut_is_eq4_on_every_level() -> None:
    curve = ResponseCurve.gamma(2.2)
    lut = synthesis_luts(curve, 100.0, [200.0])[0]
    # gamma 2.2: doubling the exposure multiplies the intensity by 2^(1/2.2)
    levels = np.arange(256, dtype=np.float64)
    analytic = np.clip(levels * 2 ** (1 / 2.2), 0, 255)
    # G⁻¹ interpolates the table linearly between levels: within a level of the analytic value
    # plus rounding (level 0 is clamped to 0.5 by the gamma floor)
    assert np.max(np.abs(lut[1:] - analytic[1:])) <= 0.6
    assert lut[0] == 0 and lut[200] == 255


def test_identity_and_monotone_tables() -> None:
    curve = _film_like_curve(3, ("y",))
    luts = synthesis_luts(curve, 500.0, [500.0, 250.0, 1000.0, 4000.0])
    assert luts.shape == (4, 256) and luts.dtype == np.uint8
    np.testing.assert_array_equal(luts[0], np.arange(256))
    assert np.all(np.diff(luts.astype(int), axis=1) >= 0)
    assert np.all(luts[1] <= luts[0]) and np.all(luts[2] >= luts[0]) and np.all(luts[3] >= luts[2])


def test_batch_shapes() -> None:
    curve = _film_like_curve(4, ("b", "g", "r"))
    assert synthesis_luts(curve, 1.0, [2.0, 4.0, 8.0]).shape == (3, 256, 3)
    image = np.full((4, 5, 3), 100, np.uint8)
    out = synthesize(image, curve, 1.0, [2.0, 4.0, 8.0])
    assert out.shape == (3, 4, 5, 3)
    for k, e1 in enumerate([2.0, 4.0, 8.0]):
        _assert_nearest_level(out[k], _eq4_levels(image, curve, 1.0, e1))
    # a single-channel curve applies to every channel
    grey = synthesize(image, curve.luma(), 1.0, [2.0])[0]
    assert np.all(grey == grey[0, 0, 0])
    _assert_nearest_level(grey, _eq4_levels(image, curve.luma(), 1.0, 2.0))


def test_bad_input_raises() -> None:
    curve = ResponseCurve.gamma(2.2)
    image = np.zeros((4, 4), np.uint8)
    with pytest.raises(ValueError, match="e0"):
        synthesize(image, curve, 0.0, [1.0])
    with pytest.raises(ValueError, match=r"targets\[1\]"):
        synthesize(image, curve, 1.0, [1.0, float("nan")])
    with pytest.raises(ValueError, match="uint8"):
        synthesize(image.astype(np.float32), curve, 1.0, [1.0])
    with pytest.raises(ValueError, match="luma"):
        synthesize(image, ResponseCurve.gamma(2.2, channels=("b", "g", "r")), 1.0, [2.0])
