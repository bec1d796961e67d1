"""A camera backend that replays recorded raw frames: the loop's own cost without a renderer.

:class:`ReplayCamera` hands out the frames it was given in turn, as a driver hands out its
buffers (the same arrays, no copy), stamped on a virtual :class:`~hardware.sim.clock.SimClock`
at its frame rate; settings requested with :meth:`apply` are reported by the next frame, as a
camera reads them back, though the pixels do not change with them. It computes nothing, so a
loop cycle over replay cameras costs what the loop costs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lightwell.controllers.types import CameraSettings
from lightwell.hardware.base import Camera, CameraError, Frame
from lightwell.hardware.sim.clock import SimClock


class ReplayCamera(Camera):
    blocking_io = False  # nothing to wait for: grabbed in the loop's thread

    def __init__(self, camera_id: str, frames: Sequence[np.ndarray], clock: SimClock,
                 fps: float = 30.0, pixel_format: str = "BayerRG8") -> None:
        if not frames:
            raise ValueError("frames: a replay camera needs at least one frame")
        shapes = {f.shape for f in frames}
        if len(shapes) != 1:
            raise ValueError(f"frames: all frames must have one shape, got {sorted(shapes)}")
        if fps <= 0:
            raise ValueError(f"fps: must be > 0, got {fps}")
        self.camera_id = camera_id
        self.frames = list(frames)
        self.clock = clock
        self.fps = fps
        self.pixel_format = pixel_format
        self.settings = CameraSettings(1000.0, 0.0)
        self._index = -1
        self._closed = False

    def apply(self, settings: CameraSettings) -> None:
        self.settings = settings

    def grab(self, timeout_s: float = 1.0) -> Frame:
        if self._closed:
            raise CameraError(f"{self.camera_id}: grab() on a closed camera")
        self._index += 1
        t_s = self.clock.start_s + self._index / self.fps
        self.clock.advance_to(t_s)
        return Frame(camera_id=self.camera_id, raw=self.frames[self._index % len(self.frames)],
                     exposure_us=self.settings.exposure_us, gain_db=self.settings.gain_db,
                     timestamp_s=t_s, sequence=self._index, pixel_format=self.pixel_format)

    def close(self) -> None:
        self._closed = True
