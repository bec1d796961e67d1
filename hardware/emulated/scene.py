"""The emulated scene over time: light switches scale the radiance, pans move the windows.

Each camera sees a window of the stack image (cameras side by side on a grid, each window of its
output's aspect ratio), cropped and resized to its resolution. A :class:`~hardware.sim.events.Pan`
moves every window by the same fraction of the stack image (the robot turning), held inside the
image at its edges. A :class:`~hardware.sim.events.LightSwitch` multiplies the radiance E by its
factor; since the image depends on e·E only (seed 001, Eq. 2), the camera renders exposure value
e·factor of the static stack.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from lightwell.hardware.sim.events import Event, LightSwitch, Pan


class EmulatedScene:
    """Light-switch factor and pan offset of a static stack at any time."""

    def __init__(self, events: Sequence[Event] = ()) -> None:
        self.switches: list[LightSwitch] = []
        self.pans: list[Pan] = []
        for ev in events:
            if isinstance(ev, LightSwitch):
                self.switches.append(ev)
            elif isinstance(ev, Pan):
                self.pans.append(ev)
            else:
                raise ValueError(f"an emulated scene takes light_switch and pan events, got "
                                 f"{ev.kind!r} at {ev.at_s} s")

    def radiance_factor(self, t_s: float) -> float:
        """Product of the factors of every light switch at or before ``t_s``."""
        factor = 1.0
        for ev in self.switches:
            if ev.at_s <= t_s:
                factor *= ev.factor
        return factor

    def pan_offset(self, t_s: float) -> tuple[float, float]:
        """(dx, dy) of the view at ``t_s``, fractions of the stack image's width and height."""
        dx = dy = 0.0
        for ev in self.pans:
            ox, oy = ev.offset_at(t_s)
            dx, dy = dx + ox, dy + oy
        return dx, dy


@dataclass(frozen=True)
class Window:
    """A camera's crop of the stack image before any pan: centre and size in stack pixels."""

    centre_x: float
    centre_y: float
    width: int
    height: int

    def slices(self, offset: tuple[float, float], image_hw: tuple[int, int]
               ) -> tuple[slice, slice]:
        """(rows, cols) of the window moved by ``offset`` (fractions of the image), kept inside."""
        img_h, img_w = image_hw
        left = self.centre_x - self.width / 2.0 + offset[0] * img_w
        top = self.centre_y - self.height / 2.0 + offset[1] * img_h
        x0 = min(max(round(left), 0), img_w - self.width)
        y0 = min(max(round(top), 0), img_h - self.height)
        return slice(y0, y0 + self.height), slice(x0, x0 + self.width)


def layout_windows(image_hw: tuple[int, int], count: int, aspect: float,
                   scale: float = 0.75) -> list[Window]:
    """``count`` windows of width/height ``aspect`` side by side on the grid (columns × rows)
    that gives the largest windows (at a tie, the one with more columns); each ``scale`` times
    the largest fitting its cell and centred in it. Cameras fill the grid row by row."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if not (aspect > 0 and math.isfinite(aspect)):
        raise ValueError(f"aspect must be positive, got {aspect!r}")
    if not 0 < scale <= 1:
        raise ValueError(f"scale must be in (0, 1], got {scale!r}")
    img_h, img_w = image_hw
    best: tuple[float, int, int] | None = None
    for cols in range(1, count + 1):
        rows = math.ceil(count / cols)
        width = min(img_w / cols, img_h / rows * aspect)
        if best is None or width >= best[0] - 1e-9:  # at a tie, more columns
            best = (width, cols, rows)
    assert best is not None
    width_f, cols, rows = best
    width = max(2, math.floor(width_f * scale))
    height = max(2, min(round(width / aspect), img_h))
    width = min(width, img_w)
    cell_w, cell_h = img_w / cols, img_h / rows
    return [Window((i % cols + 0.5) * cell_w, (i // cols + 0.5) * cell_h, width, height)
            for i in range(count)]
