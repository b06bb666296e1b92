"""`cinecopter`: the ground-station command line (interfaces.md §3).

Exit codes: 0 success, 1 invalid input (plan or bag), 2 usage error, 3 no feasible trajectory, 4 mission failed or
aborted, 5 the graph could not be reached. Machine-readable output with --json on stdout; messages on stderr.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Each entry adds its sub-commands to the parser; an area whose module is not there yet is simply absent.
_AREAS = [
    "cinecopter_ros.cli.plan",
    "cinecopter_ros.cli.graph",
    "cinecopter_ros.cli.topic",
    "cinecopter_ros.cli.mission",
    "cinecopter_ros.cli.fly",
    "cinecopter_ros.bag.cli",
    "cinecopter_ros.cli.view",
    "cinecopter_ros.cli.report",
]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors exit 2, as the contract says (argparse does too, but say why)
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cinecopter", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in _AREAS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        if hasattr(module, "add_bag_parser"):
            bag = sub.add_parser("bag", help="record, inspect, replay and repair MCAP bags")
            module.add_bag_parser(bag.add_subparsers(dest="bag_command", required=True, parser_class=_Parser))
        else:
            module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
