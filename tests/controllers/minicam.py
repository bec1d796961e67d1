"""A minimal camera model for closed-loop controller tests (not the simulator).

linear signal = texture · (ambient + led · duty) · e · scale, in levels of a linear 8-bit camera;
the camera's :class:`~tests.controllers.camera_models.CameraModel` (default: linear, noiseless, no
vignetting, no mismatch) turns it into the 8-bit frame: pixel = clip(signal, 0, 255), rounded, for
the default. Settings and duty take effect ``delay`` frames after they are commanded; each frame
reports the settings that produced it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from lightwell.controllers.base import Controller
from lightwell.controllers.types import CameraSettings, Observation
from tests.controllers.camera_models import LINEAR, CameraModel

SHAPE = (48, 64)


@dataclass
class MiniCamera:
    camera_id: str
    ambient: float
    led: float = 0.0
    seed: int = 0
    settings: CameraSettings = field(default_factory=lambda: CameraSettings(100.0, 0.0))
    model: CameraModel = LINEAR
    contrast: float = 0.5  # texture uniform in [1 − contrast, 1 + contrast]
    texture: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not 0.0 <= self.contrast < 1.0:
            raise ValueError(f"contrast must be in [0, 1), got {self.contrast}")
        rng = np.random.default_rng(self.seed)
        texture = rng.uniform(1.0 - self.contrast, 1.0 + self.contrast, size=SHAPE)
        # vignetting and this camera's sensitivity (mismatch) are fixed per camera
        self.texture = texture * self.model.falloff(SHAPE) * self.model.sensitivity(self.seed)
        self._noise = np.random.default_rng([self.seed, 7])

    def pixel_scale(self, duty: float) -> float:
        return (self.ambient + self.led * duty) * 1e-3

    def _linear(self, settings: CameraSettings, duty: float) -> np.ndarray:
        return self.texture * self.pixel_scale(duty) * settings.exposure_value_us

    def _encode(self, linear_levels: np.ndarray) -> np.ndarray:
        out = 255.0 * self.model.respond(linear_levels / 255.0)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def render(self, settings: CameraSettings, duty: float) -> np.ndarray:
        """The next frame: temporal noise (if the model has it) drawn from the camera's stream."""
        linear = self.model.add_noise(self._linear(settings, duty), settings.gain_db, self._noise)
        return self._encode(linear)

    def frame_mean_sigma(self, settings: CameraSettings, duty: float) -> float:
        """Standard deviation of one frame's mean level from temporal noise (0 without noise):
        the pixels' variances (:meth:`CameraModel.pixel_sigma`) summed, pixels independent."""
        sigma = self.model.pixel_sigma(self._linear(settings, duty), settings.gain_db)
        return float(np.sqrt(np.sum(sigma**2)) / sigma.size)

    def expected_mean(self, settings: CameraSettings, duty: float, frames: int = 16) -> float:
        """Expected frame mean: exact without noise; with noise, averaged over ``frames`` frames
        of a fixed separate stream (the same draws at every call, so it is monotone in duty and
        exposure, and the camera's own stream is not advanced)."""
        linear = self._linear(settings, duty)
        if not self.model.noisy:
            return float(self._encode(linear).mean())
        rng = np.random.default_rng([self.seed, 11])
        return float(np.mean([self._encode(self.model.add_noise(linear, settings.gain_db, rng))
                              for _ in range(frames)]))


@dataclass
class LoopTrace:
    brightness: dict[str, list[float]]
    duty: list[float]
    settings: dict[str, list[CameraSettings]]
    # standard deviation of each frame's mean from temporal noise (MiniCamera.frame_mean_sigma)
    sigma: dict[str, list[float]]


def run_loop(
    controller: Controller,
    cameras: list[MiniCamera],
    frames: int,
    fps: float = 30.0,
    delay: int = 2,
    duty0: float = 0.0,
    drop: set[tuple[int, str]] | None = None,
    hook=None,
) -> LoopTrace:
    """Run ``controller`` in closed loop; ``drop`` lists (frame, camera) pairs that are missed."""
    pending = {c.camera_id: deque([c.settings] * delay) for c in cameras}
    pending_duty = deque([duty0] * delay)
    current = {c.camera_id: c.settings for c in cameras}
    trace = LoopTrace({c.camera_id: [] for c in cameras}, [], {c.camera_id: [] for c in cameras},
                      {c.camera_id: [] for c in cameras})
    controller.reset(current, duty0)
    for n in range(frames):
        t = n / fps
        if hook is not None:
            hook(n, cameras, controller)
        duty_now = pending_duty.popleft()
        obs = []
        for cam in cameras:
            settings = pending[cam.camera_id].popleft()
            image = cam.render(settings, duty_now)
            trace.brightness[cam.camera_id].append(float(image.mean()))
            trace.settings[cam.camera_id].append(settings)
            trace.sigma[cam.camera_id].append(cam.frame_mean_sigma(settings, duty_now))
            if drop and (n, cam.camera_id) in drop:
                continue
            obs.append(Observation(cam.camera_id, image, settings, t, n, duty_now))
        trace.duty.append(duty_now)
        decision = controller.step(obs, t)
        for cam in cameras:
            new = decision.settings.get(cam.camera_id, current[cam.camera_id])
            current[cam.camera_id] = new
            pending[cam.camera_id].append(new)
        last_duty = pending_duty[-1] if pending_duty else duty_now
        pending_duty.append(decision.duty if decision.duty is not None else last_duty)
    return trace
