"""The light's fault state machine.

A light that reports a fault (a Talon fault, over-temperature, no status frames on the CAN bus)
or whose status cannot be read is put in its safe state (``safe_off``: duty 0, output disabled)
and held there while the fault lasts, with a ``light-fault`` event when it appears and
``light-fault-cleared`` when it clears; the loop then restarts its controller from duty 0.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from lightwell.hardware.base import HardwareError, Light, LightStatus

EventFn = Callable[..., None]  # (level, kind, message, **data)
Change = Literal["fault", "cleared"] | None


class LightGuard:
    def __init__(self, light: Light, event: EventFn) -> None:
        self.light = light
        self.fault: str | None = None  # while set, the light is held in its safe state
        self._event = event

    def read(self) -> tuple[LightStatus | None, Change]:
        """The light's status (None when unreadable) and whether a fault appeared or cleared."""
        try:
            status = self.light.status()
        except HardwareError as exc:
            return None, self._check(f"status unreadable: {exc}")
        return status, self._check(status.fault)

    def _check(self, fault: str | None) -> Change:
        if fault is not None and self.fault is None:
            self.fault = fault
            self._event("error", "light-fault", f"light: {fault}; light held in its safe state",
                        fault=fault)
            try:
                self.light.safe_off()
            except HardwareError as exc:
                self._event("error", "light-error", f"safe_off: {exc}")
            return "fault"
        if fault is not None:
            self.fault = fault  # still faulted: report the latest reading
            return None
        if self.fault is not None:
            self._event("info", "light-fault-cleared",
                        f"light fault cleared ({self.fault}); control resumes from duty 0",
                        fault=None)
            self.fault = None
            return "cleared"
        return None
