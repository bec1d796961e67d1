"""One frame from every camera per cycle, without letting a slow or vanished camera hold up the
others, and which cameras are online.

Computed cameras (``blocking_io`` false: the simulator) are grabbed in the loop's thread, or side
by side on the grab threads when the clock is real (OpenCV releases the GIL: four simulated
cameras take the time of two on two cores; in virtual time each grab advances the shared clock,
so they take turns). Blocking ones (GigE) are grabbed all at once on their own threads. The loop
waits at most ``grab_timeout_s`` in all, and only for cameras that are online: a camera whose
driver blocks longer (a GigE camera that vanished blocks until its control channel times out)
is reported offline and left to finish on its thread, and an offline camera's grab (its
reconnection attempt) is only checked, never waited for, so the others keep their rate. An
offline computed camera is only probed briefly (``offline_probe_s``).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout

from lightwell.backend.loop.clock import Clock
from lightwell.hardware.base import Camera, Frame, HardwareError

EventFn = Callable[..., None]  # (level, kind, message, **data)


class Grabber:
    def __init__(self, cameras: Mapping[str, Camera], clock: Clock, grab_timeout_s: float,
                 event: EventFn, progress: Callable[[], None],
                 heartbeat: Callable[[], None]) -> None:
        self.cameras = dict(cameras)
        self.clock = clock
        self.grab_timeout_s = grab_timeout_s
        self.offline_probe_s = min(0.02, grab_timeout_s)
        self.online: dict[str, bool] = dict.fromkeys(self.cameras, True)
        self._event, self._progress, self._heartbeat = event, progress, heartbeat
        # a thread per camera, twice: a blocking grab left running never holds up a computed one
        self._pool = ThreadPoolExecutor(2 * len(self.cameras), thread_name_prefix="grab")
        self._pending: dict[str, Future[Frame]] = {}
        self._last_seq: dict[str, int] = {}

    def _online(self, cam_id: str) -> None:
        if not self.online[cam_id]:
            self.online[cam_id] = True
            self._event("info", "camera-online", f"{cam_id} is back", camera_id=cam_id)

    def offline(self, cam_id: str, why: str) -> None:
        if self.online[cam_id]:
            self.online[cam_id] = False
            self._event("error", "camera-offline", f"{cam_id}: {why}", camera_id=cam_id)

    def _timeout_s(self, cam_id: str) -> float:
        return self.grab_timeout_s if self.online[cam_id] else self.offline_probe_s

    def grab(self) -> tuple[dict[str, Frame], float]:
        """(frame per camera that delivered, seconds it took); then ``progress`` and
        ``heartbeat``."""
        start = time.perf_counter()
        inline = []
        for cam_id, cam in self.cameras.items():
            if not cam.blocking_io:
                inline.append((cam_id, cam))
            elif cam_id not in self._pending:
                self._pending[cam_id] = self._pool.submit(cam.grab, self.grab_timeout_s)
        frames: dict[str, Frame] = {}
        side_by_side = len(inline) > 1 and self.clock.real_time
        started = {cam_id: self._pool.submit(cam.grab, self._timeout_s(cam_id))
                   for cam_id, cam in inline} if side_by_side else {}
        for cam_id, cam in inline:
            try:
                frames[cam_id] = (started[cam_id].result() if side_by_side
                                  else cam.grab(self._timeout_s(cam_id)))
            except HardwareError as exc:
                self.offline(cam_id, str(exc))
                continue
            self._online(cam_id)
        deadline = start + self.grab_timeout_s + 0.05
        for cam_id, future in list(self._pending.items()):
            wait_s = max(0.0, deadline - time.perf_counter()) if self.online[cam_id] else 0.0
            try:
                frame = future.result(timeout=wait_s)
            except FutureTimeout:
                self.offline(cam_id, f"no frame within {self.grab_timeout_s} s")
                continue
            except HardwareError as exc:
                del self._pending[cam_id]
                self.offline(cam_id, str(exc))
                continue
            del self._pending[cam_id]
            frames[cam_id] = frame
            self._online(cam_id)
        self._progress()
        self._heartbeat()
        return frames, time.perf_counter() - start

    def missed(self, frames: Mapping[str, Frame]) -> int:
        """Frames skipped since the last cycle (the largest sequence gap of any camera)."""
        missed = 0
        for cam_id, frame in frames.items():
            last = self._last_seq.get(cam_id)
            if last is not None and frame.sequence > last + 1:
                missed = max(missed, frame.sequence - last - 1)
            self._last_seq[cam_id] = frame.sequence
        return missed

    def release(self, cam_id: str, wait_s: float) -> None:
        """Hand a camera over (a calibration or scene capture grabs it itself): the loop's grab
        in flight is let finish (up to ``wait_s``), and the sequence check starts afresh."""
        pending = self._pending.pop(cam_id, None)
        if pending is not None:
            with contextlib.suppress(FutureTimeout, HardwareError):
                pending.result(timeout=wait_s)
        self._last_seq.pop(cam_id, None)

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
