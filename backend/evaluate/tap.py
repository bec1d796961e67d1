"""A camera wrapper for evaluation runs: references computed when each frame is grabbed.

The reference must see the scene state the frame was exposed in — including the light's output,
which the controller changes right after the grab — so it is computed inside ``grab``, at a
reduced rate: every ``every_s`` of scene time and at the first frame at or after each event. A
full search runs at each event and every ``full_every_s``; in between the finder starts from
its last references (and keeps them while the scene renders unchanged).
The loop sees an ordinary :class:`~hardware.base.Camera`; the controller never sees a reference.
"""

from __future__ import annotations

from collections.abc import Sequence

from lightwell.backend.evaluate.reference import Reference, ReferenceCamera, ReferenceFinder
from lightwell.controllers.types import CameraSettings
from lightwell.hardware.base import Camera, Frame

_EPS_S = 1e-9


class ReferenceTap(Camera):
    """``inner`` as seen by the loop, recording references and the latest frame."""

    def __init__(self, inner: Camera, finder: ReferenceFinder, *, every_s: float = 0.1,
                 full_every_s: float = 1.0, event_times_s: Sequence[float] = ()) -> None:
        if every_s <= 0 or full_every_s <= 0:
            raise ValueError(f"every_s and full_every_s must be > 0, got {every_s}, "
                             f"{full_every_s}")
        self.inner = inner
        self.camera_id = inner.camera_id
        self.blocking_io = inner.blocking_io  # type: ignore[misc]
        self.finder = finder
        self.every_s = every_s
        self.full_every_s = full_every_s
        self.events_s = sorted(event_times_s)
        self.references: list[Reference] = []
        self.last_frame: Frame | None = None
        self._cam: ReferenceCamera = inner  # type: ignore[assignment]
        self._t0_s = self._cam.frame_time_s(0)
        self._last_s: float | None = None
        self._last_full_s: float | None = None

    def _event_since(self, last_s: float, scene_s: float) -> bool:
        return any(last_s + _EPS_S < e <= scene_s + _EPS_S for e in self.events_s)

    def _due(self, scene_s: float) -> bool:
        last = self._last_s
        if last is None or scene_s - last >= self.every_s - _EPS_S:
            return True
        return self._event_since(last, scene_s)

    def _full(self, scene_s: float) -> bool:
        last = self._last_full_s
        return (last is None or scene_s - last >= self.full_every_s - _EPS_S
                or self._event_since(last, scene_s))

    def apply(self, settings: CameraSettings) -> None:
        self.inner.apply(settings)

    def grab(self, timeout_s: float = 1.0) -> Frame:
        frame = self.inner.grab(timeout_s)
        scene_s = self._cam.frame_time_s(frame.sequence) - self._t0_s
        if self._due(scene_s):
            full = self._full(scene_s)
            self.references.append(
                self.finder.find(frame.sequence, frame.timestamp_s, warm=not full))
            self._last_s = scene_s
            if full:
                self._last_full_s = scene_s
        self.last_frame = frame
        return frame

    def close(self) -> None:
        self.inner.close()
