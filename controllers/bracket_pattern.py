"""Bracketing patterns and the identification of a frame's level from its own settings.

Seed 001, Section IV-D / Fig. 4: a standard (S) frame is published, underexposed (U) and
overexposed (O) frames only explore the scene; e_std = μ·e_ue and e_oe = μ·e_std. Pattern 4 is
[S, U, S, O] (15 Hz output and control at 30 Hz capture), pattern 6 is [S, S, U, S, S, O] (20 Hz
output, 10 Hz control); any string of S, U and O with at least one S and one other level works.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

PRESETS = {"4": "SUSO", "6": "SSUSSO"}
LEVELS = ("U", "S", "O")


def parse_pattern(pattern: str) -> str:
    """Normalise a preset name ("4", "6") or a string of S/U/O; ValueError otherwise."""
    text = PRESETS.get(pattern, pattern).upper()
    if not text or set(text) - set(LEVELS):
        raise ValueError(f"pattern must be '4', '6' or a string of S, U and O, got {pattern!r}")
    if "S" not in text or not set(text) & {"U", "O"}:
        raise ValueError(f"pattern {pattern!r} needs at least one S and one U or O frame")
    return text


def level_exposure(level: str, e_std: float, mu: float) -> float:
    """The exposure value of a level around the standard one (Section IV-D)."""
    return {"U": e_std / mu, "S": e_std, "O": e_std * mu}[level]


def rates_hz(pattern: str, capture_hz: float) -> tuple[float, float]:
    """(output, control) frequencies of a pattern at a capture rate (Fig. 4)."""
    p = parse_pattern(pattern)
    return capture_hz * p.count("S") / len(p), capture_hz * (len(p) - p.count("S")) / len(p)


@dataclass
class _Command:
    index: int
    level: str
    exposure_value_us: float
    tag: int = 0


class LevelTracker:
    """Remembers recent commands so that a frame's level follows from the settings it reports.

    Settings reach the sensor some frames after they are sent, and frames arrive in the order
    their commands were sent, so an arriving frame belongs to the *first* command after the last
    matched one whose exposure value equals the frame's metadata. That keeps levels apart even
    when two of them coincide (an O frame clamped to the exposure cap where the previous S frame
    was). A frame matching no command (the frames exposed before the first command took effect)
    is classified by its ratio to the current standard exposure.

    Each command may carry a ``tag`` (bracketing: which standard exposure it was issued for);
    after :meth:`identify`, ``last_tag`` is the matched command's tag (None when unmatched).
    """

    def __init__(self, history: int = 32, tolerance: float = 0.02) -> None:
        self._commands: deque[_Command] = deque(maxlen=history)
        self._next_index = 0
        self._last_matched = -1
        self.tolerance = tolerance
        self.last_tag: int | None = None

    def commanded(self, level: str, exposure_value_us: float, tag: int = 0) -> None:
        self._commands.append(_Command(self._next_index, level, exposure_value_us, tag))
        self._next_index += 1

    def identify(self, exposure_value_us: float, e_std: float, mu: float) -> tuple[str, bool]:
        """(level, matched) for a frame exposed at ``exposure_value_us``."""
        log_e = math.log(exposure_value_us)
        for c in self._commands:
            if c.index > self._last_matched and abs(
                log_e - math.log(c.exposure_value_us)
            ) <= self.tolerance:
                self._last_matched = c.index
                self.last_tag = c.tag
                return c.level, True
        self.last_tag = None
        nearest = min(
            LEVELS, key=lambda lv: abs(log_e - math.log(level_exposure(lv, e_std, mu)))
        )
        return nearest, False
