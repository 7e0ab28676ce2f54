"""What the guidance experiments (``guidance_phantom``, ``guidance_session``) share: the parameters of the rig
(:class:`GuidanceRig`), emulator-backed drivers, the fiducial registration and the spectral classifier."""

from __future__ import annotations

import logging
from typing import Annotated, Any

from sensorbot.experiments.base import RunContext
from sensorbot.guidance.live_view import LiveViewSettings
from sensorbot.guidance.openigtlink import DEFAULT_MAX_BODY_BYTES
from sensorbot.registry import ConfigError
from sensorbot.registry.checks import check_model_file, check_port
from sensorbot.registry.declare import Doc, Ge, Unit, declared

log = logging.getLogger(__name__)

DEFAULT_TRAIN = {"water": ["FW", "ref"]}
DEFAULT_SERVE = {"water": ["SW"]}
DEFAULT_AXIS_CM1 = [210.0, 3190.0, 4.0]


@declared
class GuidanceRig:
    """The parameters both guidance experiments take (seed ch. 4): the classifier (``model_uri``, or one
    trained on ``train`` resampled to ``axis_cm1``), the world (``serve``: spectra the emulated spectrometer
    serves; ``image_in_base``: the image frame in the robot base, ``{xyz mm, euler_zyz rad}``; ``ee_t_rp``:
    the probe tip in the end effector, 4x4 mm), the fiducial ``registration`` component, the tolerances,
    and the streams (OpenIGTLink port and message limit, the browser ``live_view``). A null
    ``train``/``serve``/``axis_cm1``/``registration`` takes the default shown by :data:`DEFAULT_TRAIN`,
    :data:`DEFAULT_SERVE`, :data:`DEFAULT_AXIS_CM1` and the ``fiducial`` registration."""

    model_uri: Annotated[str, Doc("MLflow model URI, run id or .skops file")] | None = None
    train: dict[str, Any] | None = None
    serve: dict[str, Any] | None = None
    axis_cm1: list[float] | None = None
    image_in_base: dict[str, Any] | None = None
    ee_t_rp: Annotated[
        list[list[float]] | None,
        Doc("probe tip in the robot's tool frame (4x4, mm); null: seed Eq. 4.3 (session), the tool frame (phantom)"),
    ] = None
    registration: dict[str, Any] | None = None
    still_tolerance_mm: Annotated[float, Ge(0), Unit("mm"), Doc("tip motion during an acquisition")] = 0.2
    material_tolerance_mm: Annotated[float, Ge(0), Unit("mm"), Doc("reach of a material's surface")] = 0.5
    min_signal_counts: Annotated[float, Ge(0), Unit("counts"), Doc("weaker spectra place no marker")] = 200.0
    igtl_port: int = 0
    live_view: dict[str, Any] | None = None
    igtl_max_body_bytes: Annotated[
        int, Ge(1), Unit("bytes"), Doc("an incoming OpenIGTLink message declaring a larger body drops its client")
    ] = DEFAULT_MAX_BODY_BYTES

    def check_relations(self) -> None:
        check_port("igtl_port", self.igtl_port)
        check_model_file("model_uri", self.model_uri)
        LiveViewSettings.from_node(self.live_view)

    @property
    def train_filter(self) -> dict[str, Any]:
        return self.train or DEFAULT_TRAIN

    @property
    def serve_filter(self) -> dict[str, Any]:
        return self.serve or DEFAULT_SERVE

    @property
    def model_axis_cm1(self) -> list[float]:
        return self.axis_cm1 or DEFAULT_AXIS_CM1

    @property
    def registration_node(self) -> dict[str, Any]:
        return self.registration or {"name": "fiducial"}

    @property
    def live_view_settings(self) -> LiveViewSettings:
        return LiveViewSettings.from_node(self.live_view)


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
