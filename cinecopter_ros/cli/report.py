"""`cinecopter report BAG [-o DIR] [--json]`: PNG plots and a one-page report (report.md, report.html) of a flight.

Default DIR: next to the bag, BAG's name with the suffix .report. Prints the path of report.html on stdout
(--json: an object with the files and the headline numbers). Exit 1 for a bag that cannot be reported (the message
says why: truncated or corrupt file, or which needed topics are missing), 0 otherwise.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from cinecopter_ros.cli.exits import EXIT_OK, write_from_bag


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="write PNG plots and a one-page HTML/Markdown report of a recorded flight")
    p.add_argument("bag", type=Path)
    p.add_argument("-o", "--output", type=Path, default=None, help="output directory (default: BAG.report/)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from cinecopter_ros.viz.report import PLOTS, write_report

    out = args.output or args.bag.with_name(args.bag.stem + ".report")
    page, code = write_from_bag(write_report, args.bag, out, f"the report into {out}")
    if page is None:
        return code
    if args.json:
        print(json.dumps({"bag": str(args.bag), "html": str(page), "markdown": str(page.with_name("report.md")),
                          "plots": [str(page.parent / p) for p in PLOTS]}))
    else:
        print(f"report: {page.with_name('report.md')} and plots in {page.parent}", file=sys.stderr)
        print(page)
    return EXIT_OK
