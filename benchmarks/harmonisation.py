"""Issue 18 goals: instruments that agree after calibration, and tuning that does not leak.

Parts (``--parts``, default all):

- ``wavenumber``: every ramanchada2 polystyrene spectrum whose instrument has a Neon spectrum, the five
  ASTM E1840 bands (620.9, 1001.4, 1031.8, 1155.3, 1602.3 cm⁻¹) before and after sensorbot's Neon +
  silicon calibration (conf/experiment/instrument_calibration.yaml settings), per file; goal: all within
  ±1.0 cm⁻¹, RMS ≤ 0.5 cm⁻¹. Peer: ramanchada2's ``CalibrationModel.calibration_model_factory`` (Neon +
  Si, its defaults) on the same arrays. ramanchada2 would downgrade pandas in sensorbot's environment, so
  it lives in ``.venv-peer`` and runs as a subprocess of this script (benchmarks/harmonisation_peer.py)
  on the arrays this process wrote; its silicon spectra are cropped to 420–620 cm⁻¹ (on full spectra its
  Pearson-IV fits of every minor peak ran for over five minutes). Band positions before, ours and the
  peer's are measured by the same fit: Gaussian–Lorentzian peaks on a line, overlapping bands together
  (``BAND_GROUPS``). Timings: fitting all calibrations, ours and the peer's.
- ``intensity``: band-height ratios 620.9/1001.4 and 1602.3/1001.4 of the polystyrene spectra of the
  instruments of one laser wavelength that have an SRM spectrum, their coefficient of variation across
  instruments before and after the SRM correction; goal: after ≤ half of before. Where two of those
  instruments also measured one LED model (the CHARISMA LED standards), the LED's counts on the one over
  those on the other give the ratio of their responses a second time, beside the SRM's and the ratio of
  their polystyrene band ratios: what a response correction can and cannot move.
- ``nested``: mouse colon, normal vs abnormal, nested leave-one-mouse-out over the search space of
  conf/evaluator/nested_mouse_colon.yaml (derivative order, baseline, normalisation, classifier), with
  the best non-nested figure of the same search; goal: outer balanced accuracy ≥ 0.85.
- ``rampp``: RaMPP fresh water + references → sea water with LDA, SVM and MLP on one pipeline
  (conf/experiment/raman_evaluate_rampp.yaml: the biofilm's polyene bands excluded, then SNV), beside the
  earlier SNV-only pipeline; goal: all ≥ 0.99. The excluded bands were placed after the sea-water spectra
  that SNV-only misclassified had been looked at, so the sea-water figure of that pipeline is not an
  independent test.

Prints absolute figures and the load average (``os.getloadavg``). Not a test: the machine is shared.

    .venv/bin/python benchmarks/harmonisation.py [--parts wavenumber,intensity,nested,rampp] [--space JSON]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import OmegaConf
from scipy.optimize import least_squares

from sensorbot.declared_defaults import declared_defaults, load_option
from sensorbot.experiments.base import RunContext
from sensorbot.registry import DATASET, EVALUATOR, EXPERIMENT, build
from sensorbot.spectra.instrument.instruments import calibrate_groups, group_name
from sensorbot.spectra.instrument.intensity_calibration import IntensitySettings, smooth_standard
from sensorbot.spectra.instrument.wavenumber_calibration import WavenumberSettings
from sensorbot.spectra.peak_characterization import gaussian_lorentzian

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
PEER_PYTHON = REPO / ".venv-peer" / "bin" / "python"
ASTM_E1840 = np.array([620.9, 1001.4, 1031.8, 1155.3, 1602.3])


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


# Each band is fitted together with the bands that overlap it at 5-10 cm^-1 resolution (ASTM E1840's 1583.1
# beside 1602.3): a band fitted alone is pulled towards its neighbour, 1001.4 up and 1031.8 down by ~0.5 cm^-1.
BAND_GROUPS = (((620.9,), 18.0), ((1001.4, 1031.8), 18.0), ((1155.3,), 14.0), ((1583.1, 1602.3), 16.0))


def fit_bands(x: np.ndarray, y: np.ndarray, centres: list[float], pad: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and heights of overlapping bands: Gaussian–Lorentzian peaks (seed Eq. 3.1, one Gaussian
    fraction for all) on a line, fitted by
    ``scipy.optimize.least_squares`` over ``centres ± pad``; a centre that ends at its ± 4 cm⁻¹ bound is NaN."""
    window = (x >= centres[0] - pad) & (x <= centres[-1] + pad)
    xs, ys, k = x[window], y[window], len(centres)
    if xs.size < 3 * k + 4:
        return np.full(k, np.nan), np.full(k, np.nan)
    scale = max(float(np.ptp(ys)), 1e-12)
    yn = (ys - ys.min()) / scale
    start = np.r_[[max(float(np.interp(c, xs, yn)) - min(yn[0], yn[-1]), 0.01) for c in centres], centres]
    start = np.r_[start, [4.0] * k, 0.5, yn.min(), 0.0]
    lower = np.r_[[0.0] * k, [c - 4 for c in centres], [0.8] * k, 0.0, -np.inf, -np.inf]
    upper = np.r_[[np.inf] * k, [c + 4 for c in centres], [20.0] * k, 1.0, np.inf, np.inf]
    middle = float(xs.mean())

    def residual(p: np.ndarray) -> np.ndarray:
        peaks = sum(gaussian_lorentzian(xs, p[j], p[k + j], p[2 * k + j], p[3 * k]) for j in range(k))
        return p[-2] + p[-1] * (xs - middle) + peaks - yn

    p = least_squares(residual, start, bounds=(lower, upper)).x
    position = p[k : 2 * k]
    inside = (position > lower[k : 2 * k] + 1e-3) & (position < upper[k : 2 * k] - 1e-3)
    return np.where(inside, position, np.nan), p[:k] * scale


def bands(axis: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions − ASTM E1840 (cm⁻¹) and heights of the five polystyrene bands (``BAND_GROUPS`` fits, each
    window placed by the offset of the 1001.4 maximum, so that an uncalibrated axis is measured too)."""
    near = np.abs(axis - 1001.4) < 10
    offset = float(axis[near][np.argmax(y[near])]) - 1001.4
    found: dict[float, tuple[float, float]] = {}
    for centres, pad in BAND_GROUPS:
        position, height = fit_bands(axis, y, [c + offset for c in centres], pad)
        found |= {c: (p, h) for c, p, h in zip(centres, position, height, strict=True)}
    fits = np.array([found[c] for c in ASTM_E1840])
    return fits[:, 0] - ASTM_E1840, fits[:, 1]


def meets_goal(errors: np.ndarray) -> bool:
    """All five bands found, each within ±1.0 cm⁻¹ of ASTM E1840, RMS ≤ 0.5 cm⁻¹."""
    return bool(np.all(np.abs(errors) <= 1.0)) and float(np.sqrt(np.mean(errors**2))) <= 0.5


def calibration_task() -> dict[str, Any]:
    """The task node of ``experiment=instrument_calibration`` as composed: declared defaults, then the file's values."""
    own = yaml.safe_load((REPO / "conf" / "experiment" / "instrument_calibration.yaml").read_text())["task"]
    return declared_defaults("experiment", "instrument_calibration") | own


def calibrate(spectra: list) -> tuple[dict, float]:
    task = calibration_task()
    start = time.perf_counter()
    groups = calibrate_groups(
        spectra,
        task["group_by"],
        task["neon"],
        task["silicon"],
        task["srm"],
        WavenumberSettings(**task["wavenumber"]),
        IntensitySettings(**task["intensity"]),
        task["share_wavenumber"],
        task["zero_by"],
    )
    return groups, time.perf_counter() - start


def run_peer(cases: list[dict[str, Any]]) -> tuple[dict[str, np.ndarray], float] | None:
    if not PEER_PYTHON.exists():
        print(f"peer: {PEER_PYTHON} not found (python -m venv .venv-peer && .venv-peer/bin/pip install ramanchada2)")
        return None
    with tempfile.TemporaryDirectory() as tmp:
        arrays = {}
        for i, c in enumerate(cases):
            for key in ("neon", "silicon", "sample"):
                arrays[f"{i}_{key}_x"], arrays[f"{i}_{key}_y"] = c[key]
            arrays[f"{i}_laser"] = np.array(c["laser"])
        np.savez(Path(tmp) / "in.npz", **arrays)
        proc = subprocess.run(
            [str(PEER_PYTHON), str(REPO / "benchmarks" / "harmonisation_peer.py"), tmp, str(len(cases))],
            capture_output=True,
            text=True,
            timeout=3000,
        )
        if proc.returncode != 0:
            print("peer failed:", proc.stderr[-2000:])
            return None
        out = np.load(Path(tmp) / "out.npz")
        return {k: out[k] for k in out.files}, float(json.loads(proc.stdout.strip().splitlines()[-1])["seconds"])


def wavenumber_part(spectra: list, groups: dict, seconds: float) -> None:
    task = calibration_task()
    print(f"\n== wavenumber calibration (ours: all {len(groups)} groups fitted in {seconds:.1f} s; {load()})")
    cases, rows = [], []
    for s in spectra:
        if s.metadata["material"] != "polystyrene":
            continue
        g = groups.get(group_name(s.metadata, task["group_by"]))
        if g is None or g.wavenumber is None:
            continue
        donor = [x for x in spectra if group_name(x.metadata, task["group_by"]) == g.wavenumber_from]
        neon = next(x for x in donor if Path(str(x.metadata["source"])).name == Path(g.wavenumber.neon_file).name)
        own = [x for x in spectra if group_name(x.metadata, task["group_by"]) == g.group]
        silicon = [x for x in own if x.metadata["material"] == "silicon"] or [
            x for x in donor if x.metadata["material"] == "silicon"
        ]
        si = silicon[0]
        keep = (si.wavenumbers > 420) & (si.wavenumbers < 620)
        before, _ = bands(s.wavenumbers, s.intensities)
        after, _ = bands(*g.wavenumber.calibrate_spectrum(s.wavenumbers, s.intensities))
        rows.append((g.group, s.metadata["name"], before, after))
        cases.append(
            {
                "neon": (neon.wavenumbers, neon.intensities),
                "silicon": (si.wavenumbers[keep], si.intensities[keep]),
                "sample": (s.wavenumbers, s.intensities),
                "laser": float(s.metadata["laser_wl"]),
            }
        )
    peer = run_peer(cases)
    print("group | file | before (cm^-1: 620.9 1001.4 1031.8 1155.3 1602.3) | ours | peer | RMS ours / peer")
    passed = {"before": 0, "ours": 0, "peer": 0}
    ours_rms, peer_rms = [], []
    for i, (group, name, before, after) in enumerate(rows):
        rms = float(np.sqrt(np.nanmean(after**2)))
        ok = meets_goal(after)
        passed["ours"] += ok
        passed["before"] += meets_goal(before)
        ours_rms.append(rms)
        peer_text, prms = "-", float("nan")
        if peer is not None and f"{i}_x" in peer[0]:
            pa, _ = bands(peer[0][f"{i}_x"], cases[i]["sample"][1])
            prms = float(np.sqrt(np.nanmean(pa**2)))
            peer_text = np.array2string(pa, precision=2)
            passed["peer"] += meets_goal(pa)
        peer_rms.append(prms)
        print(
            f"{group} | {name} | {np.array2string(before, precision=2)} | {np.array2string(after, precision=2)} | "
            f"{peer_text} | {rms:.2f} / {prms:.2f} {'PASS' if ok else 'fail'}"
        )
    print(
        f"goal (all five within ±1.0 and RMS <= 0.5): ours {passed['ours']} of {len(rows)} files pass "
        f"(the instruments' own axes {passed['before']}, the peer {passed['peer']})"
    )
    print(
        f"median RMS: before {np.median([np.sqrt(np.nanmean(r[2] ** 2)) for r in rows]):.2f}, ours "
        f"{np.nanmedian(ours_rms):.2f}, peer {np.nanmedian(peer_rms):.2f} cm^-1"
    )
    if peer is not None:
        print(
            f"peer (ramanchada2) calibration time for {len(cases)} cases: {peer[1]:.1f} s; ours for all groups "
            f"{seconds:.1f} s; ratio peer/ours {peer[1] / seconds:.1f} ({load()})"
        )


def intensity_part(spectra: list, groups: dict) -> None:
    task = calibration_task()
    print(f"\n== intensity calibration ({load()})")
    by_laser: dict[float, list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]] = {}
    raw: dict[float, list[tuple[str, np.ndarray]]] = {}
    ratios = lambda h: np.array([h[0] / h[1], h[4] / h[1]])  # noqa: E731 - two ratios of one vector
    shifts = ASTM_E1840[[0, 4, 1]]
    leds: dict[str, tuple[str, np.ndarray]] = {}  # group -> (LED model, its smoothed counts at shifts)
    smoothing = IntensitySettings(**task["intensity"])
    for s in spectra:
        g = groups.get(group_name(s.metadata, task["group_by"]))
        if s.metadata["material"] == "LED" and g is not None and g.wavenumber is not None:
            axis, y = g.wavenumber.calibrate_spectrum(s.wavenumbers, s.intensities)
            counts = np.interp(shifts, axis, smooth_standard(axis, y, smoothing))
            leds[g.group] = (str(s.metadata.get("sample", "")), counts[:2] / counts[2])
        if s.metadata["material"] != "polystyrene" or g is None or g.wavenumber is None:
            continue
        axis, y = g.wavenumber.calibrate_spectrum(s.wavenumbers, s.intensities)
        _, h_before = bands(axis, y)
        raw.setdefault(float(s.metadata["laser_wl"]), []).append((g.group, ratios(h_before)))
        if g.intensity is None:
            continue
        cut, corrected = g.intensity.apply(axis, y)
        _, h_after = bands(cut, corrected)
        # the correction's own ratios: equal corrections on two instruments cannot move their PS ratios apart
        _, k = g.intensity.apply(shifts, np.ones(3))
        row = (g.group, ratios(h_before), ratios(h_after), k[:2] / k[2])
        by_laser.setdefault(float(s.metadata["laser_wl"]), []).append(row)
    for laser, rows in sorted(by_laser.items()):
        print(f"{laser:g} nm: {len(rows)} instruments with an SRM: {', '.join(r[0] for r in rows)}")
        before = np.array([r[1] for r in rows])
        after = np.array([r[2] for r in rows])
        for r in rows:
            print(
                f"   {r[0]}: 620.9/1001.4 {r[1][0]:.3f} -> {r[2][0]:.3f}; 1602.3/1001.4 {r[1][1]:.3f} -> {r[2][1]:.3f} "
                f"(correction K ratios {r[3][0]:.3f}, {r[3][1]:.3f})"
            )
        # every polystyrene spectrum of the laser, SRM or not: objectives of one spectrometer share its response
        print(
            "   uncorrected ratios of every optical path: "
            + "; ".join(f"{n} {r[0]:.3f}, {r[1]:.3f}" for n, r in raw[laser])
        )
        if len(rows) < 2:
            print("   fewer than 2 instruments: no spread to compare")
            continue
        cv_b = before.std(axis=0) / before.mean(axis=0)
        cv_a = after.std(axis=0) / after.mean(axis=0)
        for j, name in enumerate(("620.9/1001.4", "1602.3/1001.4")):
            verdict = "PASS" if cv_a[j] <= cv_b[j] / 2 else "fail"
            print(f"   CV {name}: before {cv_b[j]:.3f}, after {cv_a[j]:.3f} (goal <= {cv_b[j] / 2:.3f}) {verdict}")
        led_cross_check(rows, leds)


def led_cross_check(rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], leds: dict) -> None:
    """A second standard's word on the instruments' relative responses: one LED model measured on two
    instruments, the ratio of its counts between them is the ratio of their responses (the LED's own
    spectrum cancels), beside the SRM's (1/K) and the ratio of their polystyrene band-height ratios."""
    first, *others = rows
    for other in others:
        pair = [leds.get(first[0]), leds.get(other[0])]
        if None in pair or pair[0][0] != pair[1][0]:
            print(f"   no LED of one model on {first[0]} and {other[0]}: no second standard to compare")
            continue
        led = pair[0][1] / pair[1][1]
        srm = other[3] / first[3]
        ps = first[1] / other[1]
        print(
            f"   response of {first[0]} / {other[0]} at 620.9, 1602.3 (relative to 1001.4): LED {pair[0][0]} "
            f"{led[0]:.3f}, {led[1]:.3f}; SRM {srm[0]:.3f}, {srm[1]:.3f}; their uncorrected polystyrene ratios "
            f"{ps[0]:.3f}, {ps[1]:.3f}"
        )


def chosen_option(experiment: dict[str, Any], group: str) -> dict[str, Any]:
    """The option an experiment file picks for ``group`` (``override /<group>: <option>``), composed, with the
    file's own ``<group>`` keys over it."""
    key = f"override /{group}"
    name = next(d[key] for d in experiment["defaults"] if isinstance(d, dict) and key in d)
    return load_option(REPO / "conf" / group / f"{name}.yaml") | experiment.get(group, {})


def nested_part(space: dict[str, Any] | None) -> None:
    experiment = yaml.safe_load((REPO / "conf" / "experiment" / "raman_nested_mouse_colon.yaml").read_text())
    evaluator = load_option(REPO / "conf" / "evaluator" / "nested_mouse_colon.yaml")
    if space is not None:
        evaluator["space"] = space
    feature, classifier = chosen_option(experiment, "feature"), chosen_option(experiment, "classifier")
    from sensorbot.experiments.reporting import log_nested
    from sensorbot.spectra.classification import Selection

    data = build(
        DATASET,
        {
            "name": "mouse_colon",
            "path": str(DATA / "mice_colon" / "DATA_dp_wc_bc.RData"),
            "classes": experiment["dataset"]["classes"],
        },
    ).load()
    data = Selection(relabel=experiment["task"]["relabel"]).selected(data)
    cfg = {"preprocess": experiment["preprocess"], "feature": feature, "classifier": classifier}
    nested = build(EVALUATOR, evaluator, where="evaluator")
    print(
        f"\n== nested cross-validation, mouse colon ({len(data)} spectra, {data.metadata['mouse'].nunique()} mice, "
        f"{len(nested.candidates(cfg))} candidates; {load()})"
    )
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        metrics = log_nested(
            RunContext(cfg=OmegaConf.create(cfg), output_dir=Path(tmp)), nested, data, "mouse colon", True
        )
        seconds = time.perf_counter() - start
        chosen = (Path(tmp) / "nested" / "chosen_spread.tsv").read_text()
        best = (Path(tmp) / "nested" / "non_nested_best.txt").read_text().strip()
    print(
        f"outer (nested) accuracy {metrics['accuracy']:.4f}, balanced accuracy {metrics['balanced_accuracy']:.4f} "
        f"(goal >= 0.85: {'PASS' if metrics['balanced_accuracy'] >= 0.85 else 'fail'})"
    )
    print(
        f"best non-nested of the same search: balanced {metrics['non_nested.best_balanced_accuracy']:.4f}, "
        f"accuracy {metrics['non_nested.best_accuracy']:.4f} ({best}); optimism {metrics['optimism']:+.4f}"
    )
    print("chosen per outer fold (spread):\n" + chosen)
    print(f"{seconds:.0f} s ({load()})")


def rampp_part() -> None:
    print(f"\n== RaMPP fresh water + references -> sea water ({load()})")
    experiment = yaml.safe_load((REPO / "conf" / "experiment" / "raman_evaluate_rampp.yaml").read_text())
    evaluator = load_option(REPO / "conf" / "evaluator" / "rampp_water.yaml")
    feature = load_option(REPO / "conf" / "feature" / "pca.yaml")
    task = {"name": "raman_evaluate", "resample": experiment["task"]["resample"]}
    pipelines = {
        "snv (the earlier pipeline)": load_option(REPO / "conf" / "preprocess" / "snv.yaml"),
        "polyene_excluded (the experiment's)": chosen_option(experiment, "preprocess"),
    }
    for label, preprocess in pipelines.items():
        for name in ("lda", "svm", "mlp"):
            classifier = load_option(REPO / "conf" / "classifier" / f"{name}.yaml")
            cfg = {
                "dataset": {"name": "rampp"},
                "preprocess": preprocess,
                "feature": feature,
                "classifier": classifier,
                "evaluator": evaluator,
                "task": task,
            }
            with tempfile.TemporaryDirectory() as tmp:
                ctx = RunContext(cfg=OmegaConf.create(cfg), output_dir=Path(tmp))
                metrics = build(EXPERIMENT, ctx.cfg.task).run(ctx)
            verdict = "PASS" if metrics["accuracy"] >= 0.99 else "fail"
            print(
                f"{label} + pca(0.95) + {name}: accuracy {metrics['accuracy']:.4f}, balanced "
                f"{metrics['balanced_accuracy']:.4f} {verdict}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--parts", default="wavenumber,intensity,nested,rampp")
    parser.add_argument("--space", default=None, help="JSON search space replacing the nested config's (smaller runs)")
    args = parser.parse_args()
    parts = set(args.parts.split(","))
    print(f"harmonisation benchmark ({load()}, {os.cpu_count()} CPUs, python {sys.version.split()[0]})")
    if parts & {"wavenumber", "intensity"}:
        spectra = build(DATASET, {"name": "ramanchada2", "path": str(DATA / "ramanchada2")}).load_spectra()
        groups, seconds = calibrate(spectra)
        if "wavenumber" in parts:
            wavenumber_part(spectra, groups, seconds)
        if "intensity" in parts:
            intensity_part(spectra, groups)
    if "rampp" in parts:
        rampp_part()
    if "nested" in parts:
        nested_part(json.loads(args.space) if args.space else None)


if __name__ == "__main__":
    main()
