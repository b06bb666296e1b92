"""The DDS transport of the graph's nodes: UDPv4 only (config/fastdds.xml), on loopback for the LOCALHOST range
(config/fastdds_localhost.xml). The profiles say why shared memory is left out: a killed or frozen node stopped
other nodes' publishers for 0.3-2 s inside Fast DDS's shared-memory transport.
"""
from __future__ import annotations

import os
from collections.abc import MutableMapping

from cinecopter_ros.paths import config_dir

#: Fast DDS 2.x reads its XML profiles from this variable when its first participant is created.
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOCALHOST_ONLY_ENV = "ROS_LOCALHOST_ONLY"  # deprecated since Jazzy, still honoured by rcl


def graph_transport(env: MutableMapping[str, str]) -> str | None:
    """Choose the graph's profile in ``env`` (a process's environment before its rclpy.init, or a child's): the
    localhost profile with the range handed to it on LOCALHOST, config/fastdds.xml otherwise. A user's own profile
    file wins and then nothing changes. Returns the profile file in effect."""
    if PROFILES_ENV in env:
        return env[PROFILES_ENV]
    localhost = env.get(RANGE_ENV) == "LOCALHOST" or env.get(LOCALHOST_ONLY_ENV) == "1"
    profile = config_dir() / ("fastdds_localhost.xml" if localhost else "fastdds.xml")
    if not profile.is_file():
        return None
    env[PROFILES_ENV] = str(profile)
    if localhost:
        # rmw_fastrtps's LOCALHOST mode would add its shared-memory transport; the profile is localhost-only itself
        env[RANGE_ENV] = "SYSTEM_DEFAULT"
        env.pop(LOCALHOST_ONLY_ENV, None)
    return env[PROFILES_ENV]


def use_graph_transport() -> str | None:
    """The graph's profile for this process; call before its first rclpy.init."""
    return graph_transport(os.environ)
