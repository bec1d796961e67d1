"""Small builders shared by the simulator tests."""

from __future__ import annotations

from lightwell.hardware.sim.camera import SimCamera, SimCameraConfig
from lightwell.hardware.sim.clock import SimClock
from lightwell.hardware.sim.optics import CameraGeometry, Vignetting
from lightwell.hardware.sim.scene_wall import WallScene
from lightwell.hardware.sim.sensor import SensorConfig


def wall_camera(
    ambient_lx: float = 200.0,
    *,
    noise: bool = False,
    vignetting: Vignetting | None = None,
    pixel_format: str = "BayerRG12",
    width: int = 64,
    height: int = 48,
    delay: int = 2,
    response: object = "linear",
    scene: WallScene | None = None,
    light_output=None,
    seed: int = 0,
    clock: SimClock | None = None,
    channel_gains=(1.0, 1.0, 1.0),
) -> SimCamera:
    cfg = SimCameraConfig(
        geometry=CameraGeometry(width=width, height=height),
        control_delay_frames=delay,
        pixel_format=pixel_format,
        vignetting=vignetting or Vignetting(kind="none"),
        sensor=SensorConfig(noise=noise, channel_gains_rgb=channel_gains),
    )
    scene = scene or WallScene(ambient_lx=ambient_lx, textured=False, albedo=0.5)
    return SimCamera(cfg, scene, clock=clock, response=response, light_output=light_output,
                     seed=seed)
