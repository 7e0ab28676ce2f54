"""Metric names carry their unit (DESIGN §5): durations end in ``_s``, rates in ``_per_s``, one spelling per unit.

:func:`unit_problems` is the rule. The tests here check the rule itself on made-up names (fast); the names
logged by real runs are checked in ``test_rerun_every_experiment.py`` over the runs that test already makes
(one run of every experiment in the README's table), so that the slow runs happen once.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import pytest

#: Words that make a metric a duration: such a metric ends in ``_s`` (or is a rate, ``_per_s``).
DURATION_WORDS = frozenset(
    {"time", "duration", "durations", "elapsed", "latency", "latencies", "wait", "waits", "waiting"}
    | {"seconds", "runtime"}
)
#: Endings of durations in another spelling or scale than seconds.
FORBIDDEN_ENDINGS = ("_seconds", "_second", "_secs", "_sec", "_ms", "_msec", "_msecs", "_millis", "_us", "_usec")
#: Each unit with the spellings it could be given; a name may use only the first of each (the one in use).
UNIT_SPELLINGS: dict[str, tuple[str, ...]] = {
    "per second": ("per_s", "hz", "per_sec", "per_second", "persec"),
    "second": ("s", "sec", "secs", "second", "seconds"),
    "millimetre": ("mm", "millimetre", "millimetres", "millimeter", "millimeters"),
    "degree": ("deg", "degs", "degree", "degrees"),
    "radian": ("rad", "rads", "radian", "radians"),
    "wavenumber (cm⁻¹)": ("cm1", "cm_1", "per_cm", "invcm"),
    "percent": ("percent", "pct", "perc"),
    "pixel": ("px", "pixel", "pixels", "pix"),
}


def _segments(name: str) -> list[str]:
    """The dotted parts of a metric name; a qualifier after a dot (``accuracy.PS``) has its own unit or none."""
    return [part for part in name.split(".") if part]


def _spelling(segment: str) -> tuple[str, str] | None:
    """``(unit, spelling)`` of a segment's unit suffix, longest spelling first (``per_s`` before ``s``)."""
    found = [
        (unit, spelling)
        for unit, spellings in UNIT_SPELLINGS.items()
        for spelling in spellings
        if segment == spelling or segment.endswith("_" + spelling)
    ]
    return max(found, key=lambda hit: len(hit[1])) if found else None


def unit_suffixes(names: Iterable[str]) -> dict[str, set[str]]:
    """Unit -> the spellings the names use for it."""
    used: dict[str, set[str]] = {}
    for name in names:
        for segment in _segments(name):
            hit = _spelling(segment)
            if hit is not None:
                used.setdefault(hit[0], set()).add(hit[1])
    return used


def unit_problems(names: Iterable[str]) -> list[str]:
    """One line per metric name that breaks the unit rule (empty when all is well)."""
    names = sorted(set(names))
    problems = []
    for name in names:
        for segment in _segments(name):
            words = set(re.split(r"_+", segment.lower()))
            if segment.lower().endswith(FORBIDDEN_ENDINGS):
                problems.append(f"{name}: a duration ends in _s (seconds), not {segment.rsplit('_', 1)[-1]!r}")
            elif words & DURATION_WORDS and not segment.endswith(("_s", "_per_s")):
                word = sorted(words & DURATION_WORDS)[0]
                problems.append(f"{name}: {word!r} makes it a duration, which ends in _s (rates _per_s)")
    for unit, spellings in unit_suffixes(names).items():
        if len(spellings) > 1:
            users = {s: [n for n in names if any(_spelling(p) == (unit, s) for p in _segments(n))] for s in spellings}
            problems.append(f"{unit} is spelled {sorted(spellings)} in metric names: {users}")
        elif spellings and (spelling := next(iter(spellings))) != UNIT_SPELLINGS[unit][0]:
            problems.append(f"{unit} is spelled {spelling!r}; metric names spell it {UNIT_SPELLINGS[unit][0]!r}")
    return problems


def test_conforming_names_pass() -> None:
    names = [
        "time_total_s",
        "import_time_s",
        "session_duration_s",
        "tracking_latency_p99_s",
        "spectra_per_s",
        "recorded_tracking_samples_realtime",  # a count: "realtime" is not the word "time"
        "mean_position_error_mm",
        "neon_rms_residual_cm1.lab_a",
        "accuracy.PS",
        "mean_confidence_percent",
        "n_folds",
    ]
    assert unit_problems(names) == []
    assert unit_suffixes(names) == {
        "second": {"s"},
        "per second": {"per_s"},
        "millimetre": {"mm"},
        "wavenumber (cm⁻¹)": {"cm1"},
        "percent": {"percent"},
    }


@pytest.mark.parametrize(
    "bad", ["fit_seconds", "fit_sec", "tracking_latency_p50_ms", "wait_msec", "fit_time", "elapsed", "runtime.lda"]
)
def test_a_duration_in_another_unit_or_none_fails(bad: str) -> None:
    assert unit_problems(["time_total_s", bad]), bad


def test_two_spellings_of_one_unit_fail() -> None:
    assert unit_problems(["spectra_per_s", "tracking_rate_hz"])  # one rate, two spellings
    assert unit_problems(["tip_error_deg", "tilt_degrees"])
    assert unit_problems(["tracking_rate_hz"])  # a lone spelling that is not the project's
