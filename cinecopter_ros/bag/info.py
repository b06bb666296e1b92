"""Bag summary from the MCAP summary section only (footer -> statistics, schemas, channels, chunk
indexes, the ``rosbag2`` metadata record): no scan of the data section, so it is instant on any size.
A file without a valid footer/summary (killed recorder, truncated copy, not MCAP) is an InvalidBagError
that says what to do.
"""

from __future__ import annotations

import os
import struct
from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader

from . import qos as qosmod
from .errors import InvalidBagError

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    message_encoding: str
    offered_qos_profiles: list = field(default_factory=list)
    type_hash: str = ""


@dataclass
class BagInfo:
    path: str
    size_bytes: int
    profile: str
    library: str
    message_count: int
    start_ns: int
    end_ns: int
    chunk_count: int
    compression: list
    topics: list
    rosbag2_metadata: dict | None

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0

    def to_dict(self) -> dict:
        out = asdict(self)
        out["duration_s"] = self.duration_s
        return out


def _check_magic(path: Path) -> int:
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(8)
            f.seek(max(0, size - 8))
            tail = f.read(8)
    except FileNotFoundError:
        raise InvalidBagError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InvalidBagError(f"{path}: is a directory, expected an .mcap file") from None
    except OSError as exc:
        raise InvalidBagError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if head != MCAP_MAGIC:
        raise InvalidBagError(f"{path}: not an MCAP file (bad magic at the start)")
    if size < 8 + 8 + 1 + 8 + 20 or tail != MCAP_MAGIC:
        raise InvalidBagError(
            f"{path}: truncated or not finalized (no MCAP footer: the recorder was killed or the copy is "
            f"incomplete); run 'cinecopter bag recover {path} OUT.mcap'")
    return size


def read_info(path: str | os.PathLike) -> BagInfo:
    """Summary of a finalized bag, read from its summary section (InvalidBagError otherwise)."""
    path = Path(path)
    size = _check_magic(path)
    try:
        with open(path, "rb") as f:
            reader = SeekingReader(f)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise InvalidBagError(
                    f"{path}: MCAP file has no summary statistics; run 'cinecopter bag recover {path} "
                    f"OUT.mcap' to write them")
            meta = None
            for m in reader.iter_metadata():
                if m.name == "rosbag2" and "serialized_metadata" in m.metadata:
                    loaded = yaml.safe_load(m.metadata["serialized_metadata"])
                    meta = loaded if isinstance(loaded, dict) else None
    except InvalidBagError:
        raise
    except (McapError, struct.error, EOFError, ValueError, KeyError, yaml.YAMLError, OSError) as exc:
        raise InvalidBagError(f"{path}: corrupt MCAP summary ({type(exc).__name__}: {exc}); "
                              f"try 'cinecopter bag recover {path} OUT.mcap'") from None
    stats = summary.statistics
    topics = []
    for cid, ch in sorted(summary.channels.items()):
        sch = summary.schemas.get(ch.schema_id)
        try:
            profiles = qosmod.parse_profiles(ch.metadata.get("offered_qos_profiles", ""))
        except qosmod.QosFormatError:
            profiles = []
        topics.append(TopicInfo(
            name=ch.topic, type=sch.name if sch else "", count=stats.channel_message_counts.get(cid, 0),
            message_encoding=ch.message_encoding, offered_qos_profiles=profiles,
            type_hash=ch.metadata.get("topic_type_hash", "")))
    return BagInfo(
        path=str(path), size_bytes=size, profile=header.profile, library=header.library,
        message_count=stats.message_count, start_ns=stats.message_start_time,
        end_ns=stats.message_end_time, chunk_count=stats.chunk_count,
        compression=sorted({ci.compression or "none" for ci in summary.chunk_indexes}),
        topics=topics, rosbag2_metadata=meta)


def _qos_short(profiles: list) -> str:
    if not profiles:
        return "-"
    p = profiles[0]
    more = f" (+{len(profiles) - 1})" if len(profiles) > 1 else ""
    return f"{p['reliability']}/{p['durability']}/depth {p['depth']}{more}"


def format_info(info: BagInfo) -> str:
    """Human-readable table, like ``ros2 bag info``."""
    meta = f"version {info.rosbag2_metadata.get('version')}" if info.rosbag2_metadata else "absent"
    lines = [
        f"Files:             {info.path}",
        f"Bag size:          {info.size_bytes / 1e6:.3f} MB",
        f"Profile:           {info.profile} ({info.library})",
        f"Duration:          {info.duration_s:.3f} s",
        f"Start:             {info.start_ns / 1e9:.9f} s",
        f"End:               {info.end_ns / 1e9:.9f} s",
        f"Messages:          {info.message_count}",
        f"Chunks:            {info.chunk_count} ({', '.join(info.compression) or 'none'})",
        f"rosbag2 metadata:  {meta}",
        "Topics:",
    ]
    width = max([len(t.name) for t in info.topics] + [5])
    twidth = max([len(t.type) for t in info.topics] + [4])
    for t in info.topics:
        lines.append(f"  {t.name:<{width}}  {t.type:<{twidth}}  {t.count:>9}  {t.message_encoding}  "
                     f"{_qos_short(t.offered_qos_profiles)}")
    return "\n".join(lines)
