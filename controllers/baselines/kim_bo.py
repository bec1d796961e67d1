"""Bayesian optimisation for ``kim``: a 2-D GP over (exposure time, gain) and the GP-MI acquisition.

Kim et al. (ICRA 2018, Section IV; T-RO 2020) model the metric over the camera attributes with a
zero-mean GP and choose the next query with the GP-UCB-type mutual-information acquisition of
Contal et al. (GP-MI), as the authors' code does (``gpmi_optim``):

    a(x) = μ(x) + √α · (√(σ²(x) + ψ) − √ψ),   then ψ ← ψ + σ²(x_next)

and report the argmax of the posterior mean after the last iteration. Inputs are in stops —
log2(exposure_us) and gain_db / (20·log10 2) — so one isotropic RBF length scale fits both axes
(our reading; the authors' kernel works in µs and gain steps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

DB_PER_STOP = 20.0 * np.log10(2.0)


def to_stops(exposure_us: np.ndarray, gain_db: np.ndarray) -> np.ndarray:
    """(n, 2) inputs in stops: log2(exposure_us), gain_db / 6.02."""
    return np.column_stack([np.log2(np.asarray(exposure_us, dtype=np.float64)),
                            np.asarray(gain_db, dtype=np.float64) / DB_PER_STOP])


def rbf(a: NDArray[np.float64], b: NDArray[np.float64], signal_std: float,
        length_scale: float) -> NDArray[np.float64]:
    """K = s² exp(−|a − b|² / (2 l²)) for row vectors of a (n, d) and b (m, d)."""
    d2: NDArray[np.float64] = np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=-1)
    return signal_std**2 * np.exp(-0.5 * d2 / length_scale**2)


@dataclass(frozen=True)
class GPPosterior:
    mean: NDArray[np.float64]
    var: NDArray[np.float64]


def gp_posterior(x_train: np.ndarray, y_train: np.ndarray, x_query: np.ndarray,
                 signal_std: float, length_scale: float, noise_std: float) -> GPPosterior:
    """Zero-mean GP regression: mean and variance at ``x_query`` (Kim 2018)."""
    k = rbf(x_train, x_train, signal_std, length_scale)
    k[np.diag_indices_from(k)] += noise_std**2 + 1e-9 * signal_std**2
    factor = cho_factor(k, lower=True)
    k_star = rbf(x_train, x_query, signal_std, length_scale)
    mean = k_star.T @ cho_solve(factor, y_train)
    var = signal_std**2 - np.einsum("nm,nm->m", k_star, cho_solve(factor, k_star))
    return GPPosterior(mean, np.maximum(var, 0.0))


def gpmi_acquisition(post: GPPosterior, alpha: float, psi: float) -> NDArray[np.float64]:
    """a(x) = μ(x) + √α (√(σ²(x) + ψ) − √ψ) (GP-MI, Contal et al. 2014, as Kim 2018 uses)."""
    return post.mean + math.sqrt(alpha) * (np.sqrt(post.var + psi) - math.sqrt(psi))


def next_query(post: GPPosterior, alpha: float, psi: float) -> tuple[int, float]:
    """(index of the candidate to evaluate next, updated ψ)."""
    index = int(np.argmax(gpmi_acquisition(post, alpha, psi)))
    return index, psi + float(post.var[index])
