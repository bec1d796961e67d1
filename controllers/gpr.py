"""Gaussian process regression of the metric curve H(e) (seed 001, Section IV-E).

Exactly the paper's model: zero mean, RBF kernel K(x1, x2) = s² exp(−|x1 − x2|² / (2 l²)) and a
per-sample noise variance σ², so that

    y*  = K*ᵀ (K + diag σ²)⁻¹ y
    σ*² = k** − K*ᵀ (K + diag σ²)⁻¹ K*

solved with a Cholesky factorisation. ``jitter`` · s² is added to the diagonal for numerical
safety only: the paper's seed samples have σ² = 0 (Eq. 7), and seeds of several bracket levels can
synthesise the same exposure, which makes K + diag σ² singular. At the default 1e-8 it moves
predictions far less than the metric's own noise; a reference that wants equality passes
σ² + jitter·s² as its noise.

Inputs are exposure values. By default the GP works in ln(exposure) (``input_space="log"``):
exposure multiplies irradiance, brackets are geometric (ratios μ), and the metric curve is smooth
in log exposure, so one length scale fits dark and bright scenes alike. In linear exposure the
same curve is compressed in dark scenes' long exposures and stretched in bright scenes' short
ones, and the length scale would have to change with scene brightness.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.optimize import minimize

InputSpace = Literal["log", "linear"]


class GPParams(BaseModel):
    """Hyperparameters of the GP (the paper's offline-pretrained s and l)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    signal_std: float = Field(1.0, gt=0, le=1e4, description="s: prior standard deviation of H")
    length_scale: float = Field(1.0, gt=0, le=1e4, description="l, in units of the input space")
    input_space: InputSpace = "log"
    jitter: float = Field(1e-8, ge=0, le=1, description="added to the diagonal as jitter·s²")
    subtract_mean: bool = Field(False, description="fit y − mean(y) (the paper: zero mean)")


def rbf_kernel(a: np.ndarray, b: np.ndarray, signal_std: float, length_scale: float) -> np.ndarray:
    """K(x1, x2) = s² exp(−|x1 − x2|² / (2 l²)) for 1-D inputs (seed 001, Section IV-E)."""
    d = np.asarray(a, dtype=np.float64)[:, None] - np.asarray(b, dtype=np.float64)[None, :]
    return signal_std**2 * np.exp(-0.5 * (d / length_scale) ** 2)


def _as_vector(name: str, value: np.ndarray) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def to_input_space(exposure: np.ndarray, input_space: InputSpace) -> np.ndarray:
    """Map exposure values to the GP's input coordinate (ln e, or e itself)."""
    x = _as_vector("x", exposure)
    if input_space == "log":
        if np.any(x <= 0):
            raise ValueError("x: exposures must be positive for input_space='log'")
        return np.log(x)
    if input_space == "linear":
        return x
    raise ValueError(f"input_space must be 'log' or 'linear', got {input_space!r}")


def _check_training(x: np.ndarray, y: np.ndarray, sigma2: np.ndarray | float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = _as_vector("x", x)
    y = _as_vector("y", y)
    s2 = np.asarray(sigma2, dtype=np.float64)
    if s2.ndim == 0:
        s2 = np.full(x.shape, float(s2))
    s2 = _as_vector("sigma2", s2)
    if x.size == 0:
        raise ValueError("x: need at least one training sample")
    if not x.size == y.size == s2.size:
        raise ValueError(f"x, y and sigma2 must have equal lengths, got {x.size}, {y.size}, "
                         f"{s2.size}")
    if np.any(s2 < 0):
        raise ValueError("sigma2 must be non-negative")
    return x, y, s2


@dataclass(frozen=True, eq=False)
class GPModel:
    """A fitted GP: predicts H and its variance at new exposures."""

    params: GPParams
    x_train: np.ndarray  # in the input space
    y_mean: float
    alpha: np.ndarray  # (K + diag σ²)⁻¹ (y − y_mean)
    factor: tuple[np.ndarray, bool]  # lower Cholesky factor of K + diag σ² (+ jitter)
    log_marginal_likelihood: float

    def predict(self, exposure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean y* and variance σ*² at each exposure of a 1-D grid (seed 001, Section IV-E)."""
        p = self.params
        xs = to_input_space(exposure, p.input_space)
        k_star = rbf_kernel(self.x_train, xs, p.signal_std, p.length_scale)  # (N, M)
        mean = k_star.T @ self.alpha + self.y_mean
        v = solve_triangular(self.factor[0], k_star, lower=True, check_finite=False)
        var = p.signal_std**2 - np.einsum("nm,nm->m", v, v)  # k** = s² for the RBF kernel
        return mean, np.maximum(var, 0.0)


def fit(x: np.ndarray, y: np.ndarray, sigma2: np.ndarray | float,
        params: GPParams | None = None) -> GPModel:
    """Condition the GP on samples (exposure x, metric y, uncertainty σ² of y)."""
    p = params if params is not None else GPParams()
    x, y, s2 = _check_training(x, y, sigma2)
    xt = to_input_space(x, p.input_space)
    y_mean = float(np.mean(y)) if p.subtract_mean else 0.0
    r = y - y_mean
    k = rbf_kernel(xt, xt, p.signal_std, p.length_scale)
    k[np.diag_indices_from(k)] += s2 + p.jitter * p.signal_std**2
    try:
        factor = cho_factor(k, lower=True, check_finite=False)
    except np.linalg.LinAlgError as exc:
        raise ValueError("K + diag(sigma2) is not positive definite; raise jitter or sigma2"
                         ) from exc
    alpha = cho_solve(factor, r, check_finite=False)
    # keep a clean lower triangle: cho_factor leaves the other triangle as it was, and
    # solve_triangular on that Fortran-ordered buffer was 100× slower than on a plain copy
    factor = (np.ascontiguousarray(np.tril(factor[0])), True)
    lml = float(-0.5 * r @ alpha - np.sum(np.log(np.diag(factor[0])))
                - 0.5 * r.size * np.log(2.0 * np.pi))
    return GPModel(p, xt, y_mean, alpha, factor, lml)


def log_marginal_likelihood(x: np.ndarray, y: np.ndarray, sigma2: np.ndarray | float,
                            params: GPParams) -> float:
    """ln p(y | x, s, l, σ²) = −½ yᵀ(K + diag σ²)⁻¹y − ½ ln|K + diag σ²| − (N/2) ln 2π."""
    return fit(x, y, sigma2, params).log_marginal_likelihood


def fit_hyperparameters(
    x: np.ndarray,
    y: np.ndarray,
    sigma2: np.ndarray | float,
    *,
    input_space: InputSpace = "log",
    signal_std_bounds: tuple[float, float] = (1e-3, 1e3),
    length_scale_bounds: tuple[float, float] = (1e-2, 1e2),
    restarts: int = 5,
    seed: int = 0,
    jitter: float = 1e-8,
) -> GPParams:
    """Offline fit of s and l by maximising the log marginal likelihood on recorded samples.

    Optimises ln s and ln l with L-BFGS-B inside the bounds, from the bounds' geometric centre
    plus ``restarts`` random starts (uniform in log space, seeded), and keeps the best.
    """
    x, y, s2 = _check_training(x, y, sigma2)
    for name, (lo, hi) in (("signal_std_bounds", signal_std_bounds),
                           ("length_scale_bounds", length_scale_bounds)):
        if not 0 < lo < hi:
            raise ValueError(f"{name} must satisfy 0 < low < high, got {(lo, hi)}")
    if restarts < 0:
        raise ValueError(f"restarts must be >= 0, got {restarts}")
    bounds = [tuple(np.log(signal_std_bounds)), tuple(np.log(length_scale_bounds))]

    def objective(theta: np.ndarray) -> float:
        trial = GPParams(signal_std=float(np.exp(theta[0])), length_scale=float(np.exp(theta[1])),
                         input_space=input_space, jitter=jitter)
        try:
            return -log_marginal_likelihood(x, y, s2, trial)
        except ValueError:
            return np.inf

    rng = np.random.default_rng(seed)
    starts = [np.array([np.mean(b) for b in bounds])]
    starts += [np.array([rng.uniform(*b) for b in bounds]) for _ in range(restarts)]
    best = None
    for start in starts:
        res = minimize(objective, start, method="L-BFGS-B", bounds=bounds)
        if np.isfinite(res.fun) and (best is None or res.fun < best.fun):
            best = res
    if best is None:
        raise ValueError("marginal likelihood could not be evaluated at any start")
    return GPParams(signal_std=float(np.exp(best.x[0])), length_scale=float(np.exp(best.x[1])),
                    input_space=input_space, jitter=jitter)
