"""MCAP bags in the rosbag2 layout, without rosbag2 (core: no rclpy).

What rosbag2's MCAP storage (Jazzy) writes, and what ``ros2 bag info`` / ``ros2 bag play``
read back: profile ``ros2``; one schema per message type named ``pkg/msg/Type`` with encoding
``ros2msg`` and, as data, the type's ``.msg`` text followed by the text of every type it uses
(each after a line of 80 ``=`` and ``MSG: pkg/Type``); one channel per topic with message
encoding ``cdr`` and two metadata entries, ``offered_qos_profiles`` (the QoS each publisher
offered, a YAML list in rosbag2's format, which ``ros2 bag play`` offers again, so a latched
topic replays latched) and ``topic_type_hash`` (``RIHS01_<64 hex>``); a metadata record
``rosbag2`` whose ``serialized_metadata`` is the bag's metadata YAML (format version 9, the one
``metadata.yaml`` holds); statistics and summary offsets in the summary. Messages are the CDR
bytes as DDS carried them.

A path ending in ``.mcap`` is written as that single file; any other path as a rosbag2
directory (``<dir>/<dir>_0.mcap`` and ``<dir>/metadata.yaml``), as ``ros2 bag record -s mcap``
writes it. The readers here take either.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

SEPARATOR = "=" * 80
#: The rosbag2 metadata format version that Jazzy writes (QoS enums as strings).
METADATA_VERSION = 9
#: rmw's RMW_DURATION_INFINITE, as rosbag2 writes an infinite deadline, lifespan or lease.
INFINITE = {"sec": 9_223_372_036, "nsec": 854_775_807}
_INFINITE_NS = 2**63 - 1
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip


class BagError(RuntimeError):
    """A bag cannot be written or read as asked (missing definition, bad file)."""


def _prefixes() -> list[Path]:
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return paths + [Path(sys.prefix)]


def _share_file(pkg: str, name: str, suffix: str) -> Path | None:
    for prefix in _prefixes():
        f = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if f.is_file():
            return f
    return None


def _msg_file(pkg: str, name: str) -> Path:
    f = _share_file(pkg, name, ".msg")
    if f is None:
        raise BagError(f"no definition of {pkg}/msg/{name} under {[str(p) for p in _prefixes()]}")
    return f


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


def _split_type(type_name: str) -> tuple[str, str]:
    pkg, _, name = type_name.partition("/msg/")
    if not name:
        raise BagError(f"{type_name!r} is not a message type name like pkg/msg/Type")
    return pkg, name


def message_definition(type_name: str) -> str:
    """The rosbag2 schema text of ``pkg/msg/Type``: its .msg and all it depends on."""
    pkg, name = _split_type(type_name)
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


def type_hash(type_name: str) -> str:
    """The type description hash of ``pkg/msg/Type`` (``RIHS01_<64 hex>``), or '' if unknown.

    Read from the ``share/<pkg>/msg/<Type>.json`` that rosidl generates next to the .msg: the
    same hash the type support carries, which DDS discovery and rclpy report for a topic.
    """
    pkg, name = _split_type(type_name)
    f = _share_file(pkg, name, ".json")
    if f is None:
        return ""
    for entry in json.loads(f.read_text()).get("type_hashes", []):
        if entry.get("type_name") == type_name:
            return entry.get("hash_string", "")
    return ""


def _duration(ns: int | None) -> dict[str, int]:
    if ns is None or ns >= _INFINITE_NS:
        return dict(INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile(
    history: str = "keep_last",
    depth: int = 10,
    reliability: str = "reliable",
    durability: str = "volatile",
    deadline_ns: int | None = None,
    lifespan_ns: int | None = None,
    liveliness: str = "automatic",
    liveliness_lease_duration_ns: int | None = None,
    avoid_ros_namespace_conventions: bool = False,
) -> dict:
    """One offered QoS profile in rosbag2's (version 9) form; None durations are infinite.

    Policies are rmw's short names (``keep_last``, ``keep_all``, ``unknown``; ``reliable``,
    ``best_effort``; ``transient_local``, ``volatile``; ``automatic``, ``manual_by_topic``).
    """
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": _duration(deadline_ns),
        "lifespan": _duration(lifespan_ns),
        "liveliness": liveliness,
        "liveliness_lease_duration": _duration(liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


class _Dumper(yaml.SafeDumper):
    """Block-style YAML as rosbag2 (yaml-cpp) writes it: no anchors for repeated values."""

    def ignore_aliases(self, data) -> bool:
        return True


def _dump_yaml(data) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False).strip()


def dump_qos(profiles: list[dict]) -> str:
    """The ``offered_qos_profiles`` channel metadata text: a YAML list of profiles."""
    return _dump_yaml(list(profiles))


def parse_qos(text: str) -> list[dict]:
    """The profiles of an ``offered_qos_profiles`` text ('' or '[]': none)."""
    loaded = yaml.safe_load(text) if text else None
    return list(loaded or [])


def _layout(path: Path) -> tuple[Path, Path | None]:
    """(the .mcap file, the rosbag2 directory or None) for a bag path to write."""
    if path.suffix == ".mcap":
        return path, None
    return path / f"{path.name}_0.mcap", path


class BagWriter:
    """Write CDR messages to an MCAP file (or a rosbag2 directory) in the rosbag2 layout."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.file, self.directory = _layout(self.path)
        if self.directory is not None and self.directory.exists():
            if not self.directory.is_dir() or any(self.directory.iterdir()):
                raise BagError(f"output {self.directory} exists and is not an empty directory")
        self.file.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.file, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="salt_ros")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, dict] = {}  # topic -> rosbag2 topic_metadata
        self._counts: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._start: int | None = None
        self._end: int | None = None
        self.count = 0

    def add_topic(
        self,
        topic: str,
        type_name: str,
        offered_qos: list[dict] | None = None,
        type_description_hash: str | None = None,
    ) -> None:
        """Create a topic's channel (once): its type, offered QoS profiles and type hash.

        ``offered_qos`` is one :func:`qos_profile` per publisher, as ``ros2 bag record`` keeps
        them (default: none known); ``type_description_hash`` defaults to :func:`type_hash`.
        """
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=message_definition(type_name).encode()
            )
        offers = list(offered_qos or [])
        digest = type_hash(type_name) if type_description_hash is None else type_description_hash
        self._channels[topic] = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": dump_qos(offers), "topic_type_hash": digest},
        )
        self._topics[topic] = {
            "name": topic,
            "type": type_name,
            "serialization_format": "cdr",
            "offered_qos_profiles": offers,
            "type_description_hash": digest,
        }
        self._counts[topic] = 0

    def add(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        """Append one serialized message (its topic is created on first use)."""
        self.add_topic(topic, type_name)
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        self._writer.add_message(
            self._channels[topic],
            log_time=log_time_ns,
            data=bytes(cdr),
            publish_time=log_time_ns,
            sequence=seq,
        )
        self._counts[topic] += 1
        self._start = log_time_ns if self._start is None else min(self._start, log_time_ns)
        self._end = log_time_ns if self._end is None else max(self._end, log_time_ns)
        self.count += 1

    def metadata(self) -> dict:
        """The rosbag2 bag metadata (``metadata.yaml``'s ``rosbag2_bagfile_information``)."""
        start = self._start or 0
        duration = (self._end - self._start) if self._start is not None else 0
        name = self.file.name
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.count,
            "topics_with_message_count": [
                {"topic_metadata": meta, "message_count": self._counts[t]}
                for t, meta in self._topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [
                {
                    "path": name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": self.count,
                }
            ],
            "custom_data": {},
            "ros_distro": os.environ.get("ROS_DISTRO") or "jazzy",
        }

    def close(self) -> None:
        """Write the rosbag2 metadata record and the summary, close (and write metadata.yaml)."""
        if self._file.closed:
            return
        meta = self.metadata()
        self._writer.add_metadata("rosbag2", {"serialized_metadata": _dump_yaml(meta)})
        self._writer.finish()
        self._file.close()
        if self.directory is not None:
            text = _dump_yaml({"rosbag2_bagfile_information": meta})
            (self.directory / "metadata.yaml").write_text(text + "\n")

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


def bag_file(path: str | Path) -> Path:
    """The .mcap file of a bag given as the file or as its rosbag2 directory."""
    p = Path(path)
    if p.is_dir():
        meta = p / "metadata.yaml"
        if meta.is_file():
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            files = [p / Path(f).name for f in info["relative_file_paths"]]
        else:
            files = sorted(p.glob("*.mcap"))
        if len(files) != 1 or not files[0].is_file():
            raise BagError(f"{p}: expected one .mcap file, found {[str(f) for f in files]}")
        return files[0]
    if not p.is_file():
        raise BagError(f"bag not found: {p}")
    return p


def read_bag(path: str | Path, topics: list[str] | None = None) -> Iterator[BagMessage]:
    """Messages of an MCAP bag in log-time order (optionally only some topics)."""
    with open(bag_file(path), "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            yield BagMessage(channel.topic, schema.name, message.data, message.log_time)


def bag_topics(path: str | Path) -> dict[str, dict]:
    """Per topic, from the channels: ``type``, ``offered_qos_profiles`` (list), ``type_hash``."""
    with open(bag_file(path), "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None:
        raise BagError(f"{path} has no summary")
    return {
        c.topic: {
            "type": summary.schemas[c.schema_id].name,
            "offered_qos_profiles": parse_qos(c.metadata.get("offered_qos_profiles", "")),
            "type_hash": c.metadata.get("topic_type_hash", ""),
        }
        for c in summary.channels.values()
    }


def bag_metadata(path: str | Path) -> dict | None:
    """The bag metadata of the ``rosbag2`` metadata record (parsed YAML), or None."""
    with open(bag_file(path), "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                return yaml.safe_load(record.metadata["serialized_metadata"])
    return None


def bag_summary(path: str | Path) -> dict:
    """Profile, message count per topic and time span, from the summary section."""
    with open(bag_file(path), "rb") as f:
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
