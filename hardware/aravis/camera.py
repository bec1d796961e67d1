"""GigE Vision cameras through Aravis: the ``aravis`` camera backend.

Where a frame's ``exposure_us`` / ``gain_db`` come from
    * chunk data (``metadata_source == "chunk"``) when the camera offers ChunkExposureTime and
      ChunkGain: the values the sensor used for that very frame;
    * otherwise (``"readback"``) the values read back from the camera right after writing them:
      - ``software`` trigger: settings queued by :meth:`AravisCamera.apply` are written and read
        back *before* TriggerSoftware, so they are exactly the settings of the triggered frame;
      - ``hardware`` / ``free-run``: a frame is attributed to the last settings whose write had
        completed before its exposure began (host reception time minus exposure time); a frame
        exposed while a write was in flight may be attributed to the older settings.

Disconnection: a control-channel timeout, a lost heartbeat ("control-lost") or a silent stream
on a camera that no longer answers raises :class:`CameraDisconnected`; the next grabs reopen the
camera by its address every ``reconnect_interval_s`` and carry on with the last settings.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from lightwell.controllers.types import CameraSettings
from lightwell.hardware.aravis.frames import AravisFrame, MetadataSource, buffer_to_array
from lightwell.hardware.aravis.gi_loader import glib_error_type, load_aravis
from lightwell.hardware.aravis.params import AravisParams
from lightwell.hardware.aravis.session import AravisSession, gvcp_probe
from lightwell.hardware.base import Camera, CameraDisconnected, CameraError, FrameTimeout

# Aravis DeviceError codes that mean "the link to the camera is gone" (arvdevice.h).
_LINK_ERROR_CODES = {2, 4, 5, 10}  # NOT_CONNECTED, TRANSFER_ERROR, TIMEOUT, NOT_CONTROLLER
_PROBE_S = 0.3  # GVCP answer time allowed when probing a lost camera before reopening it
_RELEASE_JOIN_S = 15.0  # close() waits this long for lost sessions' teardown threads


def _is_glib_error(exc: BaseException) -> bool:
    return isinstance(exc, glib_error_type())


def _is_link_error(exc: BaseException) -> bool:
    return (
        _is_glib_error(exc)
        and getattr(exc, "domain", "") == "arv-device-error-quark"
        and getattr(exc, "code", -1) in _LINK_ERROR_CODES
    )


class AravisCamera(Camera):
    """One GigE Vision camera opened by IPv4 address (see module docstring for metadata)."""

    def __init__(self, params: AravisParams) -> None:
        load_aravis()  # MissingDependency before anything else
        self.params = params
        self.camera_id = params.camera_id
        self._lock = threading.Lock()
        self._pending: CameraSettings | None = None
        self._desired: CameraSettings | None = None
        self._history: list[tuple[int, CameraSettings]] = []  # (write done, ns) for free-run
        self._sequence = 0
        self._closed = False
        self._next_attempt_s = 0.0
        self._last_error = ""
        self._releasing: list[threading.Thread] = []
        self.counters = dict.fromkeys(
            ("incomplete_frames", "stale_frames", "disconnects", "reconnects"), 0
        )
        if not gvcp_probe(str(params.ip), params.timeout_s):
            raise CameraError(
                f"{self._where()}: no GigE Vision device answers GVCP within "
                f"{params.timeout_s:g} s; check the address, cabling and subnet"
            )
        try:
            self._session: AravisSession | None = AravisSession(params, None)
        except Exception as exc:
            raise CameraError(f"{self._where()}: cannot open camera: {_describe(exc)}") from exc
        self._remember_applied(self._session.applied)

    # ----- Camera interface ----------------------------------------------------------------

    def apply(self, settings: CameraSettings) -> None:
        """Queue ``settings``; they are written before the next frame is triggered."""
        for name, value in (("exposure_us", settings.exposure_us), ("gain_db", settings.gain_db)):
            if not value == value or value in (float("inf"), float("-inf")):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if settings.exposure_us <= 0:
            raise ValueError(f"exposure_us must be positive, got {settings.exposure_us!r}")
        with self._lock:
            if settings == self._desired:  # the loop re-sends unchanged settings every frame:
                return  # no register writes for them (reconnecting re-applies the desired ones)
            self._pending = settings
            self._desired = settings

    def grab(self, timeout_s: float | None = None) -> AravisFrame:
        """The next complete frame; raises FrameTimeout, CameraDisconnected or CameraError."""
        if self._closed:
            raise CameraError(f"{self._where()}: camera is closed")
        deadline_s = time.monotonic() + (self.params.timeout_s if timeout_s is None else timeout_s)
        session = self._session or self._reconnect(deadline_s)
        try:
            return self._grab_from(session, deadline_s)
        except (FrameTimeout, CameraDisconnected):
            raise
        except Exception as exc:
            if _is_link_error(exc) or (_is_glib_error(exc) and not session.alive()):
                raise self._lose(f"camera stopped answering ({_describe(exc)})") from exc
            raise CameraError(f"{self._where()}: {_describe(exc)}") from exc

    def close(self) -> None:
        """Stop acquisition and release the camera; safe to call twice."""
        self._closed = True
        session, self._session = self._session, None
        if session is not None:
            session.close(stop_acquisition=not session.control_lost)
        for thread in self._releasing:
            thread.join(timeout=_RELEASE_JOIN_S)
        self._releasing = [t for t in self._releasing if t.is_alive()]

    # ----- extras --------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self._session is not None

    def feature_string(self, name: str) -> str:
        """A GenICam feature of the open camera as a string (e.g. ``ExposureAuto`` → ``Off``)."""
        if self._session is None:
            raise CameraDisconnected(f"{self._where()}: not connected")
        return self._session.feature_string(name)

    def stats(self) -> dict[str, Any]:
        """Transport counters: Aravis stream statistics plus this backend's own counters."""
        out: dict[str, Any] = dict(self.counters)
        if self._session is not None:
            out.update(self._session.stream_stats())
            out["packet_size"] = self._session.packet_size()
        return out

    # ----- internals -----------------------------------------------------------------------

    def _where(self) -> str:
        return f"camera {self.camera_id!r} at {self.params.ip}"

    def _take_pending(self) -> CameraSettings | None:
        with self._lock:
            pending, self._pending = self._pending, None
        return pending

    def _remember_applied(self, applied: CameraSettings) -> None:
        self._history = [*self._history[-3:], (time.time_ns(), applied)]

    def _grab_from(self, session: AravisSession, deadline_s: float) -> AravisFrame:
        pending = self._take_pending()
        if pending is not None:
            try:
                self._remember_applied(session.write_settings(pending))
            except Exception:
                with self._lock:  # not written: written before the next grab, unless replaced
                    self._pending = self._pending or pending
                raise
        software = self.params.trigger == "software"
        if software:
            self.counters["stale_frames"] += session.drain()
            triggered_ns = time.time_ns()
            session.trigger()
        incomplete = 0
        while True:
            buffer = session.pop(deadline_s)
            if buffer is None:
                return self._timed_out(session, incomplete)
            if buffer.get_status() != load_aravis().BufferStatus.SUCCESS:
                incomplete += 1
                self.counters["incomplete_frames"] += 1
                session.push(buffer)
                if software and time.monotonic() < deadline_s:
                    triggered_ns = time.time_ns()
                    session.trigger()
                continue
            if software and buffer.get_system_timestamp() < triggered_ns:
                self.counters["stale_frames"] += 1
                session.push(buffer)
                continue
            try:
                return self._to_frame(session, buffer, software)
            finally:
                session.push(buffer)

    def _timed_out(self, session: AravisSession, incomplete: int) -> AravisFrame:
        if not session.alive():
            raise self._lose("no frame and no answer on the control channel")
        detail = f"; {incomplete} incomplete frame(s) (lost packets)" if incomplete else ""
        mode: str = self.params.trigger
        if mode == "hardware":
            mode = f"hardware trigger on {self.params.trigger_source}"
        raise FrameTimeout(f"{self._where()}: no complete frame in time ({mode}){detail}")

    def _to_frame(self, session: AravisSession, buffer: Any, software: bool) -> AravisFrame:
        raw = buffer_to_array(buffer, self.params.pixel_format)
        received_ns = int(buffer.get_system_timestamp())
        settings, source = self._frame_settings(session, buffer, received_ns, software)
        self._sequence += 1
        return AravisFrame(
            camera_id=self.camera_id,
            raw=raw,
            exposure_us=settings.exposure_us,
            gain_db=settings.gain_db,
            timestamp_s=received_ns / 1e9,
            sequence=self._sequence,
            pixel_format=self.params.pixel_format,
            block_id=int(buffer.get_frame_id()),
            device_timestamp_ns=int(buffer.get_timestamp()),
            metadata_source=source,
        )

    def _frame_settings(
        self, session: AravisSession, buffer: Any, received_ns: int, software: bool
    ) -> tuple[CameraSettings, MetadataSource]:
        parser = session.chunk_parser
        if parser is not None:
            try:
                return (
                    CameraSettings(
                        float(parser.get_float_value(buffer, "ChunkExposureTime")),
                        float(parser.get_float_value(buffer, "ChunkGain")),
                    ),
                    "chunk",
                )
            except Exception:  # fall back to the read-back values
                pass
        if software:
            return session.applied, "readback"
        chosen = self._history[0][1]
        for done_ns, settings in self._history:
            if received_ns - settings.exposure_us * 1e3 >= done_ns:
                chosen = settings
        return chosen, "readback"

    def _lose(self, reason: str) -> CameraDisconnected:
        session, self._session = self._session, None
        if session is not None:
            self._releasing = [t for t in self._releasing if t.is_alive()]
            self._releasing.append(session.release_in_background())
        self.counters["disconnects"] += 1
        self._last_error = reason
        self._next_attempt_s = time.monotonic() + self.params.reconnect_interval_s
        return CameraDisconnected(
            f"{self._where()}: {reason}; will reopen it by address every "
            f"{self.params.reconnect_interval_s:g} s"
        )

    def _reconnect(self, deadline_s: float) -> AravisSession:
        """Reopen the camera, attempting every reconnect_interval_s until ``deadline_s``."""
        while True:
            now = time.monotonic()
            if self._next_attempt_s > deadline_s:
                raise CameraDisconnected(
                    f"{self._where()}: disconnected ({self._last_error}); next reopen attempt "
                    f"in {max(0.0, self._next_attempt_s - now):.1f} s"
                )
            if now < self._next_attempt_s:
                time.sleep(self._next_attempt_s - now)  # pacing of reopen attempts
            with self._lock:
                desired = self._desired
            if not gvcp_probe(str(self.params.ip), min(_PROBE_S, max(deadline_s - now, 0.01))):
                self._last_error = "no answer to a GVCP read"
                self._next_attempt_s = time.monotonic() + self.params.reconnect_interval_s
                continue
            try:
                session = AravisSession(self.params, desired or self._history[-1][1])
            except Exception as exc:  # any failure means "not back yet"
                self._last_error = f"reopen failed: {_describe(exc)}"
                self._next_attempt_s = time.monotonic() + self.params.reconnect_interval_s
                continue
            with self._lock:
                if self._pending == desired:
                    self._pending = None
            self._session = session
            self._history = []
            self._remember_applied(session.applied)
            self.counters["reconnects"] += 1
            return session


def _describe(exc: BaseException) -> str:
    message = getattr(exc, "message", None) or str(exc)
    return f"{type(exc).__name__}: {message}"
