"""Turning an Aravis buffer into a Lightwell :class:`~hardware.base.Frame`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from lightwell.hardware.base import CameraError, Frame

MetadataSource = Literal["chunk", "readback"]


@dataclass
class AravisFrame(Frame):
    """A frame with the GigE Vision details a controller does not need but tests and logs do.

    ``block_id`` is the GVSP block id (16-bit, restarts after a reconnect);
    ``device_timestamp_ns`` the camera's own timestamp; ``metadata_source`` says whether
    ``exposure_us``/``gain_db`` came from the frame's chunk data or were read back from the
    camera right before the frame was triggered.
    """

    block_id: int = 0
    device_timestamp_ns: int = 0
    metadata_source: MetadataSource = "readback"


def pfnc_bits_per_pixel(pixel_format: int) -> int:
    """Bits per pixel of a GenICam PFNC pixel format code (bits 16..23)."""
    return (int(pixel_format) >> 16) & 0xFF


def buffer_to_array(buffer: Any, pixel_format_name: str) -> np.ndarray:
    """Copy the image of a complete Aravis buffer into a (height, width) array.

    8-bit formats give ``uint8``, 16-bit (unpacked 10/12/16-bit) formats ``uint16``; packed and
    multi-channel formats are refused with :class:`CameraError`.
    """
    width = int(buffer.get_image_width())
    height = int(buffer.get_image_height())
    bits = pfnc_bits_per_pixel(buffer.get_image_pixel_format())
    dtype: type[np.generic]
    if bits == 8:
        dtype = np.uint8
    elif bits == 16:
        dtype = np.uint16
    else:
        raise CameraError(
            f"pixel format {pixel_format_name} has {bits} bits per pixel; only 8 or 16-bit "
            "single-channel formats (e.g. BayerRG8, BayerRG12, BayerRG16) are supported"
        )
    data = buffer.get_data()
    expected = width * height * (bits // 8)
    if len(data) < expected:
        raise CameraError(
            f"buffer holds {len(data)} bytes, a {width}x{height} image needs {expected}"
        )
    return np.frombuffer(data, dtype=dtype, count=width * height).reshape(height, width).copy()
