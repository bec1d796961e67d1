"""Kim synthesises with a calibrated response when it is given one (issue 14, item 1)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lightwell.controllers import registry
from lightwell.controllers.base import ControlConfig
from lightwell.controllers.baselines.kim_metric import entropy_weighted_gradient
from lightwell.controllers.crf import ResponseCurve
from lightwell.controllers.exposure import ExposureLimits
from lightwell.controllers.synthesis import synthesis_luts
from lightwell.controllers.types import CameraSettings
from tests.controllers.bracket_model import BRIGHT, render, scene

# one candidate only: the exposure range is a single point, gain 0
LIMITS = ExposureLimits(exposure_min_us=1200.0, exposure_max_us=1200.0, gain_max_db=0.0)
LINEAR = ResponseCurve(np.log(np.maximum(np.arange(256.0), 0.5) / 255.0), ("y",))


def _first_synthetic_score(params: dict) -> float:
    ctl = registry.create("kim", ControlConfig(cameras=["c0"], limits=LIMITS),
                          {"bo_iterations": 1, **params})
    image = cv2.resize(render(scene(3), 300.0, BRIGHT, "linear"), (94, 70),
                       interpolation=cv2.INTER_AREA)
    result = ctl.optimise([(image, CameraSettings(300.0, 0.0))])
    return float(result["y"][1])  # y[0] is the seed itself, y[1] the one synthetic query


def _expected(curve: ResponseCurve) -> float:
    image = cv2.resize(render(scene(3), 300.0, BRIGHT, "linear"), (94, 70),
                       interpolation=cv2.INTER_AREA)
    lut = synthesis_luts(curve, 300.0, [1200.0])[0]  # Eq. 4 from 300 µs to the candidate
    return entropy_weighted_gradient(cv2.LUT(image, lut)) / entropy_weighted_gradient(image)


def test_kim_synthesises_with_the_calibrated_response():
    # rel 1e-6: the metric computes in float32
    with_calibration = _first_synthetic_score({"response": LINEAR.to_json()})
    assert with_calibration == pytest.approx(_expected(LINEAR), rel=1e-6)
    default = _first_synthetic_score({})
    assert default == pytest.approx(_expected(ResponseCurve.gamma(2.2)), rel=1e-6)
    assert abs(with_calibration - default) > 0.01  # the curve makes a difference here


def test_kim_refuses_a_response_that_is_not_a_curve():
    with pytest.raises(ValueError, match="response curve"):
        registry.create("kim", ControlConfig(cameras=["c0"]), {"response": "{}"})
