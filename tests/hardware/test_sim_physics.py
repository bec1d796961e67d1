"""Physics of the simulated camera: linearity, noise, vignetting, 12-bit range, response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightwell.controllers.types import CameraSettings
from lightwell.hardware.sim.optics import CameraGeometry, Vignetting, vignetting_map
from lightwell.hardware.sim.response import as_response_lut, gamma_lut
from lightwell.hardware.sim.sensor import NoiseTerms
from tests.hardware.sim_helpers import wall_camera


def test_doubling_exposure_doubles_linear_signal() -> None:
    cam = wall_camera(100.0)
    a = cam.expected_dn(0, CameraSettings(4000.0, 0.0)).copy()
    b = cam.expected_dn(0, CameraSettings(8000.0, 0.0)).copy()
    np.testing.assert_allclose(b, 2.0 * a, rtol=1e-5)
    qa = cam.render_dn(0, CameraSettings(4000.0, 0.0)).astype(int).copy()
    qb = cam.render_dn(0, CameraSettings(8000.0, 0.0)).astype(int)
    assert qa.mean() > 50
    assert np.abs(qb - 2 * qa).max() <= 1


def test_gain_db_scales_signal_as_amplitude() -> None:
    cam = wall_camera(100.0)
    a = cam.expected_dn(0, CameraSettings(1000.0, 0.0)).copy()
    b = cam.expected_dn(0, CameraSettings(1000.0, 20.0))
    np.testing.assert_allclose(b, 10.0 * a, rtol=1e-5)


def test_noise_variance_grows_with_gain_and_matches_model() -> None:
    cam = wall_camera(100.0, noise=True, width=128, height=96)
    variances = []
    for gain_db in (0.0, 12.0, 24.0):
        s = CameraSettings(20_000.0 / 10 ** (gain_db / 20), gain_db)  # same mean signal
        mu = cam.expected_dn(1, s).copy()
        q = cam.render_dn(1, s).astype(np.float64)
        var = float(np.var(q - mu))
        terms = NoiseTerms.for_gain(cam.config.sensor, 10 ** (gain_db / 20))
        model = terms.shot_dn * float(mu.mean()) + terms.floor_dn2 + 1 / 12
        assert var == pytest.approx(model, rel=0.1)
        variances.append(var)
    assert variances[0] < variances[1] < variances[2]


def test_cos4_vignetting_corner_to_centre_ratio() -> None:
    geo = CameraGeometry(width=64, height=48, hfov_deg=70.0)
    cam = wall_camera(100.0, vignetting=Vignetting(kind="cos4"))
    mu = cam.expected_dn(0, CameraSettings(1000.0, 0.0))
    x, y = 0.5 - 32, 0.5 - 24  # corner pixel centre relative to the principal point
    theta = math.atan(math.hypot(x, y) / geo.focal_px)
    # (0, 0) and (24, 32) are both R sites
    assert mu[0, 0] / mu[24, 32] == pytest.approx(math.cos(theta) ** 4 / _centre_cos4(geo),
                                                  rel=1e-4)
    assert 0.3 < mu[0, 0] / mu[24, 32] < 0.45


def _centre_cos4(geo: CameraGeometry) -> float:
    r = math.hypot(0.5, 0.5)
    return math.cos(math.atan(r / geo.focal_px)) ** 4


def test_polynomial_vignetting_as_configured() -> None:
    geo = CameraGeometry(width=64, height=48)
    v = vignetting_map(geo, Vignetting(kind="poly", coeffs=(-0.4, 0.0, 0.0)))
    rn2 = ((31.5**2 + 23.5**2) / (32**2 + 24**2))
    assert v[0, 0] / v[24, 32] == pytest.approx((1 - 0.4 * rn2) / (1 - 0.4 * 0.5**2 / 1000),
                                                rel=1e-3)
    with pytest.raises(ValueError, match="non-positive"):
        vignetting_map(geo, Vignetting(kind="poly", coeffs=(-1.5, 0.0, 0.0)))


def test_12bit_output_range_and_saturation() -> None:
    bright = wall_camera(5000.0, noise=True)
    f = bright.render_raw(0, CameraSettings(100_000.0, 10.0))
    assert f.dtype == np.uint16 and f.max() == 4095 and f.min() == 4095
    dark = wall_camera(0.0, noise=True)
    g = dark.render_raw(0, CameraSettings(10.0, 48.0))
    assert g.dtype == np.uint16 and g.min() == 0 and 0 < g.max() <= 4095


def test_fast_chain_equals_reference() -> None:
    cam = wall_camera(80.0, noise=True, width=128, height=96)
    s = CameraSettings(3000.0, 12.0)
    fast = cam.render_dn(4, s).astype(int).copy()
    ref = cam.render_dn(4, s, reference=True).astype(int)
    assert np.abs(fast - ref).max() <= 1
    assert np.mean(fast != ref) < 0.01


def test_response_lut_protocol_and_plugin() -> None:
    lut = gamma_lut(2.2)
    assert lut.shape == (4096,) and lut.dtype == np.uint8
    assert lut[0] == 0 and lut[-1] == 255 and lut[197] == 64
    np.testing.assert_array_equal(as_response_lut(lambda x: 255 * x), as_response_lut("linear"))
    inverted = np.arange(4096)[::-1] // 16
    cam = wall_camera(100.0, pixel_format="BayerRG8", response=inverted)
    frame = cam.render_raw(0, CameraSettings(1000.0, 0.0))
    q = cam.render_dn(0, CameraSettings(1000.0, 0.0))
    np.testing.assert_array_equal(frame, inverted[q].astype(np.uint8))
    with pytest.raises(ValueError, match="0, 255"):
        as_response_lut(np.full(4096, 300.0))
    with pytest.raises(ValueError, match="unknown response"):
        as_response_lut("sRGB-ish")


def test_motion_blur_follows_exposure_and_speed() -> None:
    from lightwell.hardware.sim.camera import SimCamera, SimCameraConfig
    from lightwell.hardware.sim.scene_conduit import ConduitScene
    from lightwell.hardware.sim.sensor import SensorConfig

    scene = ConduitScene(speed_mps=2.0, ambient_lx=100.0, seed=3)
    cfg = SimCameraConfig(geometry=CameraGeometry(width=320, height=220, yaw_deg=90.0),
                          sensor=SensorConfig(noise=False))
    cam = SimCamera(cfg, scene)
    bx, by = cam.view.blur_px_per_s(0.0)
    assert bx > 10 * max(by, 1.0)  # side camera: image moves horizontally

    def sharpness(exposure_us: float) -> float:
        img = cam.expected_dn(0, CameraSettings(exposure_us, 0.0)).astype(np.float64)
        g = img[0::2, 1::2] / img.mean()  # one Bayer channel: no colour alternation
        return float(np.abs(np.diff(g, axis=1)).mean())

    assert sharpness(40_000.0) < 0.6 * sharpness(1000.0)
