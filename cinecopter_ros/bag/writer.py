"""rosbag2-compatible MCAP writer on the ``mcap`` library (the layout of rosbag2's Jazzy MCAP plugin).

Header profile ``ros2``; one schema per type (``pkg/msg/Type``, encoding ``ros2msg``, full definition);
one channel per topic (encoding ``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``);
chunked and compressed (zstd or lz4); at close a ``rosbag2`` metadata record (``serialized_metadata``,
metadata version 9) and a summary with Statistics, chunk and message indexes.

Crash safety: every ``flush_interval`` seconds the open chunk is closed and written to the OS, so after
SIGKILL the file is a valid MCAP data section up to the last flush (readable by the linear reader, and
``recover`` rebuilds summary and metadata). A full disk raises DiskFullError once; the file is cut back to
the last flush so it stays readable, and later writes are refused.
"""

from __future__ import annotations

import errno
import os
import time
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from . import qos as qosmod
from . import schema as schemamod
from .errors import BagWriteError, DiskFullError, TopicTypeChangedError

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
METADATA_NAME = "rosbag2"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
LIBRARY = "cinecopter_ros bag writer (mcap-python)"

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_DISK_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def serialized_metadata(*, file_name: str, topics: list[dict], start_ns: int, end_ns: int,
                        compression: str = "") -> str:
    """The ``rosbag2`` metadata record's YAML (BagMetadata, version 9, as rosbag2 encodes it).

    ``topics``: dicts with name, type, offered_qos_profiles (list of profile dicts), type_hash, count.
    """
    count = sum(t["count"] for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    info = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": [qosmod.normalize(p) for p in t["offered_qos_profiles"]],
                    "type_description_hash": t.get("type_hash", ""),
                },
                "message_count": t["count"],
            }
            for t in topics
        ],
        # chunk compression is MCAP-internal: rosbag2 reports no bag-level compression for it
        "compression_format": compression,
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{
            "path": file_name,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": duration},
            "message_count": count,
        }],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump(info, sort_keys=False, default_flow_style=False)


class _Sink:
    """Output file with its own write buffer, so a failed write can drop the unwritten rest and the
    file be cut back to the last flush (a BufferedWriter would retry the buffer at close)."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._buf = bytearray()
        self._pos = 0  # bytes handed to the OS

    def write(self, data) -> int:
        self._buf += data
        if len(self._buf) >= 1 << 16:
            self.flush()
        return len(data)

    def tell(self) -> int:
        return self._pos + len(self._buf)

    def flush(self) -> None:
        view = memoryview(self._buf)
        done = 0
        try:
            while done < len(view):
                done += os.write(self._fd, view[done:])
        finally:
            view.release()
            del self._buf[:done]
            self._pos += done

    def fileno(self) -> int:
        return self._fd

    def abandon(self, size: int) -> None:
        """Drop the buffer, cut the file to ``size`` bytes and close it (needs no free space)."""
        self._buf.clear()
        if self._fd < 0:
            return
        try:
            os.ftruncate(self._fd, size)
        finally:
            os.close(self._fd)
            self._fd = -1

    def close(self) -> None:
        if self._fd >= 0:
            self.flush()
            os.fsync(self._fd)
            os.close(self._fd)
            self._fd = -1


class BagWriter:
    """Writes one rosbag2-compatible MCAP file.

    ``add_topic`` once per topic, then ``write`` serialized CDR messages; ``close`` finalizes.
    Not thread-safe: call from one thread (the recorder's executor thread).
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = "zstd",
                 chunk_size: int = 1 << 20, flush_interval: float = 1.0, overwrite: bool = False):
        if compression not in _COMPRESSION:
            raise ValueError(f"compression: {compression!r}: expected one of {sorted(_COMPRESSION)}")
        if flush_interval <= 0:
            raise ValueError(f"flush_interval: {flush_interval!r}: must be > 0 seconds")
        if chunk_size < 1024:
            raise ValueError(f"chunk_size: {chunk_size!r}: must be >= 1024 bytes")
        self.path = Path(path)
        if self.path.is_dir():
            raise BagWriteError(f"{self.path}: is a directory, expected an .mcap file path")
        if self.path.exists() and not overwrite:
            raise BagWriteError(f"{self.path}: exists already (choose another output, or overwrite it: "
                                f"--overwrite / overwrite:=true)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _Sink(self.path)
        except OSError as exc:
            raise BagWriteError(f"{self.path}: cannot create: {exc.strerror or exc}") from exc
        self.flush_interval = float(flush_interval)
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._schemas: dict[str, int] = {}
        # topic -> {name, type, offered_qos_profiles, type_hash, count, channel}
        self._topics: dict[str, dict] = {}
        self._channels: dict[int, dict] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._last_flush = time.monotonic()
        self._good_offset = 0
        self.closed = False
        self.failed: BagWriteError | None = None
        self._guard(lambda: self._writer.start(profile=PROFILE, library=LIBRARY))
        self._guard(self._flush_now)

    # --- topics ---------------------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, *, offered_qos_profiles: list[dict] | None = None,
                  type_hash: str | None = None, definition: str | None = None,
                  schema_encoding: str = schemamod.SCHEMA_ENCODING,
                  message_encoding: str = MESSAGE_ENCODING) -> int:
        """Register a topic; returns its channel id. The schema text is read from the installed .msg
        files unless ``definition`` is given (UnknownMessageTypeError if neither is available).
        A topic keeps its first type: another type raises TopicTypeChangedError."""
        self._check_open()
        if topic in self._topics:
            known = self._topics[topic]
            if known["type"] != schemamod.normalize_type(msgtype):
                raise TopicTypeChangedError(
                    f"topic {topic}: recorded as {known['type']}, now offered as {msgtype}; "
                    f"messages of the new type are refused")
            return known["channel"]
        msgtype = schemamod.normalize_type(msgtype)
        profiles = [qosmod.normalize(p) for p in (offered_qos_profiles or [])]
        if msgtype not in self._schemas:
            text = definition if definition is not None else schemamod.full_definition(msgtype)
            self._schemas[msgtype] = self._guard(
                lambda: self._writer.register_schema(msgtype, schema_encoding, text.encode()))
        th = schemamod.type_hash(msgtype) if type_hash is None else type_hash
        metadata = {"offered_qos_profiles": qosmod.dump_profiles(profiles), "topic_type_hash": th}
        channel = self._guard(lambda: self._writer.register_channel(
            topic=topic, message_encoding=message_encoding, schema_id=self._schemas[msgtype],
            metadata=metadata))
        entry = {"name": topic, "type": msgtype, "offered_qos_profiles": profiles, "type_hash": th,
                 "count": 0, "channel": channel}
        self._topics[topic] = entry
        self._channels[channel] = entry
        return channel

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An extra MCAP metadata record (the ``rosbag2`` record is written by ``close``)."""
        self._check_open()
        self._guard(lambda: self._writer.add_metadata(name, dict(data)))

    def topic_type(self, topic: str) -> str | None:
        entry = self._topics.get(topic)
        return entry["type"] if entry else None

    def channel_id(self, topic: str) -> int | None:
        entry = self._topics.get(topic)
        return entry["channel"] if entry else None

    # --- messages -------------------------------------------------------------------------------------
    def write(self, channel: int, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized message (``log_time``/``publish_time`` in ns); flushes on schedule."""
        if self.failed or self.closed:
            self._check_open()
        entry = self._channels.get(channel)
        if entry is None:
            raise ValueError(f"channel {channel}: not registered with add_topic")
        self._guard(lambda: self._writer.add_message(
            channel_id=channel, log_time=log_time, data=data,
            publish_time=log_time if publish_time is None else publish_time, sequence=sequence))
        entry["count"] += 1
        if self._start_ns is None or log_time < self._start_ns:
            self._start_ns = log_time
        if log_time > self._end_ns:
            self._end_ns = log_time
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self._guard(self._flush_now)

    def maybe_flush(self) -> bool:
        """Flush if the flush interval has elapsed (call from a timer when messages are rare)."""
        if self.failed or self.closed:
            return False
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self._guard(self._flush_now)
            return True
        return False

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS now."""
        self._check_open()
        self._guard(self._flush_now)

    def _flush_now(self) -> None:
        self._writer.flush()
        self._good_offset = self._file.tell()
        self._last_flush = time.monotonic()

    # --- statistics -----------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return sum(t["count"] for t in self._topics.values())

    def topic_counts(self) -> dict[str, int]:
        return {t: e["count"] for t, e in self._topics.items()}

    @property
    def flushed_offset(self) -> int:
        """File size up to which the file is a valid MCAP data section (the last flush)."""
        return self._good_offset

    def topics(self) -> list[dict]:
        return [dict(e) for e in self._topics.values()]

    # --- finalize -------------------------------------------------------------------------------------
    def close(self) -> None:
        """Write the rosbag2 metadata record, summary and footer; idempotent. After a write failure it
        only closes the file (which then ends at the last flush; use ``recover``)."""
        if self.closed:
            return
        if self.failed:
            self.closed = True
            return
        topics = list(self._topics.values())
        meta = serialized_metadata(file_name=self.path.name, topics=topics, start_ns=self._start_ns or 0,
                                   end_ns=self._end_ns)

        def finish():
            self._writer.flush()
            self._writer.add_metadata(METADATA_NAME, {"serialized_metadata": meta})
            self._writer.finish()
            self._file.close()

        self._guard(finish)
        self.closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- failure handling -----------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self.failed:
            raise self.failed
        if self.closed:
            raise BagWriteError(f"{self.path}: bag is closed")

    def _guard(self, fn):
        try:
            return fn()
        except OSError as exc:
            self._fail(exc)
            raise self.failed from exc

    def _fail(self, exc: OSError) -> None:
        # Drop the unwritten buffer and cut the file back to the last complete flush, so the data
        # section stays a valid MCAP prefix.
        try:
            self._file.abandon(self._good_offset)
        except OSError:
            pass
        written = self.message_count
        reason = exc.strerror or str(exc)
        cls = DiskFullError if exc.errno in _DISK_FULL else BagWriteError
        self.failed = cls(
            f"{self.path}: write failed ({reason}); recording stopped. The file ends at the last flush "
            f"({self._good_offset} bytes; messages after it, of {written} accepted, are lost); run "
            f"'cinecopter bag recover {self.path} OUT.mcap' to rebuild its index")
