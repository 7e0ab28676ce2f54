"""What the guidance experiments (``guidance_phantom``, ``guidance_session``) compose alike from their config:
emulator-backed drivers, the fiducial registration and the spectral classifier."""

from __future__ import annotations

import logging
from typing import Any

from sensorbot.experiments.base import RunContext
from sensorbot.registry import ConfigError

log = logging.getLogger(__name__)


def emulated_driver(ctx: RunContext, key: str, url: str) -> Any:
    """The driver configured at ``key`` (``conf/device/*.yaml``), connected to an emulator at ``url``.

    These experiments simulate the world (what the probe touches, where the tools are), which only
    emulators can follow, so a configured ``url`` is refused rather than silently ignored.
    """
    node = dict(ctx.node(key))
    if node.get("url"):
        raise ConfigError(
            f"{key}.url: {node['url']!r} — this experiment drives emulated devices in a simulated world; "
            f"leave url empty"
        )
    node["url"] = url
    return ctx.build_node("device", node, where=key)


def registration_component(ctx: RunContext, node: dict[str, Any]) -> Any:
    """The fiducial registration configured at ``task.registration`` (a ``registration`` component)."""
    return ctx.build_node("registration", node, where="task.registration")


def spectral_model(
    ctx: RunContext, data: Any, model_uri: str | None, train: dict[str, Any], axis_cm1: list[float]
) -> Any:
    """The spectral classifier: the configured model (MLflow URI, run id or ``.skops`` file, as for
    ``raman_classify``), or one trained here on the ``train`` spectra of ``data`` resampled to
    ``axis_cm1`` (``[start, stop, step]`` cm⁻¹) with the run's preprocess, feature and classifier."""
    if model_uri:
        from sensorbot.experiments.raman_classify import load_model

        return load_model(model_uri, ctx.tracking_uri, key="task.model_uri")
    from sensorbot.experiments.reporting import build_pipeline
    from sensorbot.spectra.binning import resample
    from sensorbot.spectra.model import SpectralSet
    from sensorbot.spectra.model_bundle import fit_spectral_model

    chosen = data.subset(data.where(**train))
    start, stop, step = axis_cm1
    axis, X, report = resample(chosen.wavenumbers, chosen.intensities, start, stop, step, mode="interpolate")
    chosen = chosen.subset(report.kept)
    training = SpectralSet(axis, X, chosen.labels, chosen.metadata.reset_index(drop=True))
    model, failures = fit_spectral_model(
        training, build_pipeline(ctx), ctx.build("feature"), ctx.build("classifier"), {"train": train}
    )
    if failures:
        log.warning("%d training spectra failed preprocessing and were left out", len(failures))
    return model
