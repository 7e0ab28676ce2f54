"""``sensorbot-check [-m] key=value ...``: check a whole config (every job of a sweep) without running it.

Composes the config exactly as ``sensorbot`` would for the same overrides and checks everything the run
would use (:mod:`sensorbot.validation`): no MLflow run is created, nothing heavy is imported. Exit
status 0 when the config is valid, 1 with a one-line message naming file, key and value otherwise.
"""

from __future__ import annotations

import argparse
import sys

from sensorbot.registry import ConfigError


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="sensorbot-check", description=__doc__)
    parser.add_argument("-m", "--multirun", action="store_true", help="check every job of the sweep")
    parser.add_argument("overrides", nargs="*", help="the overrides you would give sensorbot")
    args = parser.parse_args(argv)

    from sensorbot.precheck import check_overrides, plus_sets

    try:
        jobs = check_overrides(plus_sets(args.overrides), multirun=args.multirun)
    except ConfigError as exc:
        print(f"sensorbot-check: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    print(f"sensorbot-check: OK ({jobs} job{'s' if jobs != 1 else ''} checked)")


if __name__ == "__main__":
    main()
