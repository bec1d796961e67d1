"""Host Aravis' GigE Vision fake camera (``ArvGvFakeCamera``) with Lightwell's GenICam XML.

The fake camera is a real GigE Vision peer: it answers GVCP on UDP port 3956 of one IPv4 address
and streams GVSP to whoever takes control. Only use it inside a private network namespace
(``unshare -n``), because it also listens for discovery broadcasts.

Run it as a process (one fake camera per address)::

    python -m lightwell.hardware.aravis.fake --ip 127.0.0.2 [--xml path] [--serial LW0002]

It prints one JSON line ``{"ready": true, ...}`` on stdout once it serves, then runs until
SIGTERM/SIGINT, until stdin closes (with ``--exit-on-stdin-eof``) or until ``--max-lifetime-s``.
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from lightwell.hardware.aravis.gi_loader import load_aravis

DEFAULT_XML = Path(__file__).with_name("fake_camera.xml")
SENSOR_WIDTH = 3208
SENSOR_HEIGHT = 2200

# ArvFakeCamera's fixed register map (arvfakecamera.h), mirrored by fake_camera.xml.
REG_WIDTH = 0x100
REG_HEIGHT = 0x104
REG_GAIN_RAW = 0x110
REG_GAIN_AUTO = 0x114
REG_SENSOR_HEIGHT = 0x118
REG_SENSOR_WIDTH = 0x11C
REG_EXPOSURE_TIME_US = 0x120
REG_PIXEL_FORMAT = 0x128
REG_EXPOSURE_AUTO = 0x140  # scratch register, see fake_camera.xml
AUTO_CONTINUOUS_GAIN = 2  # GainAuto encoding of the fake camera
AUTO_CONTINUOUS_EXPOSURE = 2  # ExposureAuto encoding in fake_camera.xml
PIXEL_FORMAT_BAYER_RG8 = 0x01080009


class FakeGigECamera:
    """One ``ArvGvFakeCamera`` serving on ``ip`` with a 3208×2200 sensor.

    It powers up like many real cameras: full-sensor region, BayerRG8, and ExposureAuto/GainAuto
    *on* (Continuous) so that a backend has to switch them off.
    """

    def __init__(
        self,
        ip: str,
        xml_path: Path = DEFAULT_XML,
        serial: str = "LW0001",
        sensor_width: int = SENSOR_WIDTH,
        sensor_height: int = SENSOR_HEIGHT,
    ) -> None:
        ipaddress.IPv4Address(ip)
        if not xml_path.is_file():
            raise FileNotFoundError(f"GenICam XML not found: {xml_path}")
        aravis = load_aravis()
        self.ip = ip
        self.serial = serial
        self._gv = aravis.GvFakeCamera.new_full(ip, serial, str(xml_path))
        if self._gv is None or not self._gv.is_running():
            raise RuntimeError(f"Aravis fake camera could not serve on {ip} (address not local?)")
        fake = self._gv.get_fake_camera()
        for address, value in (
            (REG_SENSOR_WIDTH, sensor_width),
            (REG_SENSOR_HEIGHT, sensor_height),
            (REG_WIDTH, sensor_width),
            (REG_HEIGHT, sensor_height),
            (REG_PIXEL_FORMAT, PIXEL_FORMAT_BAYER_RG8),
            (REG_GAIN_AUTO, AUTO_CONTINUOUS_GAIN),
            (REG_EXPOSURE_AUTO, AUTO_CONTINUOUS_EXPOSURE),
        ):
            fake.write_register(address, value)

    def register(self, address: int) -> int:
        ok, value = self._gv.get_fake_camera().read_register(address)
        if not ok:
            raise RuntimeError(f"cannot read fake camera register 0x{address:x}")
        return int(value)

    def describe(self) -> dict[str, Any]:
        return {
            "ip": self.ip,
            "serial": self.serial,
            "width": self.register(REG_WIDTH),
            "height": self.register(REG_HEIGHT),
        }

    def close(self) -> None:
        """Stop serving (the GObject's dispose joins the camera thread)."""
        gv, self._gv = self._gv, None
        if gv is not None:
            gv.run_dispose()


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ip", required=True, help="IPv4 address to serve on (must be local)")
    parser.add_argument("--xml", type=Path, default=DEFAULT_XML, help="GenICam XML file")
    parser.add_argument("--serial", default="LW0001", help="serial number (< 16 characters)")
    parser.add_argument("--width", type=int, default=SENSOR_WIDTH)
    parser.add_argument("--height", type=int, default=SENSOR_HEIGHT)
    parser.add_argument("--max-lifetime-s", type=float, default=600.0)
    parser.add_argument("--exit-on-stdin-eof", action="store_true")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    camera = FakeGigECamera(args.ip, args.xml, args.serial, args.width, args.height)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    if args.exit_on_stdin_eof:

        def stop_at_eof() -> None:
            sys.stdin.read()
            stop.set()

        threading.Thread(target=stop_at_eof, daemon=True).start()
    print(json.dumps({"ready": True, **camera.describe()}), flush=True)
    stop.wait(args.max_lifetime_s)
    camera.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
