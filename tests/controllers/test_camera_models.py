"""The closed-loop tests' camera models do what they say: hand-computed responses, vignetting and
mismatch, and a noise prediction (used for the tolerances) that matches the measured noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightwell.controllers.types import CameraSettings
from tests.controllers.camera_models import MODELS, CameraModel
from tests.controllers.minicam import SHAPE, MiniCamera

NOISY = [pytest.param(m, id=name) for name, m in MODELS.items() if m.noisy]


def test_linear_default_is_the_plain_minicam() -> None:
    cam = MiniCamera("c0", ambient=40.0, seed=5)
    settings = CameraSettings(700.0, 3.0)
    expected = np.clip(np.rint(cam.texture * 40e-3 * settings.exposure_value_us), 0, 255)
    np.testing.assert_array_equal(cam.render(settings, 0.0), expected.astype(np.uint8))
    np.testing.assert_array_equal(cam.render(settings, 0.0), cam.render(settings, 0.0))
    assert cam.expected_mean(settings, 0.0) == pytest.approx(float(expected.mean()))
    assert cam.frame_mean_sigma(settings, 0.0) == 0.0


def test_responses_hand_computed() -> None:
    v = np.array([0.0, 0.002, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(MODELS["linear"].respond(v), [0, 0.002, 0.5, 1, 1])
    np.testing.assert_allclose(MODELS["gamma-2.2"].respond(v), [0, 0.059319, 0.729740, 1, 1],
                               rtol=1e-5)
    # sRGB: 12.92 v below 0.0031308, else 1.055 v^(1/2.4) − 0.055
    np.testing.assert_allclose(MODELS["srgb"].respond(v), [0, 0.02584, 0.735357, 1, 1],
                               rtol=1e-5)
    for model in (MODELS["linear"], MODELS["gamma-2.2"], MODELS["srgb"]):
        for level in (1.0, 64.0, 200.0):
            fraction = model.inverse_response(level)
            assert 255.0 * float(model.respond(np.array(fraction))) == pytest.approx(level)


def test_vignetting_is_cos4_with_the_stated_corners() -> None:
    falloff = MODELS["vignetting"].falloff(SHAPE)
    corners = [falloff[0, 0], falloff[0, -1], falloff[-1, 0], falloff[-1, -1]]
    np.testing.assert_allclose(corners, 0.45)
    assert falloff.max() <= 1.0 and falloff.max() > 0.999  # the centre
    # cos⁴ law: half-way to the corner, 1 / (1 + 0.25 (0.45^-0.5 − 1))² = 0.7915
    h, w = SHAPE
    half = falloff[round((h - 1) / 4), round((w - 1) / 4)]
    assert half == pytest.approx(1 / (1 + 0.25 * (0.45**-0.5 - 1)) ** 2, abs=0.01)
    assert np.all(MODELS["linear"].falloff(SHAPE) == 1.0)


def test_mismatch_pattern_and_bad_models() -> None:
    model = MODELS["gain-mismatch"]
    assert [model.sensitivity(k) for k in range(5)] == pytest.approx([1.2, 0.8, 1.1, 0.9, 1.2])
    cams = [MiniCamera(f"c{k}", ambient=1.0, seed=k, model=model, contrast=0.0) for k in (0, 1)]
    assert cams[0].texture.mean() / cams[1].texture.mean() == pytest.approx(1.5)
    with pytest.raises(ValueError, match="vignetting_corner"):
        CameraModel(vignetting_corner=0.0)
    with pytest.raises(ValueError, match="gain_mismatch"):
        CameraModel(gain_mismatch=1.0)
    with pytest.raises(ValueError, match="full_well_e"):
        CameraModel(full_well_e=-1.0)


@pytest.mark.parametrize("model", NOISY)
@pytest.mark.parametrize(("gain_db", "ambient"), [(0.0, 1.0), (17.0, 0.15), (17.0, 0.5)])
def test_frame_mean_sigma_matches_the_measured_noise(model: CameraModel, gain_db: float,
                                                     ambient: float) -> None:
    """The predicted standard deviation of a frame's mean (which the closed-loop tolerances use)
    against the spread of 400 frames: the sample deviation of 400 is within 4 × 1/√800 = 14 %
    of the true one."""
    cam = MiniCamera("c0", ambient=ambient, seed=3, model=model)
    settings = CameraSettings(6000.0, gain_db)
    frames = np.array([cam.render(settings, 0.0) for _ in range(400)], dtype=np.float64)
    measured = float(np.std(frames.mean(axis=(1, 2)), ddof=1))
    predicted = cam.frame_mean_sigma(settings, 0.0)
    assert 5.0 < frames.mean() < 200.0  # away from the clipped ends, where it overestimates
    assert measured == pytest.approx(predicted, rel=0.14)
    # the median of integer levels moves by half-level steps on top of the sqrt(pi / 2) of a
    # Gaussian median: the bound test_consensus uses
    median_sd = float(np.std(np.median(frames, axis=(1, 2)), ddof=1))
    assert median_sd <= 1.14 * math.sqrt(math.pi / 2 * predicted**2 + 0.25)
