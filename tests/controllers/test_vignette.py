"""Tests of controllers.vignette: Eq. 3 fit, Eq. 4 filter, calibration, fast path, JSON, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightwell.controllers.vignette import (
    CHANNELS,
    DEFAULT_FALLOFF_POINTS,
    FalloffCurve,
    VignetteCorrector,
    VignetteModel,
    apply_reference,
    calibrate_flat_field,
    correction_filter,
    fit_falloff,
    gain_map,
    radial_distance_mm,
)

SHAPE = (2200, 3208)


def _quadratic_model(k: float = 0.01, pitch_mm: float = 1.0) -> VignetteModel:
    """Model fitted to points on B = 1 − k·d² (exactly representable by the quintic)."""
    d = np.arange(7, dtype=np.float64)
    return VignetteModel.from_points(d, 1 - k * d**2, pixel_pitch_mm=pitch_mm,
                                     sensor_width_px=None)


def _per_channel_model() -> VignetteModel:
    """Distinct known falloffs per RGGB channel (ascending-power coefficients, d in mm)."""
    coefficients = {
        "R": (1.0, 0.0, -0.006),
        "G1": (1.0, 0.0, -0.005),
        "G2": (1.0, -0.002, -0.0048),
        "B": (1.0, 0.0, -0.0035, -0.0001),
    }
    return VignetteModel(curves={c: FalloffCurve(coefficients=v, max_radius_mm=9.0)
                                 for c, v in coefficients.items()}, source="test")


def _flat_field(model: VignetteModel, levels: dict[str, float], dtype: type,
                noise_rel: float = 0.0, seed: int = 0) -> np.ndarray:
    """level_c × B_c(d_ij) in the RGGB layout (optionally with relative Gaussian noise)."""
    d = radial_distance_mm(SHAPE, model.pixel_pitch_mm)
    image = np.empty(SHAPE, dtype=np.float64)
    for channel, (dy, dx) in CHANNELS.items():
        image[dy::2, dx::2] = levels[channel] * model.curves[channel](d[dy::2, dx::2])
    if noise_rel:
        image *= 1 + np.random.default_rng(seed).normal(0, noise_rel, SHAPE)
    top = np.iinfo(dtype).max
    return np.clip(np.floor(image + 0.5), 0, top).astype(dtype)


# --- Eq. 3 fit ------------------------------------------------------------------------------


def test_fit_recovers_polynomial_and_curve_clips_to_unit_interval() -> None:
    d = np.linspace(0, 9, 12)
    truth = 1 - 0.01 * d**2 + 0.0005 * d**3
    np.testing.assert_allclose(fit_falloff(d, truth)[:4], [1, 0, -0.01, 0.0005], atol=1e-9)
    curve = FalloffCurve(coefficients=(1.1, -0.5), max_radius_mm=4.0)
    np.testing.assert_allclose(curve(np.array([0.0, 0.1, 1.0, 3.0, 10.0])),
                               [1.0, 1.0, 0.6, 0.0, 0.0])


def test_curve_is_held_beyond_fitted_radius() -> None:
    curve = FalloffCurve(coefficients=(1.0, -0.05), max_radius_mm=4.0)
    assert float(curve(4.0)) == pytest.approx(0.8)
    assert float(curve(100.0)) == pytest.approx(0.8)


def test_default_model_falls_from_one_to_about_point_six_at_corner() -> None:
    model = VignetteModel.default()
    corner_mm = float(radial_distance_mm(SHAPE).max())
    assert corner_mm == pytest.approx(0.0045 * math.hypot(1099.5, 1603.5))
    curve = model.curves["G1"]
    assert float(curve(0.0)) == pytest.approx(1.0, abs=1e-3)
    assert float(curve(corner_mm)) == pytest.approx(0.6, abs=0.02)
    radius, illumination = zip(*DEFAULT_FALLOFF_POINTS, strict=True)
    np.testing.assert_allclose(curve(np.array(radius)), illumination, atol=0.01)
    assert np.all(np.diff(curve(np.linspace(0, corner_mm, 200))) <= 1e-9)  # monotone


# --- Eq. 4 filter ---------------------------------------------------------------------------


def test_paper_and_exact_filters_hand_computed() -> None:
    # Shape 4×6, pitch 1 mm: centre (1.5, 2.5); pixel (0, 0) has d² = 1.5² + 2.5² = 8.5,
    # so B = 1 − 0.01·8.5 = 0.915: paper F = 2 − 0.915 = 1.085, exact F = 1 / 0.915.
    model = _quadratic_model()
    paper = gain_map(model, (4, 6), "paper")
    exact = gain_map(model, (4, 6), "exact")
    assert paper[0, 0] == pytest.approx(1.085, abs=1e-9)
    assert exact[0, 0] == pytest.approx(1 / 0.915, abs=1e-9)
    # pixel (1, 2): d² = 0.5² + 0.5² = 0.5 → B = 0.995
    assert paper[1, 2] == pytest.approx(1.005, abs=1e-9)
    assert exact[1, 2] == pytest.approx(1 / 0.995, abs=1e-9)
    assert np.all(paper >= 1) and np.all(exact >= paper)


def test_exact_filter_clips_small_falloff() -> None:
    np.testing.assert_allclose(correction_filter(np.array([0.0, 0.04, 0.5]), "exact"),
                               [20.0, 20.0, 2.0])
    np.testing.assert_allclose(correction_filter(np.array([0.0, 0.5]), "paper"), [2.0, 1.5])


def test_gain_map_uses_each_pixels_own_channel() -> None:
    model = _per_channel_model()
    gains = gain_map(model, (8, 10), "exact")
    d = radial_distance_mm((8, 10))
    for channel, (dy, dx) in CHANNELS.items():
        expected = 1 / model.curves[channel](d[dy::2, dx::2])
        np.testing.assert_allclose(gains[dy::2, dx::2], expected, rtol=1e-12)
    assert gains[0, 0] != pytest.approx(gains[1, 1])


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_exact_filter_flattens_synthetic_flat_field(dtype: type) -> None:
    model = VignetteModel.default()
    scale = 1 if dtype == np.uint8 else 256
    level = 200.0 * scale
    flat = _flat_field(model, dict.fromkeys(CHANNELS, level), dtype)
    assert flat.min() < 0.65 * level  # vignetted before correction
    corrected = VignetteCorrector(model, SHAPE, "exact").apply(flat).astype(np.float64)
    assert np.abs(corrected / level - 1).max() <= 0.02
    paper = VignetteCorrector(model, SHAPE, "paper").apply(flat).astype(np.float64)
    assert paper.min() < 0.9 * level  # Eq. 4 as printed under-corrects the corners


# --- fast path vs reference -----------------------------------------------------------------


@pytest.mark.parametrize("mode", ["exact", "paper"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_fast_path_matches_reference_within_one_level(mode: str, dtype: type) -> None:
    corrector = VignetteCorrector(VignetteModel.default(), SHAPE, mode)  # type: ignore[arg-type]
    top = np.iinfo(dtype).max
    rng = np.random.default_rng(11)
    raw = rng.integers(0, top + 1, SHAPE, dtype=dtype)
    fast = corrector.apply(raw)
    reference = corrector.apply_reference(raw)
    assert fast.dtype == dtype and fast.shape == SHAPE
    assert int(np.abs(fast.astype(np.int64) - reference).max()) <= 1
    assert fast.max() == top  # bright corners saturate rather than wrap
    out = np.empty_like(raw)
    assert corrector.apply(raw, out=out) is out
    np.testing.assert_array_equal(out, fast)


@pytest.mark.parametrize("min_falloff", [0.05, 0.001])
def test_strong_vignetting_fast_path_matches_reference(min_falloff: float) -> None:
    """Gains up to 20 (uint8 frames: an 11-bit fixed-point map) and up to 1000 (too large for
    fixed point: the float32 map): within one level of the float64 reference either way."""
    model = VignetteModel.from_points([0.0, 3.0, 6.0], [1.0, 0.2, 0.0005], degree=2)
    corrector = VignetteCorrector(model, SHAPE, "exact", min_falloff=min_falloff)
    assert corrector.gain_map.max() == pytest.approx(1 / min_falloff)
    raw = np.random.default_rng(5).integers(0, 256, SHAPE, dtype=np.uint8)
    diff = corrector.apply(raw).astype(np.int64) - corrector.apply_reference(raw)
    assert int(np.abs(diff).max()) <= 1


def test_banded_and_single_thread_paths_agree() -> None:
    model = VignetteModel.default()
    raw = np.random.default_rng(2).integers(0, 256, (10, 12), dtype=np.uint8)
    results = [VignetteCorrector(model, (10, 12), threads=t).apply(raw) for t in (1, 2, 3, 4)]
    for result in results[1:]:
        np.testing.assert_array_equal(result, results[0])
    with pytest.raises(ValueError, match="threads"):
        VignetteCorrector(model, (10, 12), threads=0)


@pytest.mark.parametrize("threads", [1, 2])
def test_non_contiguous_raw_views_are_corrected(threads: int) -> None:
    base = np.random.default_rng(4).integers(0, 256, (12, 20), dtype=np.uint8)
    for view in (base.T, base[:, ::2]):
        corrector = VignetteCorrector(VignetteModel.default(), view.shape, threads=threads)
        np.testing.assert_array_equal(corrector.apply(view),
                                      corrector.apply(np.ascontiguousarray(view)))
        assert int(np.abs(corrector.apply(view).astype(int) - corrector.apply_reference(view))
                   .max()) <= 1


def test_reference_rounds_half_up_and_clips() -> None:
    raw = np.array([[1, 3], [200, 0]], dtype=np.uint8)
    gains = np.array([[1.5, 1.5], [1.5, 2.0]])
    np.testing.assert_array_equal(apply_reference(raw, gains), [[2, 5], [255, 0]])


# --- calibration ----------------------------------------------------------------------------


@pytest.mark.parametrize("dtype, noise_rel", [(np.uint16, 0.01), (np.uint8, 0.0)])
def test_calibration_recovers_per_channel_falloff(dtype: type, noise_rel: float) -> None:
    truth = _per_channel_model()
    scale = 1 if dtype == np.uint8 else 256
    levels = {"R": 180.0 * scale, "G1": 230.0 * scale, "G2": 225.0 * scale, "B": 150.0 * scale}
    flat = _flat_field(truth, levels, dtype, noise_rel=noise_rel)
    fitted = calibrate_flat_field(flat)
    assert fitted.source == "flat-field"
    d = np.linspace(0, float(radial_distance_mm(SHAPE).max()), 50)
    for channel in CHANNELS:
        np.testing.assert_allclose(fitted.curves[channel](d), truth.curves[channel](d), atol=0.005)
    corrected = VignetteCorrector(fitted, SHAPE, "exact").apply(flat).astype(np.float64)
    for channel, (dy, dx) in CHANNELS.items():
        plane = corrected[dy::2, dx::2] / levels[channel]
        assert abs(float(np.median(plane)) - 1) <= 0.02
        if not noise_rel:
            assert np.abs(plane - 1).max() <= 0.02


def test_calibration_rejects_saturated_and_dark_flat_fields() -> None:
    model = VignetteModel.default()
    with pytest.raises(ValueError, match="saturated"):
        calibrate_flat_field(_flat_field(model, dict.fromkeys(CHANNELS, 400.0), np.uint8))
    with pytest.raises(ValueError, match="too dark"):
        calibrate_flat_field(_flat_field(model, dict.fromkeys(CHANNELS, 8.0), np.uint8))
    with pytest.raises(ValueError, match="too small"):
        calibrate_flat_field(np.full((4, 4), 100, np.uint8))


# --- JSON -----------------------------------------------------------------------------------


def test_json_round_trip() -> None:
    for model in (VignetteModel.default(), _per_channel_model()):
        text = model.to_json()
        again = VignetteModel.from_json(text)
        assert again == model
        np.testing.assert_array_equal(gain_map(again, (6, 8)), gain_map(model, (6, 8)))


def test_json_rejects_missing_channel() -> None:
    text = VignetteModel.default().to_json().replace('"G2"', '"X"')
    with pytest.raises(ValueError, match="channels"):
        VignetteModel.from_json(text)


# --- bad input ------------------------------------------------------------------------------


def test_bad_inputs_raise_value_error_naming_the_problem() -> None:
    model = VignetteModel.default()
    corrector = VignetteCorrector(model, (4, 6))
    with pytest.raises(ValueError, match="dtype"):
        corrector.apply(np.zeros((4, 6), np.float32))
    with pytest.raises(ValueError, match="does not match"):
        corrector.apply(np.zeros((6, 4), np.uint8))
    with pytest.raises(ValueError, match="even"):
        VignetteCorrector(model, (5, 6))
    with pytest.raises(ValueError, match="even"):
        apply_reference(np.zeros((4, 7), np.uint8), np.ones((4, 7)))
    with pytest.raises(ValueError, match="does not match"):
        apply_reference(np.zeros((4, 6), np.uint8), np.ones((4, 8)))
    with pytest.raises(ValueError, match="2-D"):
        calibrate_flat_field(np.zeros((4, 6, 3), np.uint8))
    with pytest.raises(ValueError, match="mode"):
        VignetteCorrector(model, (4, 6), "fancy")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="out must"):
        corrector.apply(np.zeros((4, 6), np.uint8), out=np.zeros((4, 6), np.uint16))


def test_bad_falloff_points_raise_value_error() -> None:
    with pytest.raises(ValueError, match="too few"):
        fit_falloff([0, 1, 2, 3, 4], [1, 0.9, 0.8, 0.7, 0.6])
    with pytest.raises(ValueError, match="too few"):
        fit_falloff([0, 0, 1, 1, 2, 2], [1, 1, 0.9, 0.9, 0.8, 0.8])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        fit_falloff(np.arange(6), [1.2, 1, 0.9, 0.8, 0.7, 0.6])
    with pytest.raises(ValueError, match=">= 0"):
        fit_falloff([-1, 1, 2, 3, 4, 5], [1, 1, 0.9, 0.8, 0.7, 0.6])
    with pytest.raises(ValueError, match="equal length"):
        fit_falloff([0, 1, 2], [1, 0.9])


def test_a_narrower_image_of_the_same_sensor_has_larger_pixels() -> None:
    # the datasheet curve is in mm on the 3208 px wide sensor: a 4x decimated image (802 px,
    # the embedded simulator's) must get the same gain at the same place on the sensor
    model = VignetteModel.default()
    assert model.sensor_width_px == 3208
    full = gain_map(model, SHAPE, "exact")
    quarter = gain_map(model, (550, 802), "exact")
    assert quarter[0, 0] == pytest.approx(full[0, 0], rel=0.01)  # the corner: the same B
    assert quarter[0, 0] > 1.5
    # a flat-field model is in the pitch of its own image; older stored models (no width) are
    # taken at the pitch as given
    assert calibrate_flat_field(_flat_field(model, dict.fromkeys(CHANNELS, 120.0), np.uint8)
                                ).sensor_width_px == SHAPE[1]
    legacy = VignetteModel.from_json(model.to_json().replace('"sensor_width_px":3208,', ""))
    assert legacy.sensor_width_px is None and legacy.pitch_mm(802) == model.pixel_pitch_mm
