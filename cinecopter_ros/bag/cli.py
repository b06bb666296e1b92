"""``cinecopter bag record|info|play|recover``: argparse builders and command functions.

``add_bag_parser(subparsers)`` adds the four subcommands to an argparse subparsers object (the
``bag`` group of the ``cinecopter`` command line) and sets ``func`` on each; every ``cmd_*(args)``
returns the exit code: 0 ok, 1 invalid bag (or a write failure), 2 usage error. Human messages go to
stderr; ``--json`` output to stdout. Standalone: ``python -m cinecopter_ros.bag.cli info BAG``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import BagError

from cinecopter_ros.cli.exits import EXIT_INVALID, EXIT_OK, EXIT_USAGE


def _err(msg: str) -> None:
    print(msg, file=sys.stderr)


def cmd_record(args: argparse.Namespace) -> int:
    """Record the graph into ``args.output`` until SIGINT/SIGTERM (or ``--duration``)."""
    if args.all and (args.topics or args.regex):
        _err("bag record: --all cannot be combined with topics or --regex")
        return EXIT_USAGE
    params = {
        "output": str(args.output),
        "topics": list(args.topics or []),
        "regex": args.regex or "",
        "exclude": args.exclude or "",
        "include_hidden": bool(args.include_hidden),
        "compression": args.compression,
        "flush_interval": float(args.flush_interval),
        "duration": float(args.duration or 0.0),
        "overwrite": bool(args.overwrite),
    }
    if args.use_sim_time:
        params["use_sim_time"] = True
    if not params["topics"]:
        params.pop("topics")  # an empty list has no ROS parameter type; absent means all
    from cinecopter_ros.nodes import recorder_node
    return recorder_node.run(params=params, args=None)


def cmd_info(args: argparse.Namespace) -> int:
    """Print a bag's summary (from its summary section, no scan)."""
    from .info import format_info, read_info
    try:
        info = read_info(args.bag)
    except BagError as exc:
        _err(f"bag info: {exc}")
        return EXIT_INVALID
    if args.json:
        print(json.dumps(info.to_dict(), indent=2, default=str))
    else:
        print(format_info(info))
    return EXIT_OK


def cmd_play(args: argparse.Namespace) -> int:
    """Replay a bag on the graph."""
    params = {
        "bag": str(args.bag),
        "rate": float(args.rate),
        "start_offset": float(args.start_offset),
        "loop": bool(args.loop),
        "clock": float(args.clock or 0.0),
        "delay": float(args.delay),
        "wait_for_subscribers": float(args.wait_for_subscribers),
        "wait_for_all_acked": float(args.wait_for_all_acked),
    }
    if args.topics:
        params["topics"] = list(args.topics)
    from .player import PlayOptions
    try:
        PlayOptions(rate=params["rate"], start_offset=params["start_offset"], clock_hz=params["clock"],
                    delay=params["delay"], topics=params.get("topics")).validate()
    except ValueError as exc:
        _err(f"bag play: {exc}")
        return EXIT_USAGE
    from cinecopter_ros.nodes import player_node
    return player_node.run(params=params, args=None)


def cmd_recover(args: argparse.Namespace) -> int:
    """Rebuild a complete bag from a truncated or damaged one."""
    from .recover import recover
    src = Path(args.bag)
    dst = Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap")
    try:
        report = recover(src, dst, overwrite=args.overwrite)
    except BagError as exc:
        _err(f"bag recover: {exc}")
        return EXIT_INVALID
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        for w in report.warnings:
            _err(f"warning: {w}")
        state = "complete input" if report.complete else f"input cut short: {report.stopped_reason}"
        _err(f"recovered {report.messages} messages on {len(report.topics)} topics into {dst} ({state}; "
             f"{report.chunks_skipped} damaged chunks skipped)")
    return EXIT_OK


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text}: must be > 0")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text}: must be >= 0")
    return value


def add_bag_parser(subparsers) -> None:
    """Add ``record``, ``info``, ``play`` and ``recover`` to an argparse subparsers object."""
    p = subparsers.add_parser("record", help="record topics into a rosbag2-compatible MCAP file")
    p.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (default: all)")
    p.add_argument("-o", "--output", required=True, help="output .mcap file")
    p.add_argument("-a", "--all", action="store_true", help="record every topic (the default)")
    p.add_argument("-e", "--regex", help="record topics whose full name matches this regex")
    p.add_argument("-x", "--exclude", help="do not record topics whose full name matches this regex")
    p.add_argument("--include-hidden", action="store_true", help="also record hidden topics (/_...)")
    p.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    p.add_argument("--flush-interval", type=_positive, default=1.0,
                   help="seconds between flushes; a killed recorder loses at most this much (default 1)")
    p.add_argument("--duration", type=_non_negative, default=0.0, help="stop after this many seconds")
    p.add_argument("--use-sim-time", action="store_true", help="log_time from /clock")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.set_defaults(func=cmd_record)

    p = subparsers.add_parser("info", help="summary of a bag (topics, types, counts, duration)")
    p.add_argument("bag")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.set_defaults(func=cmd_info)

    p = subparsers.add_parser("play", help="replay a bag on the ROS graph")
    p.add_argument("bag")
    p.add_argument("-r", "--rate", type=_positive, default=1.0, help="playback rate factor")
    p.add_argument("--start-offset", type=_non_negative, default=0.0, help="seconds into the bag to start")
    p.add_argument("-l", "--loop", action="store_true")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument("--clock", type=_positive, nargs="?", const=40.0, default=None, metavar="HZ",
                   help="publish /clock with the bag time (default 40 Hz)")
    p.add_argument("-d", "--delay", type=_non_negative, default=0.0, help="seconds before playing")
    p.add_argument("--wait-for-subscribers", type=_non_negative, default=0.0, metavar="S",
                   help="wait up to S seconds until every topic has a subscriber")
    p.add_argument("--wait-for-all-acked", type=_non_negative, default=10.0, metavar="S",
                   help="after the last message, wait up to S seconds until every reliable subscriber has "
                        "acknowledged all of it (default 10; 0: exit at once)")
    p.set_defaults(func=cmd_play)

    p = subparsers.add_parser("recover", help="rebuild a complete bag from a truncated one")
    p.add_argument("bag")
    p.add_argument("-o", "--output", help="output file (default: BAG.recovered.mcap)")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_recover)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cinecopter bag")
    add_bag_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
