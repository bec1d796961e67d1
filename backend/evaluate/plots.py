"""PNG plots of an evaluation run: brightness with the target, exposure value against the
reference, gain, duty, GP fits."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from lightwell.backend.evaluate.metrics import exposure_values_us, reference_values_us
from lightwell.backend.evaluate.run import Trace


def plot_stem(trace: Trace) -> str:
    """File name stem of a run's plots: scenario and mode, then the variant and seed when they
    are not the defaults (so a matrix's runs do not overwrite each other)."""
    stem = f"{trace.scenario}_{trace.mode}"
    if trace.variant != "nominal":
        stem += f"_{trace.variant}"
    if trace.seed != 0:
        stem += f"_seed{trace.seed}"
    return stem


def plot_trace(trace: Trace, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.asarray(trace.t_s)
    written = []
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for cam, b in trace.brightness.items():
        std = np.asarray(trace.standard[cam], dtype=bool)
        line, = axes[0].plot(t[std], np.asarray(b)[std], lw=1, label=cam)
        axes[1].semilogy(t[std], exposure_values_us(trace, cam)[std], lw=1, color=line.get_color(),
                         label=f"{cam} exposure value")
        axes[1].semilogy(t, reference_values_us(trace, cam), lw=1, ls=":",
                         color=line.get_color(), label=f"{cam} reference")
    if trace.seeks_target:
        axes[0].axhline(trace.target, color="k", ls="--", lw=1, label="target")
    for e in trace.event_times_s:
        for ax in axes:
            ax.axvline(e, color="grey", ls=":", lw=1)
    axes[0].set_ylabel("brightness (standard frames)")
    axes[0].legend(loc="upper right", fontsize=7)
    axes[1].set_ylabel("exposure value (µs)")
    axes[1].legend(loc="upper right", fontsize=6)
    gain_ax = axes[1].twinx()
    for g in trace.gain_db.values():
        gain_ax.plot(t, g, lw=0.8, ls="--")
    gain_ax.set_ylabel("gain (dB, dashed)")
    axes[2].plot(t, trace.duty, color="tab:orange", label="duty")
    axes[2].set_ylabel("duty")
    power_ax = axes[2].twinx()
    power_ax.plot(t, trace.power_w, color="tab:red", lw=0.8)
    power_ax.set_ylabel("power (W)")
    axes[2].set_xlabel("time (s)")
    fig.suptitle(f"{trace.scenario} — {trace.mode} — {trace.variant} — seed {trace.seed}")
    fig.tight_layout()
    path = out_dir / f"{plot_stem(trace)}_curves.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    written.append(path)
    if trace.fits:
        written.append(_plot_fits(trace, out_dir))
    return written


def _plot_fits(trace: Trace, out_dir: Path) -> Path:
    """The GP fits at up to four instants: after each event, or spread over the run."""
    picks = []
    times = [ft for ft, _ in trace.fits]
    for e in [*trace.event_times_s, trace.t_s[-1]][:4]:
        idx = int(np.searchsorted(times, e + 0.2))
        picks.append(min(idx, len(times) - 1))
    fig, axes = plt.subplots(1, len(picks), figsize=(4 * len(picks), 3.2), squeeze=False)
    for ax, idx in zip(axes[0], picks, strict=True):
        t_fit, fits = trace.fits[idx]
        fit = next(iter(fits.values()))
        grid, mean, std = np.asarray(fit.grid), np.asarray(fit.mean), np.asarray(fit.std)
        ax.fill_between(grid, mean - 2 * std, mean + 2 * std, alpha=0.25, label="±2σ")
        ax.plot(grid, mean, label="GP mean")
        x, y, sig = np.asarray(fit.x), np.asarray(fit.y), np.asarray(fit.sigma)
        levels = np.asarray(fit.level)
        for lv, colour in (("U", "tab:blue"), ("S", "tab:green"), ("O", "tab:red")):
            m = levels == lv
            ax.errorbar(x[m], y[m], yerr=sig[m], fmt=".", color=colour, ms=3, label=lv)
        ax.axvline(fit.chosen_us, color="k", ls="--", lw=1)
        ax.set_xscale("log")
        ax.set_title(f"t = {t_fit:.2f} s", fontsize=9)
        ax.set_xlabel("exposure value (µs)")
    axes[0][0].set_ylabel("normalised gradient metric")
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    path = out_dir / f"{plot_stem(trace)}_gp.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
