"""What plots draw from, how groups get their colours, and how figures are saved (seed §3.5.5).

- :class:`GroupColors`: one colour per group name, fixed for the whole run (built once from every label
  of the dataset), so a group looks the same in every figure.
- :class:`PlotInputs`: the spectra to draw plus results that only some plots need (an evaluation, peak
  characterization, discriminating regions, the band table). Costly results are *providers*, computed on
  the first request and cached, so a run pays only for the figures it asks for. A plot asking for
  something the run cannot provide raises :class:`PlotSkipped` with the reason, which the experiment
  records instead of failing.
- :class:`Plot`: the base class of registered ``plot`` components: ``render(inputs) -> Figure``.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from sensorbot.spectra.model import SpectralSet

log = logging.getLogger(__name__)

WAVENUMBER_LABEL = "Raman shift (cm$^{-1}$)"
INTENSITY_LABEL = "Intensity (a.u.)"
# Spectrum plots start here by default: below it lies the laser-line filter's edge, whose slope would
# dominate the y range (as the peak search, peaks.search_start_cm).
VALID_START_CM = 150.0


def legend_outside(ax: Any, **kwargs: Any) -> Any:
    """A legend to the right of the axes, never over the data (figure layout makes room for it)."""
    options = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0, "fontsize": "small"}
    return ax.legend(**{**options, **kwargs})


def valid_range(wavenumbers: np.ndarray, start_cm: float | None) -> np.ndarray:
    """Mask of the axis at or above ``start_cm`` (everything when None or when that would leave < 2 points)."""
    x = np.asarray(wavenumbers, dtype=float)
    if start_cm is None:
        return np.ones(x.shape, dtype=bool)
    mask = x >= start_cm
    return mask if mask.sum() >= 2 else np.ones(x.shape, dtype=bool)


def stack_offsets(curves: list[np.ndarray], stack: bool) -> list[float]:
    """Vertical offsets that separate curves (1.1 × the largest range) when ``stack``; zeros otherwise."""
    if not stack or not curves:
        return [0.0] * len(curves)
    step = 1.1 * max(float(np.nanmax(c) - np.nanmin(c)) for c in curves)
    return [-i * step for i in range(len(curves))]


def place_labels(ax: Any, texts: list[Any], avoid: tuple[np.ndarray, np.ndarray] | None = None, **kwargs: Any) -> None:
    """Move ``texts`` apart so that none overlaps another or the points ``avoid`` (x, y in data units, e.g.
    a drawn spectrum), with leader lines to their anchors (adjustText)."""
    if not texts:
        return
    from adjustText import adjust_text

    if avoid is not None:
        x, y = (np.asarray(a, dtype=float) for a in avoid)
        step = max(1, x.size // 400)  # the repulsion is pairwise: a few hundred points outline a curve
        kwargs.update(x=x[::step], y=y[::step])
    adjust_text(texts, ax=ax, arrowprops={"arrowstyle": "-", "color": "0.5", "lw": 0.5}, **kwargs)


class PlotSkipped(Exception):
    """A plot cannot be drawn from this run's inputs (e.g. no evaluation); the message says why."""


def _palette() -> list[str]:
    """Distinct colours: tab10, then the dark and mid shades of tab20b/tab20c (20+ groups before repeating)."""
    colours = [to_hex(c) for c in colormaps["tab10"].colors]
    for name in ("tab20b", "tab20c"):
        cmap = colormaps[name].colors
        colours += [to_hex(cmap[i]) for i in range(0, 20, 4)] + [to_hex(cmap[i]) for i in range(2, 20, 4)]
    return colours


class GroupColors:
    """Stable group → colour mapping: groups in sorted order get the palette's colours in turn.

    ``overrides`` (group → any matplotlib colour) pin chosen groups; names first met later (e.g. a
    predicted class absent from the data) get the next free colour, and keep it.
    """

    def __init__(self, groups: Iterable[str], overrides: Mapping[str, str] | None = None) -> None:
        self._palette = _palette()
        self._colors: dict[str, str] = {}
        for name, colour in (overrides or {}).items():
            self._colors[str(name)] = to_hex(colour)
        for name in sorted({str(g) for g in groups}):
            self[name]

    def __getitem__(self, group: str) -> str:
        group = str(group)
        if group not in self._colors:
            used = set(self._colors.values())
            free = [c for c in self._palette if c not in used]
            self._colors[group] = free[0] if free else to_hex(colormaps["turbo"]((len(self._colors) * 0.61803) % 1.0))
        return self._colors[group]

    def as_dict(self) -> dict[str, str]:
        return dict(self._colors)


@dataclass
class PlotInputs:
    """The data of a run's figures.

    ``spectra``: what the plots show (preprocessed), labels = groups; ``colors``: the run's group colours;
    ``raw``: the same spectra before preprocessing (same rows; possibly another axis) or None;
    ``providers``: name → zero-argument callable computing an optional result on first use. Names used by
    the built-in plots: ``evaluation`` (``(truth, predicted)`` label arrays), ``peaks``
    (:class:`~sensorbot.spectra.peak_characterization.PeakResult` of the group means), ``peak_analysis`` (the
    :class:`~sensorbot.spectra.peak_characterization.PeakCharacterization` component), ``regions``
    (:class:`~sensorbot.spectra.discriminating_regions.RegionResult`), ``significant_peaks`` (the table of
    :func:`~sensorbot.spectra.discriminating_regions.significant_peaks`), ``bands`` (a
    :class:`~sensorbot.spectra.band_lookup.BandLookup`), ``background`` (callable
    ``rows -> (axis, input, background)``).
    A provider may raise :class:`PlotSkipped` to say why it cannot deliver.
    """

    spectra: SpectralSet
    colors: GroupColors
    raw: SpectralSet | None = None
    providers: dict[str, Callable[[], Any]] = field(default_factory=dict)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def need(self, name: str, plot: str) -> Any:
        """The result ``name`` (computed once), or :class:`PlotSkipped` naming what ``plot`` lacks."""
        if name not in self._cache:
            if name not in self.providers:
                raise PlotSkipped(f"plot {plot!r} needs {name!r}, which this experiment does not provide")
            self._cache[name] = self.providers[name]()
        return self._cache[name]

    def groups(self, wanted: Iterable[str] | None, plot: str) -> list[str]:
        """The groups to draw: ``wanted`` (checked against the data) or every group, sorted."""
        present = self.spectra.classes
        if wanted is None:
            return present
        wanted = [str(g) for g in wanted]
        missing = [g for g in wanted if g not in present]
        if missing:
            raise PlotSkipped(f"plot {plot!r}: groups {missing} are not in the data (groups: {', '.join(present)})")
        return wanted


class Plot(ABC):
    """Base class of registered ``plot`` components; ``title`` (None = a default title) is every plot's."""

    title: str | None = None

    @abstractmethod
    def render(self, inputs: PlotInputs) -> Figure:
        """Draw the figure from ``inputs``; raise :class:`PlotSkipped` when the inputs lack something."""

    @property
    def plot_name(self) -> str:
        return getattr(type(self), "registered_name", type(self).__name__)

    def heading(self, default: str) -> str:
        return self.title if self.title is not None else default


def new_figure(rows: int = 1, cols: int = 1, width: float = 9.0, height: float = 5.0, **kwargs: Any) -> tuple:
    """A figure (Agg canvas, no pyplot) and its axes array (squeezed like ``plt.subplots``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)  # a renderer for label placement (adjustText) before the figure is saved
    axes = figure.subplots(rows, cols, squeeze=True, **kwargs)
    return figure, axes


def finite_rows(data: SpectralSet) -> np.ndarray:
    """Mask of spectra without NaN/inf (failed preprocessing rows are NaN; they are left out of statistics)."""
    return np.isfinite(data.intensities).all(axis=1)
