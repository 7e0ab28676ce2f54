"""Wavelet shrinkage denoising (seed §3.5.3, ref. [70]: Symlet transform and coefficient thresholding).

The seed's MATLAB call is ``wden(y, 'sqtwolog', 's', 'sln', 5, 'sym8')``: a 5-level ``sym8`` wavelet
decomposition (symmetric extension, MATLAB's default ``dwtmode('sym')`` = PyWavelets ``"symmetric"``),
soft thresholding of every detail level with the universal threshold ``sqrt(2 ln n)`` (n = points of
the spectrum) times one noise scale ``σ = median(|cD₁|) / 0.6745`` estimated from the first-level
details (``'sln'``); the approximation is kept. Other choices follow ``wden`` too:

- ``threshold_rule``: ``universal`` (``'sqtwolog'``), ``minimax`` (``'minimaxi'``:
  ``0.3936 + 0.1829 log₂ n``, 0 for n ≤ 32), ``sure`` (``'rigrsure'``, Stein's unbiased risk estimate per
  level on the scaled details) or ``heursure`` (``'heursure'``: SURE unless the level is nearly pure
  noise, then universal);
- ``noise_scale``: ``first_level`` (``'sln'``), ``level_dependent`` (``'mln'``, one σ per level) or
  ``none`` (``'one'``, σ = 1);
- ``mode``: ``soft`` or ``hard``.

The whole batch is decomposed in one PyWavelets call along ``axis=1``; thresholds are per spectrum.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep


def _sure_threshold(d: np.ndarray) -> np.ndarray:
    """Row-wise SURE threshold (``thselect(x, 'rigrsure')``) of ``d`` ``(n, m)`` scaled to unit noise."""
    m = d.shape[1]
    sx2 = np.sort(np.abs(d), axis=1) ** 2
    k = np.arange(1, m + 1)
    risks = (m - 2 * k + np.cumsum(sx2, axis=1) + (m - k) * sx2) / m
    best = np.argmin(risks, axis=1)
    return np.sqrt(sx2[np.arange(d.shape[0]), best])


def _threshold_values(rule: str, d: np.ndarray, n_signal: int) -> np.ndarray:
    """Threshold for unit-noise details ``d`` ``(n, m)`` of a signal of ``n_signal`` points, per row."""
    rows = d.shape[0]
    if rule == "universal":
        return np.full(rows, np.sqrt(2.0 * np.log(n_signal)))
    if rule == "minimax":
        value = 0.0 if n_signal <= 32 else 0.3936 + 0.1829 * np.log2(n_signal)
        return np.full(rows, value)
    if rule == "sure":
        return _sure_threshold(d)
    # heursure: SURE unless the energy is within the noise floor expected of pure noise.
    m = d.shape[1]
    universal = np.sqrt(2.0 * np.log(m))
    eta = ((d**2).sum(axis=1) - m) / m
    crit = np.log2(m) ** 1.5 / np.sqrt(m)
    return np.where(eta < crit, universal, np.minimum(_sure_threshold(d), universal))


def _noise_sigma(detail: np.ndarray) -> np.ndarray:
    """``wnoisest``: median absolute detail coefficient / 0.6745, per row."""
    return np.median(np.abs(detail), axis=1) / 0.6745


@PREPROCESS.register("wavelet_denoise")
@declared
class WaveletDenoise(PreprocessStep):
    """Wavelet shrinkage of the detail coefficients; MATLAB ``wden`` semantics (see module docs)."""

    wavelet: str = "sym8"
    level: Annotated[int, Ge(1), Doc("decomposition levels")] = 5
    threshold_rule: Literal["universal", "minimax", "sure", "heursure"] = "universal"
    mode: Literal["soft", "hard"] = "soft"
    noise_scale: Literal["first_level", "level_dependent", "none"] = "first_level"
    extension: str = "symmetric"

    def check_relations(self) -> None:
        import pywt

        if self.wavelet not in pywt.wavelist(kind="discrete"):
            raise ValueError(
                f"unknown discrete wavelet {self.wavelet!r}; PyWavelets offers e.g. sym4, sym8, db4, coif3 "
                "(pywt.wavelist(kind='discrete'))"
            )
        if self.extension not in pywt.Modes.modes:
            raise ValueError(f"unknown extension {self.extension!r}; one of {', '.join(pywt.Modes.modes)}")

    def min_points(self) -> int:
        import pywt

        # The shortest signal for which `level` is not above PyWavelets' maximum useful level.
        filt = pywt.Wavelet(self.wavelet).dec_len
        return (filt - 1) * 2**self.level

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        import pywt

        n, p = X.shape
        if n == 0:
            return X.copy(), wavenumbers
        coeffs = pywt.wavedec(X, self.wavelet, mode=self.extension, level=self.level, axis=1)
        details = coeffs[1:]  # coarsest first; details[-1] is level 1
        if self.noise_scale == "first_level":
            sigmas = [_noise_sigma(details[-1])] * len(details)
        elif self.noise_scale == "level_dependent":
            sigmas = [_noise_sigma(d) for d in details]
        else:
            sigmas = [np.ones(n)] * len(details)
        shrunk = [coeffs[0]]
        for d, sigma in zip(details, sigmas, strict=True):
            with np.errstate(divide="ignore", invalid="ignore"):
                scaled = np.where(sigma[:, None] > 0, d / sigma[:, None], 0.0)
            thr = (_threshold_values(self.threshold_rule, scaled, p) * sigma)[:, None]
            if self.mode == "soft":
                shrunk.append(np.sign(d) * np.maximum(np.abs(d) - thr, 0.0))
            else:
                shrunk.append(np.where(np.abs(d) > thr, d, 0.0))
        out = pywt.waverec(shrunk, self.wavelet, mode=self.extension, axis=1)
        return np.ascontiguousarray(out[:, :p]), wavenumbers
