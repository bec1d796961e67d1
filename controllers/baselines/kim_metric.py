"""Kim's entropy-weighted gradient metric (Kim, Cho & Kim, ICRA 2018, Section III; T-RO 2020).

Per pixel i, with H_i the local Shannon entropy of the intensities around i and ‖∇I(i)‖ the
gradient magnitude:

    W_i = exp(−(H_i − μ_H)² / (2 σ_H²)), rescaled to [0, 1]       (entropy weight)
    π(H_i) = 2 / (1 + exp(−a·H_i + τ)) − 1                          (activation, a = 64, τ = 4)
    M_i = 1 if H_i ≤ h_sat else 0                                    (saturation mask, h_sat = 0.01)
    g_i = W_i ‖∇I(i)‖ + π(H_i) M_i W_i · (1/N) Σ_j ‖∇I(j)‖          (Kim 2018, Section III)
    metric = (1/N) Σ_i g_i

π is ≈ −1 where the entropy is 0 (saturated or flat), so saturated pixels subtract the mean
gradient. a, τ, h_sat and the min-max rescaling of W are those of the seed-001 authors' "kim2020tro"
implementation; we use the gradient magnitude (not its square) as they do. Our readings: the
entropy window (``window`` = 5) and the Sobel gradient on the 0..255 scale.
"""

from __future__ import annotations

import cv2
import numpy as np

from lightwell.controllers.metrics import sobel_magnitude


def local_entropy(image: np.ndarray, window: int = 5) -> np.ndarray:
    """H_i = −Σ_k p_k log2 p_k of the 256-level histogram in a ``window``² neighbourhood (float32).

    Border pixels use a reflected neighbourhood. Each grey level present in the image costs one
    box filter, so this is meant for the small (≈ 100 px) images the metric is evaluated on.
    """
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"image must be a 2-D uint8 array, got {image.dtype} {image.shape}")
    if window < 2:
        raise ValueError(f"window must be >= 2, got {window}")
    out = np.zeros(image.shape, dtype=np.float32)
    for level in np.unique(image):
        p = cv2.boxFilter((image == level).astype(np.float32), -1, (window, window),
                          normalize=True, borderType=cv2.BORDER_REFLECT)
        nz = p > 1e-6
        out[nz] -= p[nz] * np.log2(p[nz])
    return np.maximum(out, 0.0)


def entropy_weighted_gradient(image: np.ndarray, window: int = 5, activation_a: float = 64.0,
                              activation_tau: float = 4.0, saturation_entropy: float = 0.01
                              ) -> float:
    """The entropy-weighted gradient (Kim 2018) averaged over the pixels, levels/pixel."""
    entropy = local_entropy(image, window)
    grad = sobel_magnitude(image.astype(np.float32)).astype(np.float64)
    h = entropy.astype(np.float64)
    mu, sigma = float(h.mean()), float(h.std())
    if sigma > 1e-9:
        w = np.exp(-((h - mu) ** 2) / (2.0 * sigma**2))
        w = (w - w.min()) / max(float(w.max() - w.min()), 1e-12)
    else:  # uniform entropy: every pixel weighs the same
        w = np.ones_like(h)
    pi = 2.0 / (1.0 + np.exp(-activation_a * h + activation_tau)) - 1.0
    mask = (h <= saturation_entropy).astype(np.float64)
    g = w * grad + pi * mask * w * float(grad.mean())  # Kim 2018: entropy-weighted g_i
    return float(g.mean())
