"""One open connection to a GigE Vision camera: device, ArvCamera, stream and its buffers.

A session is opened by address only (``ArvGvDevice`` with the camera's IPv4 address, no
discovery broadcast), configured for Lightwell (auto exposure/gain off, pixel format, packet size,
trigger mode, chunk data where offered) and thrown away whole when the camera is lost.
Methods raise ``GLib.Error`` from Aravis; :mod:`lightwell.hardware.aravis.camera` translates them.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import threading
import time
from typing import Any

from lightwell.controllers.types import CameraSettings
from lightwell.hardware.aravis.gi_loader import load_aravis, load_gio
from lightwell.hardware.aravis.params import AravisParams
from lightwell.hardware.base import CameraError

GVBS_HEARTBEAT_TIMEOUT = 0x0938  # bootstrap register every GigE Vision device answers
GVCP_PORT = 3956


def gvcp_probe(ip: str, timeout_s: float) -> bool:
    """Whether a GigE Vision device answers one unicast GVCP READREG at ``ip`` in time.

    A cheap check before Aravis' own open (which waits 5 × 500 ms for an absent camera).
    """
    request_id = 0x4C57
    # GVCP header: key 0x42, flags (ack required), READREG_CMD 0x0080, length 4, request id
    packet = struct.pack(">BBHHHI", 0x42, 0x01, 0x0080, 4, request_id, GVBS_HEARTBEAT_TIMEOUT)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(max(timeout_s, 0.001))
        try:
            sock.sendto(packet, (ip, GVCP_PORT))
            while True:
                reply = sock.recv(64)
                if len(reply) >= 8 and struct.unpack(">HHHH", reply[:8])[1:4:2] == (
                    0x0081,
                    request_id,
                ):
                    return True
        except OSError:  # timeout, unreachable
            return False


def route_source_ip(ip: str) -> str:
    """The local address the kernel would use to reach ``ip`` (connect() on UDP sends nothing)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.connect((ip, GVCP_PORT))
        return str(probe.getsockname()[0])


class AravisSession:
    """Device, camera and stream of one connection; ``close()`` releases them."""

    def __init__(self, params: AravisParams, settings: CameraSettings | None) -> None:
        self.params = params
        self.control_lost = False
        self.chunk_parser: Any = None
        self._aravis = load_aravis()
        self._device: Any = None
        self._camera: Any = None
        self._stream: Any = None
        self._lost_handler = 0
        try:
            self._open(settings)
        except BaseException:
            self.close(stop_acquisition=False)
            raise

    # ----- opening -------------------------------------------------------------------------

    def _open(self, settings: CameraSettings | None) -> None:
        aravis, gio, p = self._aravis, load_gio(), self.params
        interface_ip = str(p.interface_ip) if p.interface_ip else route_source_ip(str(p.ip))
        self._device = aravis.GvDevice.new(
            gio.InetAddress.new_from_string(interface_ip),
            gio.InetAddress.new_from_string(str(p.ip)),
        )
        self._lost_handler = self._device.connect("control-lost", self._on_control_lost)
        self._camera = aravis.Camera.new_with_device(self._device)
        cam = self._camera
        cam.stop_acquisition()
        self._auto_off()
        self._set_pixel_format(p.pixel_format)
        if p.packet_size is not None:
            cam.gv_set_packet_size_adjustment(aravis.GvPacketSizeAdjustment.NEVER)
            cam.gv_set_packet_size(p.packet_size)
            if cam.gv_get_packet_size() != p.packet_size:
                raise CameraError(
                    f"camera at {p.ip} refused packet size {p.packet_size} B "
                    f"(it reports {cam.gv_get_packet_size()} B)"
                )
        self._set_trigger()
        self.exposure_bounds_us = tuple(cam.get_exposure_time_bounds())
        self.gain_bounds_db = tuple(cam.get_gain_bounds())
        self.applied = self.write_settings(settings) if settings else self.read_settings()
        self._enable_chunks()
        self._stream = cam.create_stream(None, None)
        if self._stream is None:
            raise CameraError(f"camera at {p.ip}: Aravis could not create a stream")
        self._stream.set_property("packet-resend", aravis.GvStreamPacketResend.ALWAYS)
        payload = cam.get_payload()
        for _ in range(p.n_buffers):
            self._stream.push_buffer(aravis.Buffer.new_allocate(payload))
        cam.set_acquisition_mode(aravis.AcquisitionMode.CONTINUOUS)
        cam.start_acquisition()

    def _auto_off(self) -> None:
        cam, off = self._camera, self._aravis.Auto.OFF
        if cam.is_exposure_auto_available():
            cam.set_exposure_time_auto(off)
            if cam.get_exposure_time_auto() != off:
                raise CameraError(f"camera at {self.params.ip} keeps ExposureAuto on")
        if cam.is_gain_auto_available():
            cam.set_gain_auto(off)
            if cam.get_gain_auto() != off:
                raise CameraError(f"camera at {self.params.ip} keeps GainAuto on")

    def _set_pixel_format(self, name: str) -> None:
        available = list(self._camera.dup_available_pixel_formats_as_strings() or [])
        if name not in available:
            raise CameraError(
                f"camera at {self.params.ip} has no pixel format {name!r}; it offers {available}"
            )
        self._camera.set_pixel_format_from_string(name)

    def _set_trigger(self) -> None:
        cam, mode = self._camera, self.params.trigger
        if mode == "software":
            if not cam.is_software_trigger_supported():
                raise CameraError(f"camera at {self.params.ip} has no software trigger")
            cam.set_trigger("Software")
        elif mode == "hardware":
            cam.set_trigger(self.params.trigger_source)
        else:
            cam.clear_triggers()

    def _enable_chunks(self) -> None:
        """Ask for ExposureTime and Gain chunks when the camera offers them (SFNC names)."""
        cam = self._camera
        if not self.params.use_chunks or not cam.are_chunks_available():
            return
        device = cam.get_device()
        if not all(device.get_feature(f) for f in ("ChunkExposureTime", "ChunkGain")):
            return
        cam.set_chunks("ExposureTime,Gain")
        self.chunk_parser = cam.create_chunk_parser()

    def _on_control_lost(self, *_: Any) -> None:
        self.control_lost = True

    # ----- settings ------------------------------------------------------------------------

    def write_settings(self, settings: CameraSettings) -> CameraSettings:
        """Write exposure (µs) and gain (dB), clamped to the camera's bounds, and read back."""
        cam = self._camera
        lo_us, hi_us = self.exposure_bounds_us
        lo_db, hi_db = self.gain_bounds_db
        cam.set_exposure_time(min(max(float(settings.exposure_us), lo_us), hi_us))
        cam.set_gain(min(max(float(settings.gain_db), lo_db), hi_db))
        self.applied = self.read_settings()
        return self.applied

    def read_settings(self) -> CameraSettings:
        cam = self._camera
        return CameraSettings(float(cam.get_exposure_time()), float(cam.get_gain()))

    # ----- frames --------------------------------------------------------------------------

    def trigger(self) -> None:
        self._camera.software_trigger()

    def pop(self, deadline_s: float) -> Any:
        """The next buffer of any status, or ``None`` when ``deadline_s`` (monotonic) passes."""
        remaining_us = int(max(0.0, deadline_s - time.monotonic()) * 1e6)
        return self._stream.timeout_pop_buffer(max(remaining_us, 1))

    def push(self, buffer: Any) -> None:
        self._stream.push_buffer(buffer)

    def drain(self) -> int:
        """Requeue buffers that arrived before now (stale); return how many."""
        n = 0
        while (buffer := self._stream.try_pop_buffer()) is not None:
            self._stream.push_buffer(buffer)
            n += 1
        return n

    def alive(self) -> bool:
        """Whether the camera still answers a register read on the control channel."""
        if self.control_lost:
            return False
        try:
            self._device.read_register(GVBS_HEARTBEAT_TIMEOUT)
        except Exception:
            return False
        return True

    def stream_stats(self) -> dict[str, int]:
        stream = self._stream
        if stream is None:
            return {}
        n_infos = stream.get_n_infos()
        return {stream.get_info_name(i): int(stream.get_info_uint64(i)) for i in range(n_infos)}

    def feature_string(self, name: str) -> str:
        return str(self._camera.get_string(name))

    def packet_size(self) -> int:
        return int(self._camera.gv_get_packet_size())

    # ----- closing -------------------------------------------------------------------------

    def release_in_background(self) -> threading.Thread:
        """Drop the Aravis objects of a lost camera in a thread: Aravis' teardown of a device
        that no longer answers (heartbeat thread, leaving control) blocks for seconds."""
        thread = threading.Thread(
            target=self.close, args=(False,), name=f"aravis-release-{self.params.ip}", daemon=True
        )
        thread.start()
        return thread

    def close(self, stop_acquisition: bool = True) -> None:
        """Stop acquisition (if the camera still answers) and drop every Aravis object."""
        if stop_acquisition and self._camera is not None:
            with contextlib.suppress(Exception):  # the camera may already be gone
                self._camera.stop_acquisition()
        if self._device is not None and self._lost_handler:
            self._device.disconnect(self._lost_handler)
            self._lost_handler = 0
        self.chunk_parser = None
        self._stream = None
        self._camera = None
        self._device = None
