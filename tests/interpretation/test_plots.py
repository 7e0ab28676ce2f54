"""Every plot component renders a non-empty image whose pixels depend on the data; colours are stable."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.image import imread
from omegaconf import OmegaConf

from sensorbot.experiments.base import RunContext
from sensorbot.experiments.reporting import log_evaluation_plots
from sensorbot.registry import ANALYSIS, PLOT, build
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.peak_characterization import PeakCharacterization
from sensorbot.spectra.plots.base import GroupColors, PlotInputs, PlotSkipped

from .conftest import group_pair

PLOTS = [
    "spectra",
    "group_means",
    "mean_difference",
    "pca_loadings",
    "lda_coefficients",
    "score_scatter",
    "confusion_matrix",
    "pie_charts",
    "fitted_peaks",
    "discriminating_regions",
    "peak_lookup",
]


def make_inputs(data: SpectralSet, predicted: np.ndarray) -> PlotInputs:
    """Inputs as an experiment builds them: raw = processed + a sloping background, lazy providers."""
    slope = 0.5 + 1e-3 * (data.wavenumbers - data.wavenumbers[0])
    raw = SpectralSet(data.wavenumbers, data.intensities + slope, data.labels, data.metadata)
    inputs = PlotInputs(data, GroupColors(data.labels), raw)
    analysis = PeakCharacterization(min_height_fraction=0.05, method="least_squares")

    def background_of(rows: np.ndarray):
        return raw.wavenumbers, raw.intensities[rows], np.tile(slope, (len(rows), 1))

    inputs.providers.update(
        evaluation=lambda: (data.labels, predicted),
        peak_analysis=lambda: analysis,
        peaks=lambda: analysis.analyse(data),
        bands=lambda: build(ANALYSIS, {"name": "band_lookup"}),
        regions=lambda: build(ANALYSIS, {"name": "discriminating_regions", "groups": {"A": ["A"], "B": ["B"]}}).analyse(
            data
        ),
        background=lambda: background_of,
    )
    return inputs


def pixels(figure) -> np.ndarray:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=60)
    buffer.seek(0)
    return imread(buffer)


@pytest.fixture(scope="module")
def two_renders() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    first = group_pair(n=8, extra_group=True, seed=1)
    second = group_pair(n=8, extra_group=True, seed=2)
    second.intensities[second.labels == "C"] *= 1.6  # the data change: a group gets stronger ...
    truth = first.labels
    predicted_first = truth.copy()
    predicted_second = truth.copy()
    predicted_second[::3] = "A"  # ... and the classifier makes mistakes
    renders = {}
    for name in PLOTS:
        plot = build(PLOT, {"name": name}, where=f"plot.{name}")
        renders[name] = (
            pixels(plot.render(make_inputs(first, predicted_first))),
            pixels(plot.render(make_inputs(second, predicted_second))),
        )
    return renders


def test_every_plot_is_registered() -> None:
    assert set(PLOTS) <= set(PLOT.names())


@pytest.mark.parametrize("name", PLOTS)
def test_plot_renders_and_depends_on_the_data(two_renders, name: str) -> None:
    first, second = two_renders[name]
    assert first.ndim == 3 and first.shape[0] > 100 and first.shape[1] > 100
    assert first[..., :3].std() > 0.02, "the image is (nearly) blank"
    if first.shape == second.shape:
        assert np.abs(first - second).mean() > 1e-4, "the image does not change with the data"


def test_score_scatter_axes_choice_changes_the_picture() -> None:
    data = group_pair(n=8, extra_group=True)
    inputs = make_inputs(data, data.labels)
    one = pixels(build(PLOT, {"name": "score_scatter", "space": "pca", "x": 1, "y": 2}).render(inputs))
    other = pixels(build(PLOT, {"name": "score_scatter", "space": "pca", "x": 2, "y": 3}).render(inputs))
    assert one.shape != other.shape or np.abs(one - other).mean() > 1e-4
    lda = build(PLOT, {"name": "score_scatter", "space": "lda", "x": 1, "y": 2}).render(inputs)
    assert lda.axes[0].get_xlabel().startswith("Discriminant function 1")
    # two groups have one discriminant function: drawn as a strip, not refused
    pair = make_inputs(group_pair(n=8), group_pair(n=8).labels)
    strip = build(PLOT, {"name": "score_scatter", "space": "lda"}).render(pair)
    assert "only 1 component" in strip.axes[0].get_ylabel()
    with pytest.raises(PlotSkipped, match="x=9"):
        build(PLOT, {"name": "score_scatter", "space": "lda", "x": 9}).render(inputs)


def test_axes_have_units_and_legends_name_groups() -> None:
    data = group_pair(n=8, extra_group=True)
    inputs = make_inputs(data, data.labels)
    figure = build(PLOT, {"name": "group_means", "interval": "sem"}).render(inputs)
    ax = figure.axes[0]
    assert "cm$^{-1}$" in ax.get_xlabel() and "a.u." in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["A (n=8)", "B (n=8)", "C (n=8)"]
    assert "SEM" in ax.get_title()
    lines = {line.get_label(): line.get_color() for line in ax.get_lines()}
    assert lines["A (n=8)"] == inputs.colors["A"]
    # the same group keeps its colour in another plot of the run
    pies = build(PLOT, {"name": "lda_coefficients"}).render(inputs)
    colours = {line.get_label(): line.get_color() for line in pies.axes[0].get_lines()}
    assert colours["C"] == inputs.colors["C"]


def test_group_colours_are_stable_and_distinct() -> None:
    colors = GroupColors(["b", "a", "c", "a"])
    again = GroupColors(["c", "b", "a"])
    assert colors.as_dict() == again.as_dict()
    assert len(set(colors.as_dict().values())) == 3
    many = GroupColors([f"g{i}" for i in range(25)])
    assert len(set(many.as_dict().values())) == 25
    pinned = GroupColors(["x", "y"], {"y": "red"})
    assert pinned["y"] == "#ff0000" and pinned["x"] != "#ff0000"
    assert pinned["new"] == pinned["new"]


def test_missing_inputs_skip_with_a_reason() -> None:
    data = group_pair(n=8, extra_group=True)
    bare = PlotInputs(data, GroupColors(data.labels))
    for name in ("confusion_matrix", "pie_charts", "fitted_peaks", "discriminating_regions", "peak_lookup"):
        with pytest.raises(PlotSkipped, match="needs"):
            build(PLOT, {"name": name}).render(bare)
    with pytest.raises(PlotSkipped, match="not in the data"):
        build(PLOT, {"name": "group_means", "groups": ["A", "Z"]}).render(bare)
    with pytest.raises(PlotSkipped, match="no raw spectra"):
        build(PLOT, {"name": "spectra", "show": "raw"}).render(bare)
    # processed only, when there is no preprocessing: one panel
    assert len(build(PLOT, {"name": "spectra"}).render(bare).axes) == 1


def test_peak_lookup_annotates_chosen_positions() -> None:
    data = group_pair(n=4)
    inputs = make_inputs(data, data.labels)
    figure = build(PLOT, {"name": "peak_lookup", "group": "B", "positions": [1004.0, 1240.0, 1700.0]}).render(inputs)
    texts = [t.get_text() for t in figure.axes[0].texts]
    assert any(t.startswith("1004: phenylalanine") for t in texts)
    assert any(t.startswith("1240: ") and "amide III" in t for t in texts)  # polycarbonate (1236) is nearer
    assert any(t.startswith("1700: no band") for t in texts)


def test_log_evaluation_plots_writes_png_and_svg(tmp_path) -> None:
    ctx = RunContext(cfg=OmegaConf.create({}), output_dir=tmp_path)
    truth = np.array(["a", "a", "b", "b", "c"])
    predicted = np.array(["a", "b", "b", "b", "a"])
    paths = log_evaluation_plots(ctx, truth, predicted, prefix="loo")
    names = sorted(p.name for p in paths)
    assert names == ["loo_confusion_matrix.png", "loo_confusion_matrix.svg", "loo_pie_charts.png", "loo_pie_charts.svg"]
    for path in paths:
        assert path.parent == tmp_path / "figures" and path.stat().st_size > 1000
    assert log_evaluation_plots(ctx, np.array([]), np.array([])) == []
    with pytest.raises(ValueError, match="one length"):
        log_evaluation_plots(ctx, truth, predicted[:2])


def _extent(artist, renderer):
    return artist.get_window_extent(renderer)


def _inspect(figure) -> list[str]:
    """Problems of a drawn figure: unlabelled axes, a legend over a data area, empty or all-NaN series."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    problems = []
    data_axes = [ax for ax in figure.axes if ax.axison and ax.get_xticks().size and ax.get_label() != "<colorbar>"]
    legends = [ax.get_legend() for ax in figure.axes if ax.get_legend() is not None] + list(figure.legends)
    for i, ax in enumerate(data_axes):
        shares_x = [other for other in data_axes if other is not ax and ax.get_shared_x_axes().joined(ax, other)]
        # A panel of a shared-x column needs its x label on the bottom panel only.
        if not ax.get_xlabel() and not any(other.get_xlabel() for other in shares_x):
            problems.append(f"axes {i}: no x label")
        if not ax.get_ylabel():
            problems.append(f"axes {i}: no y label")
        area = _extent(ax, renderer)
        for legend in legends:
            if legend.get_window_extent(renderer).overlaps(area):
                problems.append(f"axes {i}: a legend lies over its data area")
        for line in ax.get_lines():
            x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
            if x.size == 0 and line.get_label().startswith("_"):
                problems.append(f"axes {i}: an empty line that is no legend entry")
            if x.size and not np.isfinite(y).any():
                problems.append(f"axes {i}: line {line.get_label()!r} has no finite point")
    return problems


@pytest.mark.parametrize("name", sorted(PLOT.names()))
def test_every_registered_plot_has_labels_outside_legends_and_no_empty_series(name: str) -> None:
    data = group_pair(n=8, extra_group=True)
    predicted = data.labels.copy()
    predicted[::4] = "A"
    figure = build(PLOT, {"name": name}, where=f"plot.{name}").render(make_inputs(data, predicted))
    assert _inspect(figure) == []
    texts = [t for ax in figure.axes for t in ax.texts if t.get_text()]
    renderer = figure.canvas.get_renderer()  # the Agg canvas _inspect attached
    boxes = [t.get_window_extent(renderer) for t in texts]
    overlapping = [(a.get_text(), b.get_text()) for i, a in enumerate(texts) for j, b in enumerate(texts)
                   if i < j and boxes[i].overlaps(boxes[j])]  # fmt: skip
    assert overlapping == [], f"labels overlap: {overlapping[:3]}"


def test_the_inspection_catches_a_legend_over_data_missing_labels_and_empty_series() -> None:
    from sensorbot.spectra.plots.base import new_figure

    figure, ax = new_figure()
    ax.plot(AXIS_FOR_CHECK, np.sin(AXIS_FOR_CHECK), label="data")
    ax.plot([], [])  # an empty series that is no legend proxy
    ax.plot(AXIS_FOR_CHECK, np.full(AXIS_FOR_CHECK.size, np.nan), label="all NaN")
    ax.set_xlabel("Raman shift (cm$^{-1}$)")
    ax.legend(loc="upper right")
    problems = _inspect(figure)
    assert "axes 0: no y label" in problems and "axes 0: a legend lies over its data area" in problems
    assert "axes 0: an empty line that is no legend entry" in problems
    assert "axes 0: line 'all NaN' has no finite point" in problems


AXIS_FOR_CHECK = np.linspace(0.0, 10.0, 50)
