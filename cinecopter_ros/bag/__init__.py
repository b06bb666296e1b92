"""rosbag2-compatible MCAP recording, inspection, repair and replay (no rclpy in this package's core;
the ROS adapters are ``cinecopter_ros.nodes.recorder_node`` and ``player_node``, and ``ros_qos``/
``ros_types`` here).

Public API:
  BagWriter (writer), Recorder/TopicSelector (recorder), read_info/format_info (info), recover (recover),
  PlaybackBag/PlayOptions/play (player), full_definition/type_hash (schema), errors in ``errors``,
  command line in ``cli`` (add_bag_parser, cmd_record, cmd_info, cmd_play, cmd_recover).
"""

from .errors import BagError, BagWriteError, DiskFullError, InvalidBagError, TopicTypeChangedError
from .info import BagInfo, format_info, read_info
from .player import PlaybackBag, PlayOptions, play
from .recorder import Recorder, TopicSelector
from .recover import RecoverReport, recover
from .schema import UnknownMessageTypeError, full_definition, type_hash
from .writer import BagWriter

__all__ = [
    "BagError", "BagWriteError", "DiskFullError", "InvalidBagError", "TopicTypeChangedError",
    "BagInfo", "format_info", "read_info", "PlaybackBag", "PlayOptions", "play", "Recorder",
    "TopicSelector", "RecoverReport", "recover", "UnknownMessageTypeError", "full_definition",
    "type_hash", "BagWriter",
]
