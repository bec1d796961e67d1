"""One control loop, run in real time by the worker and in virtual time by ``lightwell evaluate``.

Each cycle: grab a frame from every camera (the cameras pace the loop: a simulated camera on a
virtual clock advances it, a real one blocks until its frame arrives), correct the raw Bayer
image for vignetting, build observations with the settings each frame reports, run the active
controller, send settings to the cameras and duty to the light, and hand telemetry to ``sink``.
The loop never blocks on its consumers; ``sink`` must return at once.

Faults are contained here: a camera that raises is marked offline (event on each transition) and
the others go on; a controller that raises or answers NaN/out-of-range values is ignored for that
cycle — the last safe settings stay in force — and reported. Cameras are grabbed in parallel and
the loop waits only for the online ones (at most ``grab_timeout_s``), so a camera whose frames
time out delays the others by its grab timeout once, not on every cycle. A light that reports a
fault (a Talon fault, over-temperature, no status frames on the CAN bus) or whose status cannot
be read is put in its safe state (``safe_off``: duty 0, output disabled) and held there while
the fault lasts, with a ``light-fault`` event when it appears and ``light-fault-cleared`` when
it clears; then the controller restarts from duty 0. ``progress`` is called after the grabs
(evaluation moves its virtual clock there); ``heartbeat`` after them and after each camera's
settings are written (the worker's liveness). Cycles that overrun the frame period shed the
dashboard's thumbnails and the diagnostics first (:mod:`lightwell.backend.loop.shed`;
``shed_level``,
``shed`` and ``overruns`` in the loop status), never the control.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from typing import Any, Protocol

from lightwell.backend.control_state import ControlState
from lightwell.backend.loop.duty_history import LightStatusHistory
from lightwell.backend.loop.flicker_watch import FlickerWatch
from lightwell.backend.loop.motion_watch import MotionWatch
from lightwell.backend.loop.observe import Observer
from lightwell.backend.loop.shed import FramePeriod, Shedder
from lightwell.backend.loop.thumbs import RateLimiter, preview_jpeg
from lightwell.backend.telemetry import (
    CalibrationResult,
    CameraSample,
    Diagnostics,
    Event,
    LightSample,
    LoopStatus,
    Telemetry,
    Thumbnail,
)
from lightwell.controllers import metrics, registry
from lightwell.controllers.base import ControlConfig, Controller
from lightwell.controllers.exposure import ExposureLimits
from lightwell.controllers.motion_blur import Motion
from lightwell.controllers.types import CameraSettings, Decision, Observation
from lightwell.controllers.vignette_binned import Binned
from lightwell.hardware.base import Camera, HardwareError, Light

Sink = Callable[[Telemetry], None]


class Clock(Protocol):
    real_time: bool  # False: virtual time, which grabs advance (the simulator's evaluation)

    def now_s(self) -> float: ...

    def sleep_until(self, t_s: float) -> float: ...


class WallClock:
    """Unix time: the loop clock of real rigs (frame times and stored samples)."""

    real_time = True

    def now_s(self) -> float:
        return time.time()

    def sleep_until(self, t_s: float) -> float:
        delay = t_s - time.time()
        if delay > 0:
            time.sleep(delay)
        return time.time()


@dataclass
class CycleRecord:
    """What one cycle saw and did (evaluation reads these)."""

    t_s: float
    observations: dict[str, Observation]
    decision: Decision | None
    duty: float | None
    power_w: float | None
    overhead_ms: float
    samples: dict[str, CameraSample] = field(default_factory=dict)


def _finite_settings(s: CameraSettings) -> bool:
    return all(math.isfinite(v) for v in (s.exposure_us, s.gain_db)) and s.exposure_us > 0


class ControlLoop:
    def __init__(
        self,
        cameras: Mapping[str, Camera],
        light: Light | None,
        clock: Clock,
        state: ControlState,
        limits: ExposureLimits,
        sink: Sink | None = None,
        *,
        initial_settings: Mapping[str, CameraSettings] | None = None,
        initial_duty: float = 0.0,
        grab_timeout_s: float = 1.0,
        progress: Callable[[], None] | None = None,
        heartbeat: Callable[[], None] | None = None,
        luma_max_side: int = 512,
        thumbnail_hz: float = 8.0,
        diagnostics_hz: float = 10.0,
        thumbnail_max_side: int = 320,
        motion: MotionWatch | None = None,
    ) -> None:
        if not cameras:
            raise ValueError("cameras: a loop needs at least one camera")
        self.cameras = dict(cameras)
        self.light = light
        self.clock = clock
        self.limits = limits
        self.flicker = FlickerWatch() if limits.flicker_hz == "auto" else None
        self.motion = motion  # motion-blur caps (motion_watch.py); None: the configured cap
        self.sink: Sink = sink or (lambda _msg: None)
        self.grab_timeout_s = grab_timeout_s
        self.progress = progress or (lambda: None)
        # the worker's liveness, also while drivers take their time (after each camera's
        # settings are written): a hung loop is one that stops calling it
        self.heartbeat = heartbeat or (lambda: None)
        self.observer = Observer(luma_max_side)
        self.light_history = LightStatusHistory()  # what lit each frame (duty_history.py)
        self.thumb_limiter = RateLimiter(thumbnail_hz)
        self.diag_limiter = RateLimiter(diagnostics_hz)
        # dashboard work is shed before control when cycles overrun (shed.py); these two keep
        # the unshed rates, to count what was shed
        self.shedder = Shedder()
        self.frame_period = FramePeriod()
        self._thumb_due = RateLimiter(thumbnail_hz)
        self._diag_due = RateLimiter(diagnostics_hz)
        self.thumbnail_max_side = thumbnail_max_side
        start = CameraSettings(min(1000.0, limits.exposure_max_us), limits.gain_min_db)
        self.settings: dict[str, CameraSettings] = {
            c: (initial_settings or {}).get(c, start) for c in self.cameras
        }
        self.duty = float(initial_duty) if light is not None else 0.0
        self.online: dict[str, bool] = dict.fromkeys(self.cameras, True)
        # a thread per camera, twice: a blocking grab left running never holds up a computed one
        self._grab_pool = ThreadPoolExecutor(2 * len(self.cameras), thread_name_prefix="grab")
        self.idle_period_s = 0.05
        self.offline_probe_s = min(0.02, grab_timeout_s)
        self._grabs: dict[str, Future[Any]] = {}
        self.light_fault: str | None = None  # while set, the light is held in its safe state
        self._last_seq: dict[str, int] = {}
        self.cycle_count = 0
        self.missed_cycles = 0
        self.state = state
        self.controller: Controller = self._make_controller(state)
        self.controller.reset(self.settings, self.duty)
        self._apply_outputs()

    # -- control state -----------------------------------------------------------------------
    def _config(self, state: ControlState) -> ControlConfig:
        limits = self.flicker.limits(self.limits) if self.flicker else self.limits
        if self.motion is not None:
            limits = self.motion.limits(limits, self.clock.now_s())
        return ControlConfig(
            cameras=list(self.cameras), masters=state.masters,
            target_brightness=state.target_brightness, brightness_method=state.brightness_method,
            limits=limits, has_light=self.light is not None,
        )

    def set_motion(self, motion: Motion) -> None:
        """The robot's motion, from mission software: exposure caps for motion blur follow."""
        if self.motion is None:
            raise ValueError("motion: this loop has no camera geometry for motion-blur caps")
        self.motion.give(motion, self.clock.now_s())
        self._update_motion_cap()

    def _update_motion_cap(self) -> None:
        assert self.motion is not None
        if self.motion.changed(self.limits, self.clock.now_s()):
            self.controller.set_config(self._config(self.state))

    def _make_controller(self, state: ControlState) -> Controller:
        self.observer.set_vignette(state.vignette_enabled, state.vignette_mode)
        return registry.create(state.mode, self._config(state), state.mode_params())

    def apply_state(self, state: ControlState) -> None:
        """Switch to ``state``: a new mode starts bumplessly from the settings in force."""
        old = self.state
        if state.mode != old.mode:
            controller = self._make_controller(state)
            controller.reset(self.settings, self.duty)
            self.controller = controller
        else:
            self.observer.set_vignette(state.vignette_enabled, state.vignette_mode)
            self.controller.set_config(self._config(state))
            if state.mode_params() != old.mode_params():
                self.controller.set_params(state.mode_params())
        self.state = state

    def event(self, level: str, kind: str, message: str, **data: Any) -> None:
        self.sink(Event(self.clock.now_s(), level=level, kind=kind, message=message, data=data))

    # -- one cycle ---------------------------------------------------------------------------
    def _online(self, cam_id: str) -> None:
        if not self.online[cam_id]:
            self.online[cam_id] = True
            self.event("info", "camera-online", f"{cam_id} is back", camera_id=cam_id)

    def _offline(self, cam_id: str, why: str) -> None:
        if self.online[cam_id]:
            self.online[cam_id] = False
            self.event("error", "camera-offline", f"{cam_id}: {why}", camera_id=cam_id)

    def _grab(self) -> tuple[dict[str, Any], float]:
        """One frame from every camera: computed ones (``blocking_io`` false) in this thread,
        blocking ones all at once on their own threads.

        The loop waits at most ``grab_timeout_s`` in all, and only for cameras that are online:
        a camera whose driver blocks longer (a GigE camera that vanished blocks until its control
        channel times out) is reported offline and left to finish on its thread, and an offline
        camera's grab (its reconnection attempt) is only checked, never waited for, so the
        others keep their rate.
        """
        start = time.perf_counter()
        inline = []
        for cam_id, cam in self.cameras.items():
            if not cam.blocking_io:
                inline.append((cam_id, cam))
            elif cam_id not in self._grabs:
                self._grabs[cam_id] = self._grab_pool.submit(cam.grab, self.grab_timeout_s)
        frames = {}
        # in real time, several computed cameras render side by side on the grab threads
        # (OpenCV releases the GIL: four simulated cameras take the time of two on two cores);
        # in virtual time each grab advances the shared clock, so they take turns here
        side_by_side = len(inline) > 1 and self.clock.real_time
        started = {cam_id: self._grab_pool.submit(cam.grab, self._inline_timeout_s(cam_id))
                   for cam_id, cam in inline} if side_by_side else {}
        for cam_id, cam in inline:  # computed frames (the simulator)
            try:
                frames[cam_id] = (started[cam_id].result() if side_by_side
                                  else cam.grab(self._inline_timeout_s(cam_id)))
            except HardwareError as exc:
                self._offline(cam_id, str(exc))
                continue
            self._online(cam_id)
        deadline = start + self.grab_timeout_s + 0.05
        for cam_id, future in list(self._grabs.items()):
            wait_s = max(0.0, deadline - time.perf_counter()) if self.online[cam_id] else 0.0
            try:
                frame = future.result(timeout=wait_s)
            except FutureTimeout:
                self._offline(cam_id, f"no frame within {self.grab_timeout_s} s")
                continue
            except HardwareError as exc:
                del self._grabs[cam_id]
                self._offline(cam_id, str(exc))
                continue
            del self._grabs[cam_id]
            frames[cam_id] = frame
            self._online(cam_id)
        self.progress()
        self.heartbeat()
        return frames, time.perf_counter() - start

    def _inline_timeout_s(self, cam_id: str) -> float:
        """An offline computed camera is only probed briefly, so its timeouts do not slow the
        others."""
        return self.grab_timeout_s if self.online[cam_id] else self.offline_probe_s

    def _valid(self, d: Decision) -> str | None:
        for cam_id, s in d.settings.items():
            if cam_id not in self.cameras:
                return f"settings for unknown camera {cam_id!r}"
            if not _finite_settings(s):
                return f"{cam_id}: invalid settings {s}"
        if d.duty is not None and not (math.isfinite(d.duty) and 0.0 <= d.duty <= 1.0):
            return f"invalid duty {d.duty!r}"
        return None

    def _apply_outputs(self) -> None:
        for cam_id, cam in self.cameras.items():
            if self.online.get(cam_id, True):
                try:
                    cam.apply(self.settings[cam_id])
                except HardwareError as exc:
                    self.event("error", "camera-apply", f"{cam_id}: {exc}", camera_id=cam_id)
                # a driver that answered, even with an error, is progress: a GigE camera that
                # has just vanished holds a register write for its control timeout, and that
                # with the next grab's wait must not read as a hung worker
                self.heartbeat()
        if self.light is not None and self.light_fault is None:
            try:
                self.light.set_duty(self.duty)
            except HardwareError as exc:
                self.event("error", "light-error", f"light: {exc}")

    def _check_light(self, fault: str | None) -> None:
        """On a fault appearing: event, light to its safe state (held there while the fault
        lasts); on it clearing: event, and the controller restarts from duty 0."""
        if fault is not None and self.light_fault is None:
            self.light_fault = fault
            self.duty = 0.0
            self.event("error", "light-fault", f"light: {fault}; light held in its safe state",
                       fault=fault)
            try:
                self.light.safe_off()  # type: ignore[union-attr]
            except HardwareError as exc:
                self.event("error", "light-error", f"safe_off: {exc}")
        elif fault is not None:
            self.light_fault = fault  # still faulted: report the latest reading
        elif self.light_fault is not None:
            self.event("info", "light-fault-cleared",
                       f"light fault cleared ({self.light_fault}); control resumes from duty 0",
                       fault=None)
            self.light_fault = None
            self.duty = 0.0
            self.controller.reset(self.settings, self.duty)

    def cycle(self) -> CycleRecord:
        frames, grab_s = self._grab()
        if not frames:
            # every camera is offline: pace the retries (on the rig's clock, so virtual time
            # advances too) instead of spinning
            self.clock.sleep_until(self.clock.now_s() + self.idle_period_s)
        started = time.perf_counter()
        now_s = self.clock.now_s()
        light_status = None
        if self.light is not None:
            try:
                light_status = self.light.status()
                self._check_light(light_status.fault)
            except HardwareError as exc:
                self._check_light(f"status unreadable: {exc}")
        duty_in_force = light_status.duty if light_status is not None else None
        if duty_in_force is not None:
            self.light_history.record(now_s, duty_in_force)

        missed = 0
        for cam_id, frame in frames.items():
            last = self._last_seq.get(cam_id)
            if last is not None and frame.sequence > last + 1:
                missed = max(missed, frame.sequence - last - 1)
            self._last_seq[cam_id] = frame.sequence
        observed = self.observer.observe_many(frames, duty_in_force)
        observations = {c: o for c, (o, _) in observed.items()}
        if duty_in_force is not None:  # the duty over each frame's exposure, not at cycle time
            for cam_id, obs in observations.items():
                frame = frames[cam_id]
                obs.duty = self.light_history.lit_frame(frame.timestamp_s, frame.exposure_us)
        if self.flicker is not None and (hz := self.flicker.observe(observations.values())):
            self.controller.set_config(self._config(self.state))
            self.event("info", "flicker-detected", f"lamp flicker from {hz} Hz mains detected: "
                       f"exposure times snap to multiples of {1e3 / (2 * hz):g} ms", mains_hz=hz)
        binned = {c: b for c, (_, b) in observed.items()}
        self.missed_cycles += missed
        if self.motion is not None:  # caps for the frames the settings below will expose
            self._update_motion_cap()

        decision: Decision | None = None
        try:
            decision = self.controller.step(list(observations.values()), now_s)
            problem = self._valid(decision)
        except Exception as exc:  # a controller must never take the loop down
            problem = f"{type(exc).__name__}: {exc}"
        if problem is not None:
            self.event("error", "controller-error",
                       f"{self.state.mode}: {problem}; holding the last safe settings")
            decision = None
        else:
            assert decision is not None
            self.settings.update(decision.settings)
            if decision.duty is not None and self.light is not None and self.light_fault is None:
                self.duty = decision.duty
            self._apply_outputs()
        if self.motion is not None:  # optical flow between standard frames, for later caps
            self.motion.observe(observations, {c: f.raw.shape for c, f in frames.items()},
                                decision.publish if decision is not None else {})

        record = CycleRecord(now_s, observations, decision, duty_in_force,
                             light_status.power_w if light_status else None, 0.0)
        self._publish(now_s, frames, observations, binned, decision, light_status, record)
        record.overhead_ms = (time.perf_counter() - started) * 1e3
        if frames:  # how old the cycle's oldest frame is at its end, against the frame period
            lag_s = self.clock.now_s() - min(f.timestamp_s for f in frames.values())
            self.shedder.end_of_cycle(lag_s, self.frame_period.update(frames), missed)
        self.cycle_count += 1
        self.sink(LoopStatus(
            now_s, cycle=self.cycle_count, cycle_ms=(record.overhead_ms + grab_s * 1e3),
            overhead_ms=record.overhead_ms, missed_cycles=self.missed_cycles,
            mode=self.state.mode, cameras_online=dict(self.online),
            converged=self._converged(record),
            light_fault=self.light_fault,
            control=self.state.model_dump(), shed_level=self.shedder.level,
            shed=self.shedder.shed, overruns=self.shedder.overruns,
            motion=(self.motion.report(now_s, self.limits).model_dump(mode="json")
                    if self.motion is not None else None)))
        return record

    def _converged(self, record: CycleRecord) -> dict[str, bool]:
        """Within 10 % of the target, for modes that seek one; modes that maximise a quality
        metric instead (bracketing, the baselines) or take settings (manual) always are."""
        target = self.state.target_brightness
        seeks = self.controller.seeks_target
        return {cam_id: not seeks or abs(s.brightness - target) <= 0.1 * target
                for cam_id, s in record.samples.items()}

    def _publish(self, now_s, frames, observations, binned, decision, light_status, record) -> None:
        for cam_id, obs in observations.items():
            frame = frames[cam_id]
            brightness = metrics.brightness(obs.image, self.state.brightness_method)
            level = decision.bracket_level.get(cam_id) if decision else None
            standard = decision.publish.get(cam_id, True) if decision else True
            sample = CameraSample(
                obs.time_s, camera_id=cam_id, sequence=frame.sequence, brightness=brightness,
                exposure_us=frame.exposure_us, gain_db=frame.gain_db,
                metric=metrics.gradient_magnitude(obs.image, None),  # luma is small already
                weight=decision.diagnostics.camera_weight(cam_id) if decision else None,
                standard=standard, bracket_level=level)
            record.samples[cam_id] = sample
            self.sink(sample)
            if standard and self._thumb_due.ready(cam_id, now_s):  # one is due at full rate
                if self.thumb_limiter.ready(cam_id, now_s, self.shedder.rate_factor):
                    self._thumbnail(now_s, cam_id, frame, obs, binned[cam_id], brightness, level)
                else:
                    self.shedder.shed += 1
        for cam_id, up in self.online.items():
            if not up:
                self.sink(CameraSample(now_s, camera_id=cam_id, online=False, standard=False))
        if light_status is not None:
            self.sink(LightSample(
                now_s, duty=light_status.duty, power_w=light_status.power_w,
                current_a=light_status.current_a, bus_voltage_v=light_status.bus_voltage_v,
                temperature_c=light_status.temperature_c, fault=light_status.fault))
        if decision is not None and self._diag_due.ready("diag", now_s):
            if self.diag_limiter.ready("diag", now_s, self.shedder.rate_factor):
                self.sink(Diagnostics(now_s, mode=self.state.mode, model=decision.diagnostics))
            else:
                self.shedder.shed += 1

    def _thumbnail(self, now_s: float, cam_id: str, frame: Any, obs: Observation,
                   binned: Binned, brightness: float, level: int | None) -> None:
        """The corrected luma (mono) or the corrected binned colour channels, as a JPEG."""
        preview = obs.image if binned.even is None else binned.bgr8()
        jpeg = preview_jpeg(preview, self.thumbnail_max_side)
        self.sink(Thumbnail(now_s, camera_id=cam_id, jpeg=jpeg,
                            exposure_us=frame.exposure_us, gain_db=frame.gain_db,
                            brightness=brightness, bracket_level=level))

    def calibrate(self, camera_id: str, kind: str) -> CalibrationResult:
        """Run a calibration capture on one camera (control pauses meanwhile)."""
        from lightwell.backend.loop.calibrate import capture_flat_field, capture_response

        now = self.clock.now_s()
        if camera_id not in self.cameras:
            return CalibrationResult(now, camera_id=camera_id, kind=kind,
                                     error=f"camera_id: unknown camera {camera_id!r}")
        cam, current = self.cameras[camera_id], self.settings[camera_id]
        pending = self._grabs.pop(camera_id, None)
        if pending is not None:  # the capture grabs the camera itself: let the loop's grab end
            with contextlib.suppress(FutureTimeout, HardwareError):
                pending.result(timeout=self.grab_timeout_s + 5.0)
        try:
            if kind == "response":
                data = capture_response(cam, current, timeout_s=self.grab_timeout_s,
                                        plan=self.controller.exposure_plan()).to_json()
            elif kind == "vignette":
                model = capture_flat_field(cam, current, timeout_s=self.grab_timeout_s)
                self.observer.set_model(camera_id, model)
                data = model.to_json()
            else:
                raise ValueError(f"kind: must be 'response' or 'vignette', got {kind!r}")
        except (HardwareError, ValueError) as exc:
            return CalibrationResult(now, camera_id=camera_id, kind=kind, error=str(exc))
        self._last_seq.pop(camera_id, None)
        return CalibrationResult(self.clock.now_s(), camera_id=camera_id, kind=kind, data=data,
                                 notes=f"captured by the worker at t={now:.3f}")

    def close(self) -> None:
        """Light to its safe state, cameras closed; safe to call twice."""
        if self.light is not None:
            try:
                self.light.safe_off()
            except HardwareError as exc:
                self.event("error", "light-error", f"safe_off: {exc}")
        for cam in self.cameras.values():
            with contextlib.suppress(HardwareError):
                cam.close()
        self._grab_pool.shutdown(wait=False, cancel_futures=True)
