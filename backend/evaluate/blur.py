"""Motion blur of the simulator's frames, for evaluation (controllers never see it).

A simulated view knows its exact image speed — the median over the image of the image motion's
magnitude, from its own geometry and the robot's motion at that instant
(:meth:`lightwell.hardware.sim.scene_base.SceneView.image_speed_px_s`) — so a frame's blur in
pixels is
that speed at the frame's scene time times the frame's exposure time.
"""

from __future__ import annotations

from typing import Any


def frame_blur_px(camera: Any, sequence: int, exposure_us: float) -> float | None:
    """Blur (px) of frame ``sequence`` of a simulated camera exposed for ``exposure_us``; None
    for a camera whose scene does not know its motion (the emulated one)."""
    view = getattr(camera, "view", None)
    if view is None or not hasattr(view, "image_speed_px_s"):
        return None
    scene_t_s = sequence / camera.config.fps  # the scene's own time, as the camera renders it
    return float(view.image_speed_px_s(scene_t_s)) * exposure_us * 1e-6
