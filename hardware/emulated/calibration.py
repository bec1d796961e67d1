"""The stack's own inverse response G (seed 001, Eq. 3), recovered from the stack itself.

``lightwell.controllers.crf.ResponseCurve.calibrate`` runs Debevec & Malik's solver on the stack's
images
and their exposure times and forces each channel's table strictly increasing (running maximum
inside the reliable range, linear extrapolation outside it), so G⁻¹ exists for synthesis.
"""

from __future__ import annotations

from lightwell.controllers.crf import ResponseCurve
from lightwell.hardware.emulated.options import CalibrationOptions
from lightwell.hardware.emulated.stack import BracketStack, StackError


def calibrate_stack(stack: BracketStack,
                    options: CalibrationOptions | None = None) -> ResponseCurve:
    """Per-channel (b, g, r) inverse response of ``stack``, forced monotone."""
    opts = options or CalibrationOptions()
    unknown = sorted(set(opts.exclude) - set(stack.names))
    if unknown:
        raise StackError(f"calibration.exclude names {unknown}, not images of "
                         f"{stack.source or 'the stack'} ({list(stack.names)})")
    keep = [k for k, name in enumerate(stack.names) if name not in opts.exclude]
    if len(keep) < 2:
        raise StackError(f"{stack.source or 'stack'}: fewer than 2 images left to calibrate")
    try:
        return ResponseCurve.calibrate(
            [stack.images[k] for k in keep], [stack.exposure_times_s[k] for k in keep],
            samples=opts.samples, lambda_=opts.lambda_, reliable_min=opts.reliable_min,
            reliable_max=opts.reliable_max, seed=opts.seed, min_in_range=opts.min_in_range)
    except ValueError as exc:
        raise StackError(f"{stack.source or 'stack'}: response calibration failed: {exc}") from None
