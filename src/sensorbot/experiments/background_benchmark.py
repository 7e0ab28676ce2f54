"""``background_benchmark``: which background method is better? (the question seed §3.5.3.1 leaves open)

Synthetic spectra with a known background, as in Cao et al. 2007: Raman-like pseudo-Voigt peaks on a
fluorescence background (a random positive polynomial plus a decaying exponential) scaled to a
fluorescence-to-signal ratio FS = ptp(background) / ptp(signal) from ``fs_ratios`` (0.1 … 1000),
Poisson-like noise and a few cosmic-ray spikes. Every method sees the same input after a median
filter (``median_window``, the seed's first step, which removes the spikes) and is scored by

- ``bg_rmse_rel``: RMSE of the estimated background against the true one, relative to ptp(signal);
- ``peak_area_err``: mean |relative error| of the area of each true peak (±2 widths) in the
  corrected spectrum.

Real fluorescent spectra (the ``dataset``, e.g. ramanchada2 raw files) have no known background;
there the score is ``negative_area_frac``: the area where the corrected spectrum goes below −3σ of
its noise (the background cutting into the spectrum), relative to the total absolute area.

Methods: ours (``adaptive_minmax``, ``adaptive_minmax_weighted``, ``morphological_2d``,
``rolling_circle``, ``imodpoly``) and pybaselines' ``imodpoly``, ``asls`` and ``adaptive_minmax``
(``pybaselines_*``; skipped with a warning when pybaselines is not installed). A TSV table per FS
ratio and method, a plot of the error against FS and example fits are logged.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import field
from typing import Annotated, Any, ClassVar

import numpy as np

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT, PREPROCESS, build
from sensorbot.registry.declare import Doc, Ge, Unit, declared
from sensorbot.spectra.preprocessing.despike import MedianFilter

log = logging.getLogger(__name__)

OURS: dict[str, dict[str, Any]] = {
    "adaptive_minmax": {"name": "adaptive_minmax", "clip_negative": False},
    "adaptive_minmax_weighted": {"name": "adaptive_minmax", "variant": "weighted", "clip_negative": False},
    "morphological_2d": {"name": "morphological_2d", "radius_from_fs": True, "clip_negative": False},
    "rolling_circle": {"name": "rolling_circle", "radius": 120.0, "clip_negative": False},
    "imodpoly": {"name": "imodpoly", "order": 5, "clip_negative": False},
}
PEERS = ("pybaselines_imodpoly", "pybaselines_asls", "pybaselines_adaptive_minmax")


def pseudo_voigt(x: np.ndarray, center: np.ndarray, width: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unit-height pseudo-Voigt peaks ``(n_peaks, p)``: ``η·Lorentz + (1−η)·Gauss``, FWHM ``width`` cm⁻¹."""
    d = (x[None, :] - center[:, None]) / (width[:, None] / 2)
    return eta[:, None] / (1 + d**2) + (1 - eta[:, None]) * np.exp(-np.log(2) * d**2)


def synthetic_spectra(
    rng: np.random.Generator, axis: np.ndarray, fs_ratios: list[float], per_ratio: int, noise: float, spikes: int
) -> dict[str, np.ndarray]:
    """Spectra with known ``signal``, ``background``, ``peaks`` (centre, FWHM per spectrum) and ``fs``."""
    n = len(fs_ratios) * per_ratio
    t = (axis - axis[0]) / (axis[-1] - axis[0])
    n_peaks = 12
    centers = rng.uniform(axis[0] + 60, axis[-1] - 60, (n, n_peaks))
    widths = rng.uniform(6.0, 30.0, (n, n_peaks))
    heights = rng.uniform(0.1, 1.0, (n, n_peaks))
    etas = rng.uniform(0.2, 0.8, (n, n_peaks))
    signal = np.stack(
        [(heights[i][:, None] * pseudo_voigt(axis, centers[i], widths[i], etas[i])).sum(0) for i in range(n)]
    )
    coef = rng.uniform(-1.0, 1.0, (n, 4))
    poly = coef[:, :1] + coef[:, 1:2] * t + coef[:, 2:3] * t**2 + coef[:, 3:4] * t**3
    decay = rng.uniform(1.0, 6.0, (n, 1))
    shape = poly - poly.min(axis=1, keepdims=True) + rng.uniform(0.5, 2.0, (n, 1)) * np.exp(-decay * t)
    fs = np.repeat(np.asarray(fs_ratios, dtype=np.float64), per_ratio)
    background = shape / np.ptp(shape, axis=1, keepdims=True) * (fs * np.ptp(signal, axis=1))[:, None]
    background += 0.2 * np.ptp(signal, axis=1, keepdims=True)  # offset: counts never reach 0
    clean = signal + background
    scale = 1000.0 / np.ptp(signal, axis=1, keepdims=True)  # ~1000 counts of Raman signal
    noisy = clean + noise * np.sqrt(clean * scale) / scale * rng.standard_normal(clean.shape)
    for i in range(n):
        hits = rng.integers(0, axis.size, spikes)
        noisy[i, hits] += rng.uniform(0.5, 3.0, spikes) * np.ptp(signal[i])
    return {
        "X": noisy,
        "signal": signal,
        "background": background,
        "fs": fs,
        "centers": centers,
        "widths": widths,
    }


def _peer(name: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
    try:
        from pybaselines import Baseline
    except ImportError:
        log.warning("pybaselines is not installed: skipping %s", name)
        return None
    method = name.removeprefix("pybaselines_")
    kwargs: dict[str, Any] = {"imodpoly": {"poly_order": 5}, "asls": {"lam": 1e6, "p": 0.01}}.get(method, {})

    def run(X: np.ndarray, axis: np.ndarray) -> np.ndarray:
        fitter = Baseline(axis)
        return np.stack([getattr(fitter, method)(row, **kwargs)[0] for row in X])

    return run


def _ours(cfg: dict[str, Any]) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    def run(X: np.ndarray, axis: np.ndarray) -> np.ndarray:
        step = build(PREPROCESS, cfg, where=f"background_benchmark.{cfg['name']}")
        step.transform(X, axis)
        return step.background_

    return run


def peak_area_errors(
    corrected: np.ndarray, signal: np.ndarray, axis: np.ndarray, centers: np.ndarray, widths: np.ndarray
) -> np.ndarray:
    """Mean |relative area error| over the peaks of each spectrum (windows of ±2 FWHM)."""
    errors = np.empty(corrected.shape[0])
    for i in range(corrected.shape[0]):
        windows = np.abs(axis[None, :] - centers[i][:, None]) <= 2 * widths[i][:, None]
        true = (windows * signal[i]).sum(axis=1)
        found = (windows * corrected[i]).sum(axis=1)
        errors[i] = np.mean(np.abs(found - true) / true)
    return errors


def negative_area_fraction(corrected: np.ndarray) -> np.ndarray:
    """Area below −3σ (σ from the MAD of first differences) relative to the total absolute area."""
    sigma = np.median(np.abs(np.diff(corrected, axis=1)), axis=1, keepdims=True) / (0.6745 * np.sqrt(2))
    below = np.clip(-corrected - 3 * sigma, 0, None).sum(axis=1)
    return below / np.maximum(np.abs(corrected).sum(axis=1), 1e-300)


@EXPERIMENT.register("background_benchmark")
@declared
class BackgroundBenchmark(Experiment):
    """Score background methods on synthetic spectra with known backgrounds and on real spectra."""

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
    }

    methods: list[str] = field(default_factory=lambda: [*OURS, *PEERS])
    fs_ratios: list[float] = field(default_factory=lambda: [0.1, 1.0, 10.0, 100.0, 1000.0])
    spectra_per_ratio: Annotated[int, Ge(1)] = 20
    n_points: Annotated[int, Ge(100), Unit("points")] = 1000
    start: Annotated[float, Unit("cm⁻¹")] = 400.0
    stop: Annotated[float, Unit("cm⁻¹"), Doc("> start")] = 1800.0
    noise: Annotated[float, Ge(0), Doc("standard deviation of the added noise, counts")] = 1.0
    spikes: Annotated[int, Ge(0), Doc("cosmic-ray spikes per spectrum")] = 3
    median_window: Annotated[int, Ge(1), Unit("points"), Doc("median filter applied before every method")] = 5
    real_data: bool = True
    max_real: Annotated[int, Ge(0), Doc("real spectra scored, evenly sampled from the dataset")] = 60

    def check_relations(self) -> None:
        unknown = [m for m in self.methods if m not in OURS and m not in PEERS]
        if unknown:
            raise ValueError(f"unknown method {unknown[0]!r}; choose from {', '.join([*OURS, *PEERS])}")
        if not self.stop > self.start:
            raise ValueError(f"stop ({self.stop} cm^-1) must be greater than start ({self.start} cm^-1)")

    def _runners(self) -> dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]]:
        runners = {}
        for m in self.methods:
            runner = _ours(OURS[m]) if m in OURS else _peer(m)
            if runner is not None:
                runners[m] = runner
        return runners

    def run(self, ctx: RunContext) -> dict[str, float]:
        axis = np.linspace(self.start, self.stop, self.n_points)
        data = synthetic_spectra(ctx.rng(), axis, self.fs_ratios, self.spectra_per_ratio, self.noise, self.spikes)
        median = MedianFilter(window=self.median_window, edges="nearest")
        X, _ = median.transform(data["X"], axis)
        runners = self._runners()
        metrics: dict[str, float] = {}
        rows = ["method\tfs_ratio\tbg_rmse_rel\tpeak_area_err\tn"]
        fits: dict[str, np.ndarray] = {}
        signal_range = np.ptp(data["signal"], axis=1)
        for name, runner in runners.items():
            bg = runner(X, axis)
            fits[name] = bg
            rmse = np.sqrt(np.mean((bg - data["background"]) ** 2, axis=1)) / signal_range
            area = peak_area_errors(X - bg, data["signal"], axis, data["centers"], data["widths"])
            metrics[f"bg_rmse_rel.{name}"] = float(np.nanmean(rmse))
            metrics[f"peak_area_err.{name}"] = float(np.nanmean(area))
            for fs in self.fs_ratios:
                sel = data["fs"] == fs
                metrics[f"bg_rmse_rel.{name}.fs_{fs:g}"] = float(np.nanmean(rmse[sel]))
                rows.append(f"{name}\t{fs:g}\t{np.nanmean(rmse[sel]):.6g}\t{np.nanmean(area[sel]):.6g}\t{sel.sum()}")
        ctx.log_text("\n".join(rows) + "\n", "background_benchmark/synthetic.tsv")
        if self.real_data:
            metrics.update(self._real(ctx, runners))
        self._plots(ctx, axis, data, X, fits)
        best = min(runners, key=lambda m: metrics[f"bg_rmse_rel.{m}"]) if runners else None
        if best is not None:
            log.info("lowest background RMSE: %s (%.4g of the signal range)", best, metrics[f"bg_rmse_rel.{best}"])
        metrics["n_synthetic"] = float(X.shape[0])
        return metrics

    def _real(
        self, ctx: RunContext, runners: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]]
    ) -> dict[str, float]:
        spectra = ctx.build("dataset").load()
        X = spectra.intensities
        if X.shape[0] > self.max_real:
            X = X[np.linspace(0, X.shape[0] - 1, self.max_real).round().astype(int)]
        X, _ = MedianFilter(window=self.median_window, edges="nearest").transform(X, spectra.wavenumbers)
        out: dict[str, float] = {"n_real": float(X.shape[0])}
        rows = ["method\tnegative_area_frac\tn"]
        for name, runner in runners.items():
            frac = negative_area_fraction(X - runner(X, spectra.wavenumbers))
            out[f"negative_area_frac.{name}"] = float(np.nanmean(frac))
            rows.append(f"{name}\t{np.nanmean(frac):.6g}\t{X.shape[0]}")
        ctx.log_text("\n".join(rows) + "\n", "background_benchmark/real.tsv")
        return out

    def _plots(
        self, ctx: RunContext, axis: np.ndarray, data: dict[str, np.ndarray], X: np.ndarray, fits: dict[str, np.ndarray]
    ) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
        signal_range = np.ptp(data["signal"], axis=1)
        colors = method_colors(list(fits))
        for name, bg in fits.items():
            rmse = np.sqrt(np.mean((bg - data["background"]) ** 2, axis=1)) / signal_range
            means = [np.nanmean(rmse[data["fs"] == fs]) for fs in self.fs_ratios]
            ax.loglog(self.fs_ratios, means, "o-", color=colors[name], label=name)
        ax.set_xlabel("Fluorescence-to-signal ratio FS (1)")
        ax.set_ylabel("Background RMSE / signal range (1)")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        ctx.log_figure(fig, "background_rmse_vs_fs.png")
        plt.close(fig)
        examples = [int(np.flatnonzero(data["fs"] == fs)[0]) for fs in self.fs_ratios]
        fig, axes = plt.subplots(
            len(examples), 1, figsize=(11, 2.6 * len(examples)), squeeze=False, layout="constrained"
        )
        for ax, i in zip(axes[:, 0], examples, strict=True):
            ax.plot(axis, X[i], lw=0.6, color="0.55", label="spectrum")
            ax.plot(axis, data["background"][i], lw=2, color="k", label="true background")
            for name, bg in fits.items():
                ax.plot(axis, bg[i], lw=0.9, color=colors[name], label=name)
            ax.set_title(f"FS = {data['fs'][i]:g}", fontsize=9)
            ax.set_ylabel("Intensity (counts)")
        axes[0, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        axes[-1, 0].set_xlabel("Raman shift (cm$^{-1}$)")
        ctx.log_figure(fig, "background_examples.png")
        plt.close(fig)


def method_colors(names: list[str]) -> dict[str, str]:
    """One distinct colour per method, none of them the grey of the spectrum or the black of the truth."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    palette = [to_hex(c) for c in colormaps["tab10"].colors if to_hex(c) != "#7f7f7f"]
    palette += [to_hex(c) for c in colormaps["Dark2"].colors]
    return {name: palette[i % len(palette)] for i, name in enumerate(names)}
