"""MCAP bags in the rosbag2 layout, without rosbag2 (core: no rclpy).

What rosbag2's MCAP storage writes, and what ``ros2 bag info`` / ``ros2 bag play`` expect:
profile ``ros2``; one schema per message type named ``pkg/msg/Type`` with encoding
``ros2msg`` and, as data, the type's ``.msg`` text followed by the text of every type it uses
(each after a line of 80 ``=`` and ``MSG: pkg/Type``); channels with message encoding ``cdr``;
statistics and summary offsets in the summary. Messages are the CDR bytes as DDS carried them.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

SEPARATOR = "=" * 80
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip


class BagError(RuntimeError):
    """A bag cannot be written or read as asked (missing definition, bad file)."""


def _prefixes() -> list[Path]:
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return paths + [Path(sys.prefix)]


def _msg_file(pkg: str, name: str) -> Path:
    for prefix in _prefixes():
        f = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f
    raise BagError(f"no definition of {pkg}/msg/{name} under {[str(p) for p in _prefixes()]}")


def _field_types(text: str, pkg: str) -> list[str]:
    """Non-primitive field types of a .msg text, as ``pkg/Type`` (constants skipped)."""
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        tokens = line.split()
        if len(tokens) < 2 or "=" in line:
            continue
        base = re.sub(r"\[[^\]]*\]$", "", tokens[0])  # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)  # bounded strings
        if base in _PRIMITIVES:
            continue
        if "/" not in base:
            base = "std_msgs/Header" if base == "Header" else f"{pkg}/{base}"
        out.append(base.replace("/msg/", "/"))
    return out


def message_definition(type_name: str) -> str:
    """The rosbag2 schema text of ``pkg/msg/Type``: its .msg and all it depends on."""
    pkg, _, name = type_name.partition("/msg/")
    if not name:
        raise BagError(f"{type_name!r} is not a message type name like pkg/msg/Type")
    main = _msg_file(pkg, name).read_text()
    seen: dict[str, str] = {}
    todo = _field_types(main, pkg)
    while todo:
        dep = todo.pop(0)
        if dep in seen:
            continue
        dpkg, dname = dep.split("/")
        text = _msg_file(dpkg, dname).read_text()
        seen[dep] = text
        todo += _field_types(text, dpkg)
    parts = [main.rstrip("\n")]
    for dep, text in seen.items():
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


class BagWriter:
    """Write CDR messages to an MCAP file in the rosbag2 layout."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="salt_ros")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.count = 0

    def add(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        """Append one serialized message."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=message_definition(type_name).encode()
            )
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=self._schemas[type_name],
                metadata={"offered_qos_profiles": ""},
            )
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        self._writer.add_message(
            self._channels[topic],
            log_time=log_time_ns,
            data=bytes(cdr),
            publish_time=log_time_ns,
            sequence=seq,
        )
        self.count += 1

    def close(self) -> None:
        """Write the summary (statistics, indexes) and close the file."""
        if self._file.closed:
            return
        self._writer.finish()
        self._file.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class BagMessage:
    """One message read back: topic, type name, CDR bytes and log time (ns)."""

    topic: str
    type_name: str
    cdr: bytes
    log_time_ns: int


def read_bag(path: str | Path, topics: list[str] | None = None) -> Iterator[BagMessage]:
    """Messages of an MCAP bag in log-time order (optionally only some topics)."""
    p = Path(path)
    if not p.is_file():
        raise BagError(f"bag not found: {p}")
    with open(p, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            yield BagMessage(channel.topic, schema.name, message.data, message.log_time)


def bag_summary(path: str | Path) -> dict:
    """Profile, message count per topic and time span, from the summary section."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    if summary is None or summary.statistics is None:
        raise BagError(f"{path} has no summary statistics")
    st = summary.statistics
    topics = {summary.channels[cid].topic: n for cid, n in st.channel_message_counts.items()}
    return {
        "profile": header.profile,
        "messages": st.message_count,
        "topics": topics,
        "schemas": sorted(s.name for s in summary.schemas.values()),
        "start_ns": st.message_start_time,
        "end_ns": st.message_end_time,
    }
