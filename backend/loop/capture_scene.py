"""Scene capture: a radiance map of what one real camera sees, for ``lightwell evaluate``.

``capture_scene`` brackets the camera across the whole exposure range its limits allow
(:class:`~lightwell.controllers.exposure.ExposureLimits`: from exposure_min_us at gain_min_db up
to exposure_max_us at gain_max_db, time first, then gain; ``step_stops`` apart, 1 stop by
default, both ends included), each frame taken once its own metadata shows the requested
settings. Every frame is demosaiced (its Bayer pattern from the pixel format, 12/16-bit data
scaled from its true full scale to 8 bits, the domain the response curve is tabulated in) and the
stack merged into relative radiance with Debevec & Malik's weighted average (P. Debevec and
J. Malik, "Recovering High Dynamic Range Radiance Maps from Photographs", SIGGRAPH 1997, Eq. 6;
``cv2.createMergeDebevec``), ln E = Σ w(Z)(G(Z) − ln e) / Σ w(Z), with the triangle ("hat")
weight w, which is zero at levels 0 and 255: frames clipped at either end carry no weight. The
hat is cut to the levels where the response is measured rather than extrapolated
(:data:`RELIABLE_LEVELS`, the ``reliable_min``/``reliable_max`` of
:meth:`ResponseCurve.calibrate`): a level outside is handed to OpenCV as 0 or 255, weight 0.
(Left in, the dim frames' levels 1..23 — G's extrapolated toe, quantisation and noise at the
sensor floor — pulled the dark pixels' radiance up by up to e^0.8 on the simulator.)

The inverse response G is the camera's calibrated one (seed 001, Section IV-A, Eq. 3; stored by
``lightwell calibrate --kind response``); without one it is recovered from this very stack by
the same method (Debevec & Malik Section 2.1, ``cv2.createCalibrateDebevec`` through
:meth:`ResponseCurve.calibrate`), which the result says (``response_source == "recovered"``).
Each channel is merged on its own, so a pixel whose red saturates while its green does not has
its red weighted out there (OpenCV averages the channels' weights when given a colour image).
A pixel outside the reliable levels in every frame of a channel has no weight left: it takes
the value of the shortest frame (too bright even there: a lower bound when saturated) or of the
longest one (too dark even there), and is left out of :attr:`SceneCapture.resolved`.

Vignetting: with the camera's vignette calibration (a :class:`VignetteModel`, seed 000 Eq. 3),
the merged radiance is divided by the falloff B(d) of each channel (R, the mean of G1 and G2, B)
at every pixel's distance from the centre (B clipped below at 0.05, the ``exact`` correction):
exact on linear radiance, whatever the tone curve. Without one the map keeps the lens falloff and
the sidecar says ``"vignette": {"corrected": false}`` — the simulator then vignettes it once more.

Exposure values are e = t · 10^(g/20) (seed 001, Section IV-A), in seconds for OpenCV. The map is
in camera RGB (no colour calibration), scaled so its mean luminance is 1: Debevec's G is known up
to an offset, so absolute radiance is not (evaluate rescales to its scenario's lux anyway).

The scene and the camera must hold still for the capture (a second or two): frames are not
registered. :mod:`~lightwell.backend.loop.scene_files` writes the map and its sidecar;
:mod:`~lightwell.backend.loop.scene_worker` runs a capture inside the worker.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np

from lightwell.controllers.crf import N_LEVELS, ResponseCurve
from lightwell.controllers.exposure import ExposureLimits, ExposurePlan
from lightwell.controllers.metrics import full_scale
from lightwell.controllers.types import CameraSettings
from lightwell.controllers.vignette import VignetteModel, radial_distance_mm
from lightwell.hardware.base import (
    Camera,
    CameraError,
    Frame,
    pixel_format_bit_depth,
)

if TYPE_CHECKING:
    pass

SCENE_SUFFIXES = (".hdr", ".exr")
#: The 8-bit levels the merge weighs (ResponseCurve.calibrate's reliable_min, reliable_max):
#: where the response is measured; a pixel is well exposed in a frame when every channel is.
RELIABLE_LEVELS = (24, 245)
#: Levels (0..255) at or beyond which a channel counts as clipped (reported fractions).
DARK_LEVEL = 3
SATURATED_LEVEL = 252
MIN_RESOLVED_FRACTION = 0.01  # below this a capture is refused: nothing in view is exposed
#: A frame is taken as exposed with the requested settings when its own exposure value is
#: within this many stops of the request: cameras round what they apply (the Aravis fake camera
#: truncates to whole µs and dB, up to 0.17 stop), and the frame before, with the previous
#: settings, is a whole step (at least MIN_STEP_STOPS) away.
SETTLED_STOPS = 0.2
MIN_STEP_STOPS = 0.5
MIN_FALLOFF = 0.05  # the vignette gain never exceeds 20 (controllers/vignette.py 'exact')
_LUMA_BGR = np.array([0.0722, 0.7152, 0.2126])  # Rec. 709 weights, BGR order

# PFNC names the pattern by its first row and column; OpenCV's COLOR_Bayer<XY>2BGR codes are
# named after the second row's second and third pixels, which is why RG's is BayerRGGB (= BG).
_DEMOSAIC = {"RG": cv2.COLOR_BayerRGGB2BGR, "GR": cv2.COLOR_BayerGRBG2BGR,
             "GB": cv2.COLOR_BayerGBRG2BGR, "BG": cv2.COLOR_BayerBGGR2BGR}

Progress = Callable[[int, int], None]


class SceneCaptureError(ValueError):
    """A scene capture that cannot be made or saved; the message names what is wrong."""


@dataclass(frozen=True, eq=False)
class SceneCapture:
    """A merged radiance map and how it was made."""

    camera_id: str
    radiance_bgr: np.ndarray
    """float32 (h, w, 3), linear relative radiance in camera BGR, mean luminance 1."""
    resolved: np.ndarray
    """bool (h, w): every channel within :data:`RELIABLE_LEVELS` in some frame (weighed)."""
    bracket: tuple[CameraSettings, ...]
    """The settings of every merged frame, from the frames' own metadata."""
    pixel_format: str
    response: ResponseCurve
    response_source: Literal["calibration", "recovered"]
    vignette: VignetteModel | None
    saturated_fraction: float
    """Pixels with a channel saturated even in the shortest frame."""
    dark_fraction: float
    """Pixels with a channel black even in the longest frame."""
    sources: dict[str, Any] = field(default_factory=dict)
    """Provenance for the sidecar (calibration ids, rig name)."""

    @property
    def width(self) -> int:
        return int(self.radiance_bgr.shape[1])

    @property
    def height(self) -> int:
        return int(self.radiance_bgr.shape[0])

    @property
    def resolved_fraction(self) -> float:
        return float(np.mean(self.resolved))

    def metadata(self) -> dict[str, Any]:
        """How the map was made, for the sidecar (JSON-safe)."""
        values = [s.exposure_value_us for s in self.bracket]
        return {
            "camera_id": self.camera_id,
            "pixel_format": self.pixel_format,
            "bit_depth": pixel_format_bit_depth(self.pixel_format),
            "units": "relative linear radiance, camera RGB, mean luminance 1",
            "method": "Debevec & Malik 1997 weighted merge (cv2.createMergeDebevec, triangle "
                      "weights), each channel on its own",
            "bracket": [{"exposure_us": round(s.exposure_us, 3), "gain_db": round(s.gain_db, 3),
                         "exposure_value_us": round(s.exposure_value_us, 3)}
                        for s in self.bracket],
            "range_stops": round(math.log2(max(values) / min(values)), 3),
            "response": {"source": self.response_source, "channels": list(self.response.channels),
                         **({"calibration_id": self.sources["response_id"]}
                            if self.sources.get("response_id") is not None else {})},
            "vignette": {"corrected": self.vignette is not None,
                         **({"source": self.vignette.source} if self.vignette else {}),
                         **({"calibration_id": self.sources["vignette_id"]}
                            if self.sources.get("vignette_id") is not None else {})},
            "resolved_fraction": round(self.resolved_fraction, 5),
            "saturated_fraction": round(self.saturated_fraction, 5),
            "dark_fraction": round(self.dark_fraction, 5),
            **({"rig": self.sources["rig"]} if self.sources.get("rig") else {}),
        }


# -- the bracket ------------------------------------------------------------------------------

def capture_limits(limits: ExposureLimits) -> ExposureLimits:
    """``limits`` for a still scene: the motion-blur cap (the robot stands still) dropped."""
    return limits.model_copy(update={"motion_cap_us": None})


def scene_bracket_us(limits: ExposureLimits, step_stops: float = 1.0) -> list[float]:
    """Exposure values (µs at 0 dB) from the least the limits allow to the most, at most
    ``step_stops`` apart (the step shrinks so both ends are included)."""
    if not (math.isfinite(step_stops) and MIN_STEP_STOPS <= step_stops <= 4.0):
        raise SceneCaptureError(f"step_stops: must be within {MIN_STEP_STOPS:g}..4, got "
                                f"{step_stops!r}")
    lo, hi = limits.min_value_us, limits.max_value_us
    span = math.log2(hi / lo)
    if span < 0.5:
        raise SceneCaptureError(f"limits: the exposure range {lo:g}..{hi:g} µs is under half "
                                "a stop; a scene capture needs a range to bracket")
    n = math.ceil(span / step_stops - 1e-9) + 1
    step = span / (n - 1)
    return [lo * 2.0 ** (k * step) for k in range(n)]


def demosaic(raw: np.ndarray, pixel_format: str) -> np.ndarray:
    """An 8-bit BGR image (h, w, 3) from one raw frame: Bayer (RG, GR, GB, BG) demosaiced by
    OpenCV's bilinear interpolation at the frame's depth, Mono repeated; 10/12/16-bit values are
    scaled from their true full scale (a 12-bit frame's 4095) to 255, rounded."""
    bits = pixel_format_bit_depth(pixel_format)
    if raw.ndim != 2 or raw.dtype not in (np.uint8, np.uint16):
        raise SceneCaptureError(f"raw frame must be a 2-D uint8 or uint16 array, got "
                                f"{raw.dtype} {raw.shape}")
    if pixel_format.startswith("Bayer"):
        if raw.shape[0] % 2 or raw.shape[1] % 2:
            raise SceneCaptureError(f"a Bayer frame needs even height and width, got {raw.shape}")
        bgr = cv2.cvtColor(np.ascontiguousarray(raw), _DEMOSAIC[pixel_format[5:7]])
    else:
        bgr = cv2.cvtColor(np.ascontiguousarray(raw), cv2.COLOR_GRAY2BGR)
    top = full_scale(raw.dtype, bits)
    if bgr.dtype == np.uint8 and top == 255.0:
        return bgr
    return cv2.convertScaleAbs(bgr, alpha=255.0 / top)


def _frame_at(cam: Camera, settings: CameraSettings, timeout_s: float, tries: int = 12
              ) -> Frame:
    """The first frame whose own metadata shows ``settings`` (see :data:`SETTLED_STOPS`):
    settings apply frames later."""
    cam.apply(settings)
    want = settings.exposure_value_us
    for _ in range(tries):
        frame = cam.grab(timeout_s)
        if abs(math.log2(max(frame.settings.exposure_value_us, 1e-9) / want)) <= SETTLED_STOPS:
            return frame
    raise CameraError(f"{cam.camera_id}: settings {settings} never took effect (the last frame "
                      f"reports {frame.settings}); are the rig's limits within the camera's "
                      "range?")


def capture_stack(cam: Camera, limits: ExposureLimits, *, step_stops: float = 1.0,
                  timeout_s: float = 1.0, current: CameraSettings | None = None,
                  progress: Progress | None = None
                  ) -> tuple[list[np.ndarray], list[CameraSettings], str]:
    """The bracket's raw frames, the settings each frame reports, and the pixel format. The
    camera is put back to ``current`` afterwards (when given)."""
    plan = ExposurePlan(limits=capture_limits(limits))
    requested: list[CameraSettings] = []
    for value in scene_bracket_us(plan.limits, step_stops):
        s = plan.split(value)
        if not requested or s.exposure_value_us > requested[-1].exposure_value_us * 1.01:
            requested.append(s)  # a value the flicker snap merged into the previous one: once
    raws: list[np.ndarray] = []
    settings: list[CameraSettings] = []
    pixel_format = ""
    try:
        for s in requested:
            frame = _frame_at(cam, s, timeout_s)
            if pixel_format and frame.pixel_format != pixel_format:
                raise SceneCaptureError(f"pixel format changed during the capture: "
                                        f"{pixel_format} → {frame.pixel_format}")
            pixel_format = frame.pixel_format
            raws.append(frame.raw.copy())  # a driver may reuse its buffer
            settings.append(frame.settings)
            if progress is not None:
                progress(len(raws), len(requested))
    finally:
        if current is not None:
            cam.apply(current)
    return raws, settings, pixel_format


# -- the merge --------------------------------------------------------------------------------

def _tables_bgr(response: ResponseCurve) -> np.ndarray:
    """G per BGR channel, shape (3, 256): a one-channel (luma) curve serves all three."""
    if response.n_channels == 1:
        return np.repeat(response.log_g, 3, axis=0)
    names = [n.lower() for n in response.channels]
    if sorted(names) != ["b", "g", "r"]:
        raise SceneCaptureError(f"response: need one channel or b, g, r, got "
                                f"{response.channels}")
    return np.stack([response.log_g[names.index(c)] for c in "bgr"])


def recover_response(images: Sequence[np.ndarray], times_s: Sequence[float], *,
                     seed: int = 0) -> ResponseCurve:
    """G recovered from the stack itself (Debevec & Malik 1997, Section 2.1, as seed 001's
    Eq. 3 calibration does it): 200 pixels drawn with ``seed``; nearly black or white frames
    left out of the fit."""
    h, w = images[0].shape[:2]
    return ResponseCurve.calibrate(list(images), list(times_s), samples=min(200, h * w),
                                   seed=seed, min_in_range=0.02)


def merge_debevec(images: Sequence[np.ndarray], times_s: Sequence[float],
                  response: ResponseCurve) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(radiance float32 (h, w, 3), resolved bool (h, w), saturated fraction, dark fraction)
    of 8-bit BGR ``images`` exposed for ``times_s`` (exposure values, s); see the module
    docstring for the clipped pixels."""
    if len(images) < 2:
        raise SceneCaptureError(f"a merge needs at least 2 exposures, got {len(images)}")
    times = np.asarray(times_s, dtype=np.float64)
    tables = _tables_bgr(response)
    offset = float(tables.max())  # one offset for all channels keeps their balance
    short, long_ = int(np.argmin(times)), int(np.argmax(times))
    h, w = images[0].shape[:2]
    radiance = np.empty((h, w, 3), np.float32)
    saturated = np.zeros((h, w), bool)
    dark = np.zeros((h, w), bool)
    lo, hi = RELIABLE_LEVELS
    cut = np.zeros(N_LEVELS, np.uint8)  # the hat cut to the reliable levels (see above)
    cut[lo:hi + 1] = np.arange(lo, hi + 1)
    cut[hi + 1:] = 255
    merge = cv2.createMergeDebevec()
    resolved = np.ones((h, w), bool)
    for c in range(3):
        log_g = tables[c] - offset
        linear = np.exp(log_g).astype(np.float32).reshape(N_LEVELS, 1, 1)
        planes = [np.ascontiguousarray(img[..., c]) for img in images]
        radiance[..., c] = merge.process([cv2.LUT(p, cut) for p in planes],
                                         times.astype(np.float32), linear)
        weighed = np.zeros((h, w), bool)
        for p in planes:
            weighed |= (p >= lo) & (p <= hi)
        resolved &= weighed
        bright = ~weighed & (planes[short] > hi)  # too bright even in the shortest frame
        dim = ~weighed & ~bright  # too dark even in the longest
        for k, hit in ((short, bright), (long_, dim)):
            radiance[..., c][hit] = np.exp(log_g[planes[k][hit]] - math.log(times[k]))
        saturated |= planes[short] >= SATURATED_LEVEL
        dark |= planes[long_] <= DARK_LEVEL
    return radiance, resolved, float(saturated.mean()), float(dark.mean())


def falloff_bgr(model: VignetteModel, height: int, width: int) -> np.ndarray:
    """Relative illumination B(d) (seed 000, Eq. 3) per pixel and BGR channel, float32
    (h, w, 3): R's curve, the mean of G1's and G2's, B's, each at every pixel's distance."""
    d = radial_distance_mm((height, width), model.pitch_mm(width))
    r, b = model.curves["R"](d), model.curves["B"](d)
    g = 0.5 * (model.curves["G1"](d) + model.curves["G2"](d))
    return np.stack([b, g, r], axis=-1).astype(np.float32)


def correct_vignette(radiance: np.ndarray, model: VignetteModel) -> np.ndarray:
    """``radiance`` divided by the lens falloff (clipped below at :data:`MIN_FALLOFF`)."""
    falloff = falloff_bgr(model, radiance.shape[0], radiance.shape[1])
    out: np.ndarray = (radiance / np.maximum(falloff, MIN_FALLOFF)).astype(np.float32)
    return out


def merge_scene(camera_id: str, raws: Sequence[np.ndarray],
                settings: Sequence[CameraSettings], pixel_format: str, *,
                response: ResponseCurve | None = None, vignette: VignetteModel | None = None,
                seed: int = 0, sources: dict[str, Any] | None = None) -> SceneCapture:
    """The radiance map of a captured stack (:func:`capture_stack`): the frames demosaiced,
    the response recovered when none is given, the merge, the vignette divided out, the mean
    luminance made 1."""
    images = [demosaic(raw, pixel_format) for raw in raws]
    times_s = [s.exposure_value_us * 1e-6 for s in settings]
    source: Literal["calibration", "recovered"] = "calibration"
    if response is None:
        try:
            response, source = recover_response(images, times_s, seed=seed), "recovered"
        except ValueError as exc:
            raise SceneCaptureError(
                f"{camera_id}: no response can be recovered from this stack ({exc}): the "
                "view is too dark or too bright across the whole exposure range; light it, or "
                "calibrate the response first (lightwell calibrate --kind response)") from None
    radiance, resolved, saturated, dark = merge_debevec(images, times_s, response)
    if resolved.mean() < MIN_RESOLVED_FRACTION:
        raise SceneCaptureError(
            f"{camera_id}: only {resolved.mean():.2%} of the pixels are well exposed in any "
            f"frame between {settings[0].exposure_value_us:.0f} and "
            f"{settings[-1].exposure_value_us:.0f} us: the view is too dark (or too bright) "
            "for the rig's exposure limits")
    if vignette is not None:
        radiance = correct_vignette(radiance, vignette)
    mean_luma = float(np.mean(radiance.astype(np.float64) @ _LUMA_BGR))
    if not (math.isfinite(mean_luma) and mean_luma > 0):
        raise SceneCaptureError(f"{camera_id}: the merged map is black: nothing in view "
                                "was bright enough at the longest exposure")
    radiance *= np.float32(1.0 / mean_luma)
    return SceneCapture(camera_id, radiance, resolved, tuple(settings), pixel_format,
                        response, source, vignette, saturated, dark, dict(sources or {}))


def capture_scene(cam: Camera, limits: ExposureLimits, *, response: ResponseCurve | None = None,
                  vignette: VignetteModel | None = None, step_stops: float = 1.0,
                  timeout_s: float = 1.0, current: CameraSettings | None = None,
                  progress: Progress | None = None, seed: int = 0,
                  sources: dict[str, Any] | None = None) -> SceneCapture:
    """Bracket ``cam`` across ``limits`` and merge the stack (see the module docstring).

    ``response``: the camera's calibrated inverse response (None: recovered from the stack);
    ``vignette``: its vignette calibration (None: the falloff is left in the map); ``current``:
    the settings to put back afterwards; ``progress(done, total)`` after every frame."""
    raws, settings, pixel_format = capture_stack(cam, limits, step_stops=step_stops,
                                                 timeout_s=timeout_s, current=current,
                                                 progress=progress)
    return merge_scene(cam.camera_id, raws, settings, pixel_format, response=response,
                       vignette=vignette, seed=seed, sources=sources)
