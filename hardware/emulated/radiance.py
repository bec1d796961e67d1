"""Scene irradiance estimated from one real exposure of a stack, clipped values filled in.

For a source image I_j exposed for t_j, the inverse response gives ln E = G(I_j) − ln t_j
(seed 001, Eq. 3): the first half of the synthesis of Eq. 4. A clipped value carries no
information (Section IV-B: "the overexposed pixels cannot be recovered"), so where I_j is outside
the calibration's reliable range the value is taken from the *nearest* image of the stack in
which it is inside, searching darker images for a saturated value and brighter ones for a value
at the floor. Each pixel and channel is searched on its own; a value that is clipped in every
image of its direction keeps I_j. The choice of source per value depends only on j, so it is
made once per source image, and the source's whole ln E map is cached (least recently used
maps dropped beyond ``cache_bytes``); windows are views of it.

Exposure values here are the stack's: seconds (gain 0). The nearest source of an exposure value
e is the image with the least |ln t_j − ln e|; at an exact tie the longer exposure is taken.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from lightwell.controllers.crf import N_LEVELS, ResponseCurve
from lightwell.hardware.emulated.stack import BracketStack

CACHE_BYTES = 512 * 2**20


class StackRadiance:
    """ln E of any window of the stack, from any of its images as the source."""

    def __init__(self, stack: BracketStack, curve: ResponseCurve, *,
                 usable_min: int = 24, usable_max: int = 245,
                 cache_bytes: int = CACHE_BYTES) -> None:
        if curve.n_channels == 1:
            curve = ResponseCurve(np.tile(curve.log_g, (3, 1)), ("b", "g", "r"))
        if curve.n_channels != 3:
            raise ValueError(f"the stack is BGR: the response needs 1 or 3 channels, "
                             f"got {curve.n_channels}")
        if not 0 <= usable_min < usable_max <= N_LEVELS - 1:
            raise ValueError(f"need 0 <= usable_min < usable_max <= 255, got "
                             f"{usable_min}, {usable_max}")
        self.stack = stack
        self.curve = curve
        self.usable_min = usable_min
        self.usable_max = usable_max
        self.levels = np.stack(stack.images)  # (n, H, W, 3) uint8, longest exposure first
        self.log_t = stack.log_times
        self._sources: dict[int, np.ndarray] = {}
        self._maps: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_maps = max(1, cache_bytes // max(1, self.levels[0].size * 8))

    def __len__(self) -> int:
        return int(self.levels.shape[0])

    def nearest(self, log_e: float) -> int:
        """Index of the source image nearest to exposure value e (ln e given), ties: longer."""
        return int(np.argmin(np.abs(self.log_t - float(log_e))))  # argmin keeps the first

    def source_map(self, j: int) -> np.ndarray:
        """uint8 (H, W, 3): which image each value's ln E is read from when j is the source."""
        if not 0 <= j < len(self):
            raise IndexError(f"source {j} outside the stack's {len(self)} images")
        cached = self._sources.get(j)
        if cached is not None:
            return cached
        lv = self.levels
        src = np.full(lv.shape[1:], j, dtype=np.uint8)
        lo, hi = self.usable_min, self.usable_max
        # saturated in j: the nearest darker image (higher index) where it is in range
        pending = lv[j] > hi
        for k in range(j + 1, len(self)):
            if not pending.any():
                break
            found = pending & (lv[k] >= lo) & (lv[k] <= hi)
            src[found] = k
            pending &= ~found
        # at the floor in j: the nearest brighter image (lower index) where it is in range
        pending = lv[j] < lo
        for k in range(j - 1, -1, -1):
            if not pending.any():
                break
            found = pending & (lv[k] >= lo) & (lv[k] <= hi)
            src[found] = k
            pending &= ~found
        src.setflags(write=False)
        self._sources[j] = src
        return src

    def log_irradiance(self, j: int, rows: slice = slice(None),
                       cols: slice = slice(None)) -> np.ndarray:
        """float64 (h, w, 3): ln E = G(I_k) − ln t_k per value of the window (seed 001, Eq. 3),
        k = :meth:`source_map` (j itself wherever I_j is usable). A read-only view."""
        full = self._maps.get(j)
        if full is None:
            full = self._log_irradiance_map(j)
            self._maps[j] = full
            while len(self._maps) > self._cache_maps:
                self._maps.popitem(last=False)
        else:
            self._maps.move_to_end(j)
        return full[rows, cols]

    def _log_irradiance_map(self, j: int) -> np.ndarray:
        src = self.source_map(j).astype(np.intp)
        values = np.take_along_axis(self.levels, src[None], axis=0)[0]
        out = np.empty(values.shape, dtype=np.float64)
        for c in range(3):
            out[..., c] = self.curve.log_g[c][values[..., c]] - self.log_t[src[..., c]]
        out.setflags(write=False)
        return out
