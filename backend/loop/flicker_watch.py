"""``flicker_hz = "auto"``: the loop watches every camera's frames for mains ripple and, once one
camera shows it clearly, hands the detected frequency to the controller's exposure limits."""

from __future__ import annotations

from collections.abc import Iterable

from lightwell.controllers.exposure import ExposureLimits
from lightwell.controllers.flicker import FlickerDetector
from lightwell.controllers.types import Observation


class FlickerWatch:
    def __init__(self) -> None:
        self._detectors: dict[str, FlickerDetector] = {}
        self.mains_hz: int | None = None

    def observe(self, observations: Iterable[Observation]) -> int | None:
        """Feed one cycle's frames; the mains frequency when it is first detected, else None."""
        if self.mains_hz is not None:
            return None
        for obs in observations:
            detector = self._detectors.setdefault(obs.camera_id, FlickerDetector())
            detector.add(obs.time_s, float(obs.image.mean()), obs.settings)
            found = detector.detect()
            if found is not None:
                self.mains_hz = found
                return found
        return None

    def limits(self, configured: ExposureLimits) -> ExposureLimits:
        """``configured`` with the detected frequency in place of 'auto' (as it is until then)."""
        if self.mains_hz is None:
            return configured
        return configured.model_copy(update={"flicker_hz": self.mains_hz})
