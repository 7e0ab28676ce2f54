"""Discriminating-region analysis (seed §3.5.4.3): where along the axis two groups of spectra differ.

The seed codes the first group as 0 and the second as 1, regresses that response on the intensities with
partial least squares (seed §2.2.2.1; scikit-learn's ``PLSRegression`` here) and takes the wavenumbers
whose regression coefficients exceed a chosen threshold as the discriminating regions. Combined with the
peak characterization (:mod:`sensorbot.spectra.peak_characterization`) and the band table
(:mod:`sensorbot.spectra.band_lookup`) this names the most significant peaks and the components that may
cause them (Fig. 3.7).

The threshold is ``relative`` (a fraction of the largest absolute coefficient, default 0.5) or
``absolute`` (in coefficient units: response per intensity unit). A positive coefficient means that a
higher intensity there pushes a spectrum towards the second group.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
import pandas as pd
from sklearn.cross_decomposition import PLSRegression

from sensorbot.registry import ANALYSIS, ConfigError
from sensorbot.registry.declare import Doc, Ge, Unit, declared
from sensorbot.spectra.band_lookup import BandLookup
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.peak_characterization import PeakCharacterization, PeakResult

log = logging.getLogger(__name__)

REGION_COLUMNS = ["region", "start_cm", "end_cm", "width_cm", "peak_cm", "coefficient", "favours"]


@dataclass
class RegionResult:
    """What :class:`DiscriminatingRegions` found.

    ``groups`` the two group names (response 0 and 1) and ``members`` the labels each stands for;
    ``coefficients`` ``(p,)`` the PLS regression coefficients on ``wavenumbers``; ``threshold`` the
    absolute coefficient a point had to reach; ``mask`` the points that did; ``regions`` one row per
    contiguous run of such points (:data:`REGION_COLUMNS`); ``means`` ``(2, p)`` the group means;
    ``counts`` spectra per group; ``notes`` problems in words.
    """

    groups: tuple[str, str]
    members: dict[str, list[str]]
    wavenumbers: np.ndarray
    coefficients: np.ndarray
    threshold: float
    mask: np.ndarray
    regions: pd.DataFrame
    means: np.ndarray
    counts: tuple[int, int]
    notes: list[str] = field(default_factory=list)

    def contains(self, position_cm: float, tolerance_cm: float = 0.0) -> bool:
        """Whether ``position_cm`` lies in a discriminating region (widened by ``tolerance_cm``)."""
        r = self.regions
        return bool(((r["start_cm"] - tolerance_cm <= position_cm) & (position_cm <= r["end_cm"] + tolerance_cm)).any())

    def region_of(self, positions: np.ndarray, tolerance_cm: float = 0.0) -> np.ndarray:
        """Region number of each position (cm⁻¹), -1 outside every region."""
        positions = np.asarray(positions, dtype=float)
        out = np.full(positions.shape, -1)
        for row in self.regions.itertuples():
            inside = (row.start_cm - tolerance_cm <= positions) & (positions <= row.end_cm + tolerance_cm)
            out[inside & (out < 0)] = row.region
        return out


def two_groups(
    data: SpectralSet, groups: Mapping[str, list[str]] | None, where: str = "discriminate.groups"
) -> tuple[tuple[str, str], dict[str, list[str]], np.ndarray]:
    """The two groups to compare: names, their member labels, and the response (0, 1, or -1 = unused).

    ``groups`` maps two names to lists of labels (e.g. ``{normal: [Normal], abnormal: [Adenom, Karzinom]}``);
    ``None`` takes the two labels of ``data`` (an error if it has another number of labels).
    """
    present = data.classes
    if groups is None:
        if len(present) != 2:
            raise ConfigError(
                f"{where}: the discriminating-region analysis compares exactly two groups, but the spectra have "
                f"{len(present)} label(s) ({', '.join(present) or 'none'}); set {where} to two named lists of labels, "
                "e.g. {A: [Normal], B: [Adenom, Karzinom]}"
            )
        groups = {present[0]: [present[0]], present[1]: [present[1]]}
    groups = {
        str(k): [str(v) for v in (vals if isinstance(vals, list | tuple) else [vals])] for k, vals in groups.items()
    }
    if len(groups) != 2:
        raise ConfigError(
            f"{where}: need exactly two groups to discriminate, got {len(groups)} ({', '.join(groups) or 'none'})"
        )
    (name_a, labels_a), (name_b, labels_b) = groups.items()
    shared = sorted(set(labels_a) & set(labels_b))
    if shared:
        raise ConfigError(f"{where}: labels {shared} are in both groups {name_a!r} and {name_b!r}")
    response = np.full(len(data), -1)
    response[np.isin(data.labels, labels_a)] = 0
    response[np.isin(data.labels, labels_b)] = 1
    for name, code in ((name_a, 0), (name_b, 1)):
        if not np.any(response == code):
            raise ConfigError(
                f"{where}: group {name!r} ({', '.join(groups[name])}) has no spectra; labels present: "
                f"{', '.join(present)}"
            )
    return (name_a, name_b), groups, response


def contiguous_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` index of every run of ``True`` in a 1-D mask."""
    padded = np.r_[False, mask, False].astype(np.int8)
    edges = np.diff(padded)
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


@ANALYSIS.register("discriminating_regions")
@declared
class DiscriminatingRegions:
    """PLS regression of a 0/1 group response on intensities; large coefficients mark the regions (§3.5.4.3).

    ``groups``: two names → lists of labels (None: the data's two labels); ``n_components``: PLS latent
    variables; ``threshold`` with ``threshold_mode`` ``relative`` (fraction of max |coefficient|) or
    ``absolute``; ``scale``: standardise every wavenumber before the regression (scikit-learn's
    ``scale``; off by default so that strong bands weigh as they are); ``min_width_cm``: drop regions
    narrower than this (cm⁻¹; 0 keeps single points).
    """

    groups: Annotated[dict[str, list[str]] | None, Doc("two group names -> their labels; null = the two labels")] = None
    n_components: Annotated[int, Ge(1), Doc("PLS latent variables")] = 2
    threshold: Annotated[float, Ge(0), Doc("coefficient threshold; <= 1 when relative")] = 0.5
    threshold_mode: Annotated[
        Literal["relative", "absolute"],
        Doc("relative: fraction of the largest |coefficient|; absolute: coefficient units"),
    ] = "relative"
    scale: Annotated[bool, Doc("standardise every wavenumber before the regression")] = False
    min_width_cm: Annotated[float, Ge(0), Unit("cm⁻¹"), Doc("narrower regions are dropped")] = 0.0

    def check_relations(self) -> None:
        if self.threshold_mode == "relative" and self.threshold > 1:
            raise ValueError(f"threshold {self.threshold} must be in [0, 1] with threshold_mode relative")

    def analyse(self, data: SpectralSet) -> RegionResult:
        names, members, response = two_groups(data, self.groups)
        used = response >= 0
        X, y = data.intensities[used], response[used].astype(float)
        finite = np.isfinite(X).all(axis=1)
        notes = []
        if not finite.all():
            notes.append(f"{int((~finite).sum())} spectra with NaN/inf (failed preprocessing?) left out")
            X, y = X[finite], y[finite]
        counts = (int(np.sum(y == 0)), int(np.sum(y == 1)))
        if min(counts) == 0:
            raise ConfigError(f"discriminate: after dropping non-finite spectra a group is empty (counts {counts})")
        # More latent variables than the centred data's rank make PLS divide by zero (NaN coefficients).
        # The tolerance is relative to the spectra themselves: identical spectra leave only rounding noise.
        singular = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
        rank = int(np.sum(singular > 1e-9 * max(float(np.linalg.norm(X)), np.finfo(float).tiny)))
        k = min(self.n_components, rank)
        if 0 < k < self.n_components:
            notes.append(f"n_components lowered from {self.n_components} to {k} (rank of the centred spectra)")
        if k == 0:
            notes.append("the spectra are all identical: nothing discriminates the groups")
            coefficients = np.zeros(X.shape[1])
        else:
            pls = PLSRegression(n_components=k, scale=self.scale).fit(X, y)
            coefficients = np.asarray(pls.coef_, dtype=float).reshape(-1)
        largest = float(np.max(np.abs(coefficients)))
        threshold = self.threshold * largest if self.threshold_mode == "relative" else self.threshold
        if largest == 0:
            notes.append("all PLS coefficients are zero: the groups do not differ in these spectra")
        mask = (np.abs(coefficients) >= threshold) & (largest > 0)
        axis = data.wavenumbers
        rows = []
        for first, last in contiguous_runs(mask):
            if axis[last] - axis[first] < self.min_width_cm:
                mask[first : last + 1] = False
                continue
            top = first + int(np.argmax(np.abs(coefficients[first : last + 1])))
            rows.append(
                {
                    "region": len(rows),
                    "start_cm": float(axis[first]),
                    "end_cm": float(axis[last]),
                    "width_cm": float(axis[last] - axis[first]),
                    "peak_cm": float(axis[top]),
                    "coefficient": float(coefficients[top]),
                    "favours": names[1] if coefficients[top] > 0 else names[0],
                }
            )
        if not rows:
            notes.append(f"no coefficient reaches the threshold {threshold:.3g}")
        means = np.vstack([X[y == 0].mean(axis=0), X[y == 1].mean(axis=0)])
        return RegionResult(
            names,
            members,
            axis,
            coefficients,
            threshold,
            mask,
            pd.DataFrame(rows, columns=REGION_COLUMNS),
            means,
            counts,
            notes,
        )


def peaks_in_regions(result: RegionResult, peaks: pd.DataFrame, tolerance_cm: float = 0.0) -> pd.DataFrame:
    """The peaks (a peak table with ``centre_cm``) whose centre lies in a discriminating region, with its number."""
    if peaks.empty:
        return peaks.assign(region=pd.Series(dtype=int))
    region = result.region_of(peaks["centre_cm"].to_numpy(float), tolerance_cm)
    return peaks.assign(region=region)[region >= 0].reset_index(drop=True)


def significant_peaks(
    result: RegionResult,
    analysis: PeakCharacterization,
    bands: BandLookup | None = None,
    tolerance_cm: float = 0.0,
) -> tuple[pd.DataFrame, PeakResult]:
    """The most significant peaks (seed §3.5.4.3): peaks of either group mean inside a discriminating region.

    ``analysis`` characterizes both group means; peaks whose centre lies in a region (widened by
    ``tolerance_cm``) are kept with their ``region`` number and, given ``bands``, the ``components`` that
    have a band there. Returns that table and the full characterization of the two means (for plots).
    """
    characterized = PeakResult(
        [
            analysis.characterize(result.wavenumbers, mean, name)
            for name, mean in zip(result.groups, result.means, strict=True)
        ]
    )
    table = peaks_in_regions(result, characterized.table(), tolerance_cm)
    if bands is not None:
        table = bands.table().annotate(table, bands.tolerance_cm)
    return table, characterized
