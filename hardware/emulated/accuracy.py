"""How close the emulator comes to real captures: RMSE in % of full scale, per exposure.

For each real exposure j of a stack, the emulator is built from the stack *without* j (its
response calibrated without j too, so it never sees the capture it is compared with) and renders
exposure t_j from the nearest other real exposure — the next longer one ("above", downward
synthesis) and the next shorter one ("below", upward synthesis) — through exactly the path the
camera uses (:class:`~hardware.emulated.radiance.StackRadiance`, seed 001 Eq. 4), noiseless and
at the stack's own resolution. It is compared with the real capture j over every channel value:

- ``rmse_pct``: over values not clipped in either the source or the target (both inside the
  calibration's reliable range, [24, 245] by default) — the figure comparable to BorealHDR's
  "< 1.8 % RMSE";
- ``rmse_all_pct``: over every value not clipped in the target, including those clipped in the
  source, which the emulator fills from the nearest unclipped image;
- ``rmse_plain_pct``: plain Eq. 4 from the source alone (controllers.synthesis, no filling), on
  the same values as ``rmse_all_pct``: what the filling gains;
- ``rmse_floor_pct``: not an emulator but a bound for any per-level mapping of this source: the
  mean of the *target* over the values of each source level and channel, fitted on the target
  itself, on the values of ``rmse_pct``. What it leaves is the stacks' own grain, flare and
  registration, which no pointwise synthesis from one capture removes.

Run ``python -m lightwell.hardware.emulated.accuracy [STACK_DIR]`` (default: the Memorial stack).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from lightwell.controllers.synthesis import synthesize
from lightwell.hardware.emulated.calibration import calibrate_stack
from lightwell.hardware.emulated.expose import expose_bgr_levels
from lightwell.hardware.emulated.options import StackOptions
from lightwell.hardware.emulated.radiance import StackRadiance
from lightwell.hardware.emulated.stack import BracketStack

Direction = Literal["above", "below"]


@dataclass(frozen=True)
class PairError:
    """Emulation of exposure ``target`` from ``source`` against the real capture."""

    target: int
    source: int
    direction: Direction
    target_time_s: float
    source_time_s: float
    rmse_pct: float
    values: int
    rmse_all_pct: float
    values_all: int
    rmse_plain_pct: float
    rmse_floor_pct: float


def _rmse_pct(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    if not mask.any():
        return math.nan
    d = (a.astype(np.float64) - b.astype(np.float64))[mask]
    return float(np.sqrt(np.mean(d * d)) / 255.0 * 100.0)


def _floor_rmse_pct(source: np.ndarray, target: np.ndarray, mask: np.ndarray) -> float:
    total, count = 0.0, 0
    for c in range(3):
        s = source[..., c][mask[..., c]]
        t = target[..., c][mask[..., c]].astype(np.float64)
        if s.size == 0:
            continue
        mean = np.bincount(s, t, 256) / np.maximum(np.bincount(s, None, 256), 1)
        total += float(((mean[s] - t) ** 2).sum())
        count += s.size
    return math.sqrt(total / count) / 255.0 * 100.0 if count else math.nan


def pair_errors(stack: BracketStack, options: StackOptions | None = None, *,
                min_values: int = 1000) -> list[PairError]:
    """Every (target, nearest other exposure) pair of ``stack`` with at least ``min_values``
    values unclipped in both; see the module docstring."""
    opts = options or StackOptions()
    cal = opts.calibration
    lo, hi = cal.reliable_min, cal.reliable_max
    out: list[PairError] = []
    for j in range(len(stack)):
        sub = stack.without(j)
        sub_cal = cal.model_copy(update={"exclude": [n for n in cal.exclude if n in sub.names]})
        curve = calibrate_stack(sub, sub_cal)
        radiance = StackRadiance(sub, curve, usable_min=lo, usable_max=hi)
        real = stack.images[j]
        log_t = math.log(stack.exposure_times_s[j])
        target_ok = (real >= lo) & (real <= hi)
        # in `sub`, the next longer exposure keeps index j - 1, the next shorter moves to j
        sides: tuple[tuple[Direction, int], ...] = (("above", j - 1), ("below", j))
        for direction, k in sides:
            if not 0 <= k < len(sub):
                continue
            source = sub.images[k]
            both = target_ok & (source >= lo) & (source <= hi)
            if int(both.sum()) < min_values:
                continue
            levels = expose_bgr_levels(radiance.log_irradiance(k), log_t, curve)
            emulated = np.rint(np.clip(levels, 0.0, 255.0))
            plain = synthesize(source, curve, sub.exposure_times_s[k],
                               [stack.exposure_times_s[j]])[0]
            out.append(PairError(
                target=j, source=k + (1 if direction == "below" else 0), direction=direction,
                target_time_s=stack.exposure_times_s[j],
                source_time_s=sub.exposure_times_s[k],
                rmse_pct=_rmse_pct(emulated, real, both), values=int(both.sum()),
                rmse_all_pct=_rmse_pct(emulated, real, target_ok),
                values_all=int(target_ok.sum()),
                rmse_plain_pct=_rmse_pct(plain, real, target_ok),
                rmse_floor_pct=_floor_rmse_pct(source, real, both)))
    return out


@dataclass(frozen=True)
class Summary:
    direction: Direction
    pairs: int
    median_rmse_pct: float
    worst_rmse_pct: float
    worst_target: int
    median_rmse_all_pct: float
    worst_rmse_all_pct: float
    median_rmse_plain_pct: float
    median_rmse_floor_pct: float


def summarize(errors: list[PairError]) -> list[Summary]:
    """Median and worst over targets, per direction."""
    rows = []
    for direction in ("above", "below"):
        sel = [e for e in errors if e.direction == direction]
        if not sel:
            continue
        worst = max(sel, key=lambda e: e.rmse_pct)
        rows.append(Summary(
            direction, len(sel), float(np.median([e.rmse_pct for e in sel])), worst.rmse_pct,
            worst.target, float(np.median([e.rmse_all_pct for e in sel])),
            float(max(e.rmse_all_pct for e in sel)),
            float(np.median([e.rmse_plain_pct for e in sel])),
            float(np.median([e.rmse_floor_pct for e in sel]))))
    return rows


def main(argv: list[str] | None = None) -> int:
    from lightwell.hardware.emulated.rig import default_stack_dir, options_for
    from lightwell.hardware.emulated.stack import StackError, load_stack

    parser = argparse.ArgumentParser(prog="python -m lightwell.hardware.emulated.accuracy",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("stack_dir", nargs="?", help="stack folder (default: Memorial)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args(argv)
    folder = Path(args.stack_dir) if args.stack_dir else default_stack_dir()
    try:
        opts = options_for(folder)
        stack = load_stack(folder, crop=opts.crop, times_file=opts.times_file)
        errors = pair_errors(stack, opts)
    except StackError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = summarize(errors)
    if args.json:
        print(json.dumps({"pairs": [asdict(e) for e in errors],
                          "summary": [asdict(r) for r in rows]}, indent=2))
        return 0
    print(f"{folder}: {len(stack)} images, crop {stack.crop}")
    print("target  t_s        from   source_t_s  rmse%   values   rmse_all%  plain%  floor%")
    for e in errors:
        print(f"{e.target:6d}  {e.target_time_s:<9.5g}  {e.direction:5s}  "
              f"{e.source_time_s:<10.5g}  {e.rmse_pct:5.2f}  {e.values:7d}  "
              f"{e.rmse_all_pct:8.2f}  {e.rmse_plain_pct:6.2f}  {e.rmse_floor_pct:6.2f}")
    for r in rows:
        print(f"{r.direction}: {r.pairs} targets, RMSE median {r.median_rmse_pct:.2f} %, worst "
              f"{r.worst_rmse_pct:.2f} % (target {r.worst_target}); with source-clipped values "
              f"median {r.median_rmse_all_pct:.2f} % (plain Eq. 4: "
              f"{r.median_rmse_plain_pct:.2f} %), worst {r.worst_rmse_all_pct:.2f} %; per-level "
              f"floor median {r.median_rmse_floor_pct:.2f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
