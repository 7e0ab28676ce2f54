"""Figures of spectra, models, evaluations and interpretations (seed §3.5.5, Figs. 3.5–3.9); registry ``plot``.

Every plot is a registered ``plot`` component with typed parameters (usable from ``conf/plot/*.yaml``):
``render(inputs) -> matplotlib Figure`` draws from :class:`~sensorbot.spectra.plots.base.PlotInputs`.
Figures are made with ``matplotlib.figure.Figure`` (Agg canvas, no pyplot state), so rendering is safe in
tests and servers. Experiments log figures as PNG (MLflow) and SVG with
:func:`sensorbot.experiments.reporting.save_figure`.
"""
