"""GP regression (seed 001, Section IV-E) against scikit-learn's GaussianProcessRegressor."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from lightwell.controllers.gpr import (
    GPParams,
    fit,
    fit_hyperparameters,
    log_marginal_likelihood,
    rbf_kernel,
)


def _reference(x_in, y, alpha, s, length):
    kernel = (ConstantKernel(s**2, constant_value_bounds="fixed")
              * RBF(length, length_scale_bounds="fixed"))
    gp = GaussianProcessRegressor(kernel=kernel, alpha=alpha, optimizer=None, normalize_y=False)
    return gp.fit(x_in[:, None], y)


def _samples(seed: int, n: int):
    rng = np.random.default_rng(seed)
    exposure = np.exp(rng.uniform(np.log(20.0), np.log(6000.0), n))  # µs, like the rig's range
    y = rng.normal(5.0, 2.0, n)
    sigma2 = rng.uniform(0.0, 0.5, n)
    return exposure, y, sigma2


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("input_space", ["log", "linear"])
def test_mean_and_std_match_sklearn(seed: int, input_space: str) -> None:
    rng = np.random.default_rng(100 + seed)
    exposure, y, sigma2 = _samples(seed, n=int(rng.integers(3, 40)))
    s = float(rng.uniform(0.5, 5.0))
    length = (float(rng.uniform(0.3, 2.0)) if input_space == "log"
              else float(rng.uniform(200, 2000)))
    params = GPParams(signal_std=s, length_scale=length, input_space=input_space)
    model = fit(exposure, y, sigma2, params)
    grid = np.geomspace(10.0, 8000.0, 200)
    mean, var = model.predict(grid)

    to_in = np.log if input_space == "log" else (lambda v: v)
    ref = _reference(to_in(exposure), y, sigma2 + params.jitter * s**2, s, length)
    ref_mean, ref_std = ref.predict(to_in(grid)[:, None], return_std=True)
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.sqrt(var), ref_std, rtol=0, atol=1e-6)
    assert model.log_marginal_likelihood == pytest.approx(
        ref.log_marginal_likelihood_value_, abs=1e-6)


def test_paper_formula_on_a_hand_example() -> None:
    # two samples, direct matrix algebra of y* = K*ᵀ (K + diag σ²)⁻¹ y without Cholesky
    x = np.array([100.0, 400.0])
    y = np.array([2.0, 3.0])
    sigma2 = np.array([0.0, 0.1])
    params = GPParams(signal_std=2.0, length_scale=1.0, jitter=0.0)
    xs = np.array([200.0])
    lx, lxs = np.log(x), np.log(xs)
    k = rbf_kernel(lx, lx, 2.0, 1.0) + np.diag(sigma2)
    ks = rbf_kernel(lx, lxs, 2.0, 1.0)
    mean, var = fit(x, y, sigma2, params).predict(xs)
    assert mean[0] == pytest.approx((ks.T @ np.linalg.inv(k) @ y)[0], abs=1e-12)
    assert var[0] == pytest.approx((4.0 - ks.T @ np.linalg.inv(k) @ ks)[0, 0], abs=1e-12)


def test_seed_samples_with_zero_noise_and_duplicates_fit() -> None:
    # seed 001, Eq. 7: seeds have sigma² = 0; two seeds may sit at the same exposure
    x = np.array([100.0, 100.0, 200.0, 400.0])
    y = np.array([1.0, 1.0, 2.0, 1.5])
    mean, var = fit(x, y, np.zeros(4), GPParams()).predict(np.array([100.0, 300.0]))
    assert mean[0] == pytest.approx(1.0, abs=1e-4)
    assert var[0] == pytest.approx(0.0, abs=1e-6)
    assert var[1] > 0


def test_log_marginal_likelihood_matches_sklearn() -> None:
    exposure, y, sigma2 = _samples(7, 25)
    params = GPParams(signal_std=1.7, length_scale=0.6)
    ref = _reference(np.log(exposure), y, sigma2 + params.jitter * 1.7**2, 1.7, 0.6)
    ours = log_marginal_likelihood(exposure, y, sigma2, params)
    assert ours == pytest.approx(ref.log_marginal_likelihood(ref.kernel_.theta), abs=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_recovers_length_scale_of_known_gp(seed: int) -> None:
    true_s, true_l, noise = 1.5, 0.8, 0.01
    rng = np.random.default_rng(seed)
    exposure = np.exp(np.sort(rng.uniform(0.0, 12.0, 120)))
    x = np.log(exposure)
    cov = rbf_kernel(x, x, true_s, true_l) + noise * np.eye(x.size)
    y = np.linalg.cholesky(cov) @ rng.standard_normal(x.size)
    fitted = fit_hyperparameters(exposure, y, np.full(x.size, noise), restarts=3, seed=seed)
    assert 0.6 * true_l < fitted.length_scale < 1.5 * true_l
    assert 0.5 * true_s < fitted.signal_std < 2.0 * true_s
    # the optimum is at least as likely as the true hyperparameters
    truth = GPParams(signal_std=true_s, length_scale=true_l)
    assert log_marginal_likelihood(exposure, y, noise, fitted) >= (
        log_marginal_likelihood(exposure, y, noise, truth) - 1e-6)


@pytest.mark.parametrize(
    ("x", "y", "sigma2", "message"),
    [
        ([1.0, 2.0], [1.0], [0.1, 0.1], "equal lengths"),
        ([1.0, 2.0], [1.0, 2.0], [0.1, -0.1], "non-negative"),
        ([1.0, np.nan], [1.0, 2.0], [0.1, 0.1], "x contains NaN"),
        ([1.0, 2.0], [np.nan, 2.0], [0.1, 0.1], "y contains NaN"),
        ([1.0, 2.0], [1.0, 2.0], [np.inf, 0.1], "sigma2 contains NaN"),
        ([0.0, 2.0], [1.0, 2.0], [0.1, 0.1], "positive"),
        ([], [], [], "at least one"),
    ],
)
def test_bad_input_raises(x, y, sigma2, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        fit(np.array(x), np.array(y), np.array(sigma2))


def test_bad_prediction_grid_raises() -> None:
    model = fit(np.array([1.0, 2.0]), np.array([1.0, 2.0]), 0.1)
    with pytest.raises(ValueError, match="x contains NaN"):
        model.predict(np.array([np.nan]))
    with pytest.raises(ValueError, match="one-dimensional"):
        model.predict(np.ones((2, 2)))


def test_params_validate() -> None:
    with pytest.raises(ValueError):
        GPParams(length_scale=0.0)
    with pytest.raises(ValueError):
        GPParams(input_space="cubic")


def test_subtract_mean_option_is_a_constant_mean() -> None:
    exposure, y, sigma2 = _samples(3, 15)
    params = GPParams(signal_std=1.2, length_scale=0.9, subtract_mean=True)
    mean, var = fit(exposure, y, sigma2, params).predict(exposure)
    ref = _reference(np.log(exposure), y - y.mean(), sigma2 + params.jitter * 1.2**2, 1.2, 0.9)
    ref_mean, ref_std = ref.predict(np.log(exposure)[:, None], return_std=True)
    np.testing.assert_allclose(mean, ref_mean + y.mean(), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.sqrt(var), ref_std, rtol=0, atol=1e-6)
