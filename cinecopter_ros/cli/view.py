"""`cinecopter view BAG [-o OUT.rrd] [--spawn] [--json]`: a recorded flight as a rerun recording.

Writes the .rrd (default: next to the bag, BAG with the suffix .rrd), prints its path on stdout (--json: an object)
and, with --spawn, opens it in the rerun viewer. Exit 1 for a bag that cannot be shown (the message says why:
truncated or corrupt file, or which needed topics are missing), 0 otherwise.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from cinecopter_ros.cli.exits import EXIT_INVALID, EXIT_OK, fail, write_from_bag


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="write a rerun recording (.rrd) of a recorded flight; --spawn opens the viewer")
    p.add_argument("bag", type=Path)
    p.add_argument("-o", "--output", type=Path, default=None, help="output .rrd (default: next to the bag)")
    p.add_argument("--spawn", action="store_true", help="open the recording in the rerun viewer")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def _viewer() -> str | None:
    """The rerun viewer that ships with rerun-sdk (console script beside this interpreter), else one on PATH."""
    local = Path(sys.executable).with_name("rerun")
    return str(local) if local.exists() else shutil.which("rerun")


def run(args) -> int:
    from cinecopter_ros.viz.rerun_view import write_rrd

    out = args.output or args.bag.with_suffix(".rrd")
    path, code = write_from_bag(write_rrd, args.bag, out, str(out))
    if path is None:
        return code
    spawned = None
    if args.spawn:
        viewer = _viewer()
        if viewer is None:
            return fail(f"no rerun viewer found (install rerun-sdk); the recording is at {path}", EXIT_INVALID)
        # detached: the viewer outlives this command, as a user expects from "open"
        proc = subprocess.Popen([viewer, str(path)], stdin=subprocess.DEVNULL, start_new_session=True)
        spawned = proc.pid
        print(f"rerun viewer started (pid {proc.pid})", file=sys.stderr)
    if args.json:
        print(json.dumps({"bag": str(args.bag), "rrd": str(path), "size_bytes": path.stat().st_size,
                          "viewer_pid": spawned}))
    else:
        print(path)
    return EXIT_OK
