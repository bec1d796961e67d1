"""Clipped seeds carry no information (controllers/bracket_clip.py), and what fit_step does with
them; the cross-seed correction of Eq. 4's samples (bracket_fit.cross_corrected)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lightwell.controllers import metrics
from lightwell.controllers.bracket_clip import ClipRule, clip_fractions, escape_exposure, seed_kind
from lightwell.controllers.bracket_fit import (
    Seed,
    cross_corrected,
    downsample,
    fit_step,
    synthetic_exposures,
)
from lightwell.controllers.crf import ResponseCurve
from lightwell.controllers.gpr import GPParams
from lightwell.controllers.synthesis import synthesis_luts
from tests.controllers.bracket_model import BRIGHT, render, scene

GP = GPParams(signal_std=1.0, length_scale=0.45)
RULE = ClipRule()


def test_clip_fractions_and_kinds_by_hand():
    image = np.array([[0, 2, 3, 128], [252, 253, 255, 255]], dtype=np.uint8)
    assert clip_fractions(image, RULE) == (2 / 8, 3 / 8)  # <= 2 black, >= 253 saturated
    assert seed_kind(0.2, 0.3, RULE) == "informative"  # half unclipped
    assert seed_kind(0.1, 0.45, RULE) == "white"
    assert seed_kind(0.45, 0.1, RULE) == "black"
    assert seed_kind(0.5, 0.5, ClipRule(informative_fraction=0.0)) == "informative"


def test_escape_tiles_the_range_past_the_seeds():
    mu = 4.0
    # all white: e_lowest / μ², so the next O frame (at e_lowest / μ) reaches e_lowest
    assert escape_exposure([250.0, 1000.0, 4000.0], ["white"] * 3, mu) == 250.0 / 16
    # all black: e_highest · μ², the next U frame at μ · e_highest
    assert escape_exposure([250.0, 1000.0, 4000.0], ["black"] * 3, mu) == 4000.0 * 16
    # black below, white above: the geometric mean of the two
    assert escape_exposure([250.0, 1000.0, 4000.0], ["black", "white", "white"],
                           mu) == pytest.approx((250.0 * 1000.0) ** 0.5)
    with pytest.raises(ValueError, match="informative"):
        escape_exposure([1.0, 2.0], ["informative", "white"], mu)


def test_all_white_seeds_step_below_the_lowest_seed():
    """Before, the GP's range started at the lowest seed: all-white seeds chose >= that seed,
    and the loop stayed white."""
    irradiance = scene(3)
    seeds = [Seed(lv, render(irradiance, e, BRIGHT, "gamma-2.2"), e)
             for lv, e in (("S", 50_000.0), ("O", 200_000.0))]  # 7 stops over the optimum
    assert all(clip_fractions(s.image, RULE)[1] > 0.9 for s in seeds)
    fit = fit_step(seeds, ResponseCurve.gamma(2.2), 4.0, 20, 0.3, GP, 10, 1e6, clip=RULE)
    assert fit.rule == "escape" and fit.seed_kinds == ["white", "white"]
    assert fit.chosen_us == 50_000.0 / 16


def test_a_black_seed_gives_only_its_own_sample():
    irradiance = scene(3)
    black = Seed("U", render(irradiance, 10.0, BRIGHT / 167, "linear"), 10.0)
    assert clip_fractions(downsample(black.image, 128), RULE)[0] > 0.5
    lit = Seed("S", render(irradiance, 300.0, BRIGHT, "linear"), 300.0)
    fit = fit_step([black, lit], ResponseCurve.gamma(2.2), 4.0, 20, 0.3, GP, 10, 1e6, clip=RULE)
    assert fit.seed_kinds == ["black", "informative"]
    assert fit.level.count("U") == 1 and fit.level.count("S") == 21  # Eq. 6: n + 1 for S


def test_cross_correction_is_exact_at_the_real_frame_it_reaches():
    """A gamma curve on a linear camera: U synthesised to the S exposure misses S's real metric;
    corrected, it meets it there, the seed's own sample is unchanged, and the top seed (no real
    frame in its range) is left as it is."""
    irradiance, mu = scene(3), 4.0
    curve = ResponseCurve.gamma(2.2)
    smalls, xs, ys = [], [], []
    for e in (100.0, 400.0):
        small = downsample(render(irradiance, e, BRIGHT, "linear"), 128)
        x = synthetic_exposures(e, mu, 20)
        luts = synthesis_luts(curve, e, x)
        smalls.append(small)
        xs.append(x)
        ys.append(np.array([metrics.gradient_magnitude(cv2.LUT(small, lut), None)
                            for lut in luts]))
    real_s = ys[1][0]
    assert abs(ys[0][-1] / real_s - 1) > 0.05  # the premise: the curve is off
    out = cross_corrected(xs, ys, smalls, curve, mu)
    assert out[0][-1] == pytest.approx(real_s, rel=1e-9)
    assert out[0][0] == ys[0][0]
    r = real_s / ys[0][-1]
    # linear in the exposure distance (Eq. 7's shape): half way, the square root of the ratio
    assert out[0][10] == pytest.approx(ys[0][10] * r**0.5, rel=1e-9)
    np.testing.assert_array_equal(out[1], ys[1])
