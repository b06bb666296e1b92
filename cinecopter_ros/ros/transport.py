"""The DDS transport profile of the graph's nodes (config/fastdds.xml): Fast DDS's built-in transports with a
short health check of stalled shared-memory readers, so that a frozen node never stops another's stream for long.
"""
from __future__ import annotations

import os

from cinecopter_ros.paths import config_dir

#: Fast DDS 2.x reads its XML profiles from this variable when its first participant is created.
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"


def use_graph_transport() -> str | None:
    """Point Fast DDS at config/fastdds.xml before rclpy.init (a user's own profile file wins); the file used."""
    profile = config_dir() / "fastdds.xml"
    if PROFILES_ENV not in os.environ and profile.is_file():
        os.environ[PROFILES_ENV] = str(profile)
    return os.environ.get(PROFILES_ENV)
