"""The ``cfr-gym`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence


def _speed(args: argparse.Namespace) -> int:
    from cfr_gym.speed import format_speed_table, run_speed_suite

    report = run_speed_suite(quick=args.quick)
    if args.json:
        print(json.dumps(report))
    else:
        print(format_speed_table(report))
    return 0


def _manoeuvre(args: argparse.Namespace) -> int:
    from cfr_gym.manoeuvre import arc_manoeuvre, format_rows

    rows = arc_manoeuvre(speed=args.speed, curvature=args.curvature, duration=args.duration)
    print(f"Open-loop arc: u = {args.speed} m/s, c = {args.curvature} 1/m, from rest at the origin (PCTR, 1 kHz)\n")
    print(format_rows(rows))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cfr-gym``."""
    parser = argparse.ArgumentParser(prog="cfr-gym", description="Compliant-framed robot environments and tools.")
    sub = parser.add_subparsers(dest="command", required=True)

    speed = sub.add_parser("speed", help="measure simulator and environment throughput")
    speed.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    speed.add_argument("--quick", action="store_true", help="fewer repeats (a rough figure in seconds)")
    speed.set_defaults(func=_speed)

    manoeuvre = sub.add_parser("manoeuvre", help="simulate an open-loop arc at the thesis speed and tabulate it")
    manoeuvre.add_argument("--speed", type=float, default=0.3, help="u [m/s] (default 0.3)")
    manoeuvre.add_argument("--curvature", type=float, default=1.0, help="c [1/m] (default 1.0)")
    manoeuvre.add_argument("--duration", type=float, default=10.0, help="[s] (default 10)")
    manoeuvre.set_defaults(func=_manoeuvre)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cfr-gym``."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
