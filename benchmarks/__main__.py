"""``python -m benchmarks <subcommand> [--json PATH] [--plots DIR]``."""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = ["throughput", "vehicle_core", "mu_tracking", "robustness", "decision_params", "stopping_distance",
               "soak", "mu_calibration", "following", "learned_braking", "report", "sweep", "highway"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"benchmarks.{name}").add_parser(sub)
    args = parser.parse_args(argv)
    args.func(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
