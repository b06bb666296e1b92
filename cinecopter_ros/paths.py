"""Where the package's files are: config/ in the source tree, or share/cinecopter_ros/config when installed."""
from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent


def config_dir() -> Path:
    """The config/ directory: $CINECOPTER_CONFIG, the source tree's, or the installed share directory."""
    env = os.environ.get("CINECOPTER_CONFIG")
    if env:
        return Path(env)
    source = PACKAGE_ROOT.parent / "config"
    if source.is_dir():
        return source
    return Path(sys.prefix) / "share" / "cinecopter_ros" / "config"


def run_dir() -> Path:
    """Run directory of `cinecopter graph`: PID files, logs, the plan store ($CINECOPTER_RUN_DIR or ./runs/graph)."""
    return Path(os.environ.get("CINECOPTER_RUN_DIR", Path.cwd() / "runs" / "graph")).resolve()
