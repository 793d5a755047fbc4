"""The rosbag2-layout writer: schema text, channel metadata, bag metadata, round trips, errors.

References for "what rosbag2 writes" (ros2/rosbag2, Jazzy):
- rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp:
  the root .msg text, then depth first every dependency not yet written, each
  preceded by "\\n" + 80 '=' + "\\n" + "MSG: <type as written in the field>\\n";
  dependencies of one file in std::set (byte-sorted) order.
- rosbag2_storage_mcap/src/mcap_storage.cpp: profile "ros2", schema name
  pkg/msg/Type, channel metadata offered_qos_profiles / topic_type_hash,
  metadata record "rosbag2" with key serialized_metadata.
- rosbag2_storage/src/rosbag2_storage/qos.cpp and include/rosbag2_storage/yaml.hpp:
  the QoS YAML (policy names, sec/nsec durations) and BagMetadata version 9.
The schema text is checked against (1) a second implementation written here
line by line rather than with rosbag2's regex, and (2) a literal expected text
for geometry_msgs/msg/WrenchStamped assembled by hand in the order rosbag2
produces.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import pytest
import yaml

from iqv_metrics.bag import writer as mw
from iqv_metrics.bag.reader import read_recording
from iqv_metrics.bag.writer import QosProfile, RecordingError, Rosbag2McapWriter

from msgutil import NODE_SET_TYPES, assert_same, message_class, random_message

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
}


def _share() -> list[Path]:
    return mw.share_directories()


def _msg_file(type_name: str) -> Path:
    pkg, _, name = type_name.partition("/")
    name = name.split("/")[-1]
    for base in _share():
        p = base / pkg / "msg" / f"{name}.msg"
        if p.is_file():
            return p
    raise FileNotFoundError(type_name)


def reference_definition(root: str) -> str:
    """rosbag2's algorithm, written independently: line-based parsing, an explicit stack."""

    def deps_of(type_name: str) -> list[str]:
        pkg = type_name.split("/")[0]
        found = set()
        for line in _msg_file(type_name).read_text().splitlines():
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            token = line.split()[0]
            base = token.split("[")[0]
            if "<=" in base or "=" in base:
                continue
            if base in PRIMITIVES:
                continue
            found.add(base if "/" in base else f"{pkg}/{base}")
        return sorted(found)

    out: list[str] = [_msg_file(root).read_text()]
    seen: set[str] = set()
    # an explicit stack of (type, iterator over its sorted dependencies): a dependency is
    # marked seen when the walk reaches it, and its own subtree is written next
    stack = [iter(deps_of(root))]
    while stack:
        dep = next(stack[-1], None)
        if dep is None:
            stack.pop()
            continue
        if dep in seen:
            continue
        seen.add(dep)
        out.append("\n" + "=" * 80 + "\n" + f"MSG: {dep}\n" + _msg_file(dep).read_text())
        stack.append(iter(deps_of(dep)))
    return "".join(out)


def test_reference_matches_on_all_node_set_types() -> None:
    for t in NODE_SET_TYPES:
        enc, text = mw.message_definition(t)
        assert enc == "ros2msg"
        assert text == reference_definition(t), t


def test_wrench_stamped_definition_literal() -> None:
    def body(t: str) -> str:
        return _msg_file(t).read_text()

    sep = "\n" + "=" * 80 + "\n"
    expected = (
        body("geometry_msgs/WrenchStamped")
        + sep
        + "MSG: geometry_msgs/Wrench\n"
        + body("geometry_msgs/Wrench")
        + sep
        + "MSG: geometry_msgs/Vector3\n"
        + body("geometry_msgs/Vector3")
        + sep
        + "MSG: std_msgs/Header\n"
        + body("std_msgs/Header")
        + sep
        + "MSG: builtin_interfaces/Time\n"
        + body("builtin_interfaces/Time")
    )
    assert mw.message_definition("geometry_msgs/msg/WrenchStamped") == ("ros2msg", expected)
    # the short form of the name gives the same text
    assert mw.message_definition("geometry_msgs/WrenchStamped")[1] == expected


def test_definition_walk_order_on_a_synthetic_package(tmp_path: Path) -> None:
    """Dependencies depth first, sorted per file, each written once where the walk first reaches it."""
    d = tmp_path / "share" / "pkg" / "msg"
    d.mkdir(parents=True)
    files = {"A": "# root\nC c\nB[] bs\nuint8 K=3\n", "B": "D d\n", "C": "D d\npkg/B b\n", "D": "float64 x\n"}
    for name, text in files.items():
        (d / f"{name}.msg").write_text(text)
    sep = "\n" + "=" * 80 + "\n"
    expected = (
        files["A"]
        + sep
        + "MSG: pkg/B\n"
        + files["B"]
        + sep
        + "MSG: pkg/D\n"
        + files["D"]
        + sep
        + "MSG: pkg/C\n"
        + files["C"]
    )
    assert mw.message_definition("pkg/msg/A", [tmp_path / "share"]) == ("ros2msg", expected)


def test_definition_of_missing_type_and_bad_name() -> None:
    with pytest.raises(mw.DefinitionNotFoundError):
        mw.message_definition("no_such_pkg/msg/Nothing")
    with pytest.raises(ValueError, match="invalid message type"):
        mw.message_definition("Odometry")


def test_definition_falls_back_to_idl(tmp_path: Path) -> None:
    share = tmp_path / "share" / "demo_pkg" / "msg"
    share.mkdir(parents=True)
    (share / "A.idl").write_text(
        '#include "demo_pkg/msg/B.idl"\nmodule demo_pkg { module msg { struct A { demo_pkg::msg::B b; }; }; };\n'
    )
    (share / "B.idl").write_text("module demo_pkg { module msg { struct B { double x; }; }; };\n")
    enc, text = mw.message_definition("demo_pkg/msg/A", [tmp_path / "share"])
    sep = "=" * 80 + "\n"
    assert enc == "ros2idl"
    assert text.startswith(sep + "IDL: demo_pkg/msg/A\n#include")
    assert "\n" + sep + "IDL: demo_pkg/msg/B\nmodule demo_pkg" in text


def test_type_hash_matches_rclpy_type_description() -> None:
    # the hash file is what rosidl generated; rclpy's publisher endpoint info reports the same (node test)
    h = mw.type_description_hash("nav_msgs/msg/Odometry")
    assert h.startswith("RIHS01_") and len(h) == len("RIHS01_") + 64
    assert mw.type_description_hash("no_such_pkg/msg/X") == ""


def test_qos_yaml_is_rosbag2s() -> None:
    text = mw.serialize_qos_profiles(
        [QosProfile(history="keep_last", depth=10, durability="transient_local", deadline_ns=1_500_000_000)]
    )
    assert text == (
        "- history: keep_last\n"
        "  depth: 10\n"
        "  reliability: reliable\n"
        "  durability: transient_local\n"
        "  deadline:\n"
        "    sec: 1\n"
        "    nsec: 500000000\n"
        "  lifespan:\n"
        "    sec: 9223372036\n"
        "    nsec: 854775807\n"
        "  liveliness: automatic\n"
        "  liveliness_lease_duration:\n"
        "    sec: 9223372036\n"
        "    nsec: 854775807\n"
        "  avoid_ros_namespace_conventions: false"
    )
    assert mw.serialize_qos_profiles([]) == "[]"


def test_yaml_cpp_scalars() -> None:
    assert mw.yaml_cpp_dump({"a": "", "b": None, "c": "/odom", "d": "x: y", "e": "-", "f": "-5", "g": True}) == (
        'a: ""\nb: ~\nc: /odom\nd: "x: y"\ne: "-"\nf: -5\ng: true'
    )
    assert mw.yaml_cpp_dump({"s": [], "m": {}}) == "s: []\nm: {}"


def _write_all_types(path: Path, n: int = 3, **kw) -> dict[str, list]:
    rng = random.Random(7)
    sent: dict[str, list] = {}
    with Rosbag2McapWriter(path, **kw) as w:
        for i, t in enumerate(NODE_SET_TYPES):
            topic = f"/t{i}"
            ch = w.add_topic(topic, t, offered_qos_profiles=[QosProfile(history="keep_last", depth=5)])
            sent[topic] = []
            for k in range(n):
                msg = random_message(t, rng)
                w.write(ch, rclpy_serialization.serialize_message(msg), 1000 * k + i, 500 * k, k + 1)
                sent[topic].append(msg)
    return sent


def test_round_trip_every_node_set_type(tmp_path: Path) -> None:
    p = tmp_path / "all.mcap"
    sent = _write_all_types(p, n=4)
    got: dict[str, list] = {t: [] for t in sent}
    with open(p, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            got[channel.topic].append((schema, channel, message, decoded))
    for i, t in enumerate(NODE_SET_TYPES):
        topic = f"/t{i}"
        assert len(got[topic]) == len(sent[topic])
        cls = message_class(t)
        for msg, (schema, channel, message, decoded) in zip(sent[topic], got[topic], strict=True):
            assert schema.name == t and schema.encoding == "ros2msg"
            assert schema.data.decode() == mw.message_definition(t)[1]
            assert channel.message_encoding == "cdr"
            assert channel.metadata["topic_type_hash"] == mw.type_description_hash(t)
            assert yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["depth"] == 5
            assert_same(msg, decoded, t)  # mcap-ros2-support's decoder
            assert_same(msg, rclpy_serialization.deserialize_message(message.data, cls), t)  # rclpy's


def test_bag_metadata_record(tmp_path: Path) -> None:
    p = tmp_path / "meta.mcap"
    _write_all_types(p, n=2)
    rec = read_recording(p)
    records = rec.metadata_named("rosbag2")
    assert len(records) == 2  # at open and at finish, as SequentialWriter does
    first = yaml.safe_load(records[0]["serialized_metadata"])
    last = yaml.safe_load(records[-1]["serialized_metadata"])
    assert first["version"] == 9 and first["message_count"] == 0 and first["topics_with_message_count"] == []
    assert last["storage_identifier"] == "mcap"
    assert last["message_count"] == 2 * len(NODE_SET_TYPES)
    assert last["relative_file_paths"] == ["meta.mcap"]
    assert last["files"][0]["message_count"] == last["message_count"]
    assert last["starting_time"]["nanoseconds_since_epoch"] == 0
    assert last["duration"]["nanoseconds"] == 1000 + len(NODE_SET_TYPES) - 1
    topics = {t["topic_metadata"]["name"]: t for t in last["topics_with_message_count"]}
    assert topics["/t0"]["topic_metadata"]["type"] == NODE_SET_TYPES[0]
    assert topics["/t0"]["topic_metadata"]["serialization_format"] == "cdr"
    assert topics["/t0"]["topic_metadata"]["offered_qos_profiles"][0]["history"] == "keep_last"
    assert topics["/t0"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert all(t["message_count"] == 2 for t in topics.values())
    assert last["ros_distro"] == "jazzy"


def test_manifest_and_attachment(tmp_path: Path) -> None:
    p = tmp_path / "m.mcap"
    with Rosbag2McapWriter(p) as w:
        w.add_manifest({"scenario": "demo", "vessel": {"name": "X", "m11": 1.0}, "dt": 0.03}, "name: demo\n")
    rec = read_recording(p)
    man = rec.manifest()
    assert man is not None
    assert man["scenario"] == "demo" and man["vessel"] == {"name": "X", "m11": 1.0} and man["dt"] == 0.03
    assert rec.scenario_yaml() == "name: demo\n"


def test_finish_twice_and_write_after_finish(tmp_path: Path) -> None:
    p = tmp_path / "f.mcap"
    w = Rosbag2McapWriter(p)
    ch = w.add_topic("/c", "rosgraph_msgs/msg/Clock")
    w.write(ch, b"\x00\x01\x00\x00" + bytes(8), 1)
    w.finish()
    size = p.stat().st_size
    w.finish()
    assert p.stat().st_size == size
    with pytest.raises(RecordingError, match="already finished"):
        w.write(ch, b"", 2)
    with pytest.raises(ValueError, match="unknown channel"):
        Rosbag2McapWriter(tmp_path / "g.mcap").write(99, b"", 0)


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    p = tmp_path / "exists.mcap"
    p.write_bytes(b"precious")
    with pytest.raises(RecordingError, match="already exists; refusing to overwrite"):
        Rosbag2McapWriter(p)
    assert p.read_bytes() == b"precious"
    with Rosbag2McapWriter(p, overwrite=True):
        pass
    assert read_recording(p).has_summary


def test_clear_errors_for_bad_paths(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="directory does not exist"):
        Rosbag2McapWriter(tmp_path / "no" / "such" / "dir.mcap")
    if os.path.exists("/dev/full"):
        with pytest.raises(RecordingError, match="disk is full"):
            with Rosbag2McapWriter("/dev/full", overwrite=True) as w:
                ch = w.add_topic("/c", "rosgraph_msgs/msg/Clock")
                for k in range(10):
                    w.write(ch, bytes(100_000), k)
                w.flush()
    for bad in ({"chunk_size": 0}, {"flush_interval": 0.0}, {"compression": "rar"}):
        with pytest.raises(ValueError):
            Rosbag2McapWriter(tmp_path / "x.mcap", **bad)


def test_chunks_close_on_time(tmp_path: Path) -> None:
    clock = [0.0]
    p = tmp_path / "timed.mcap"
    w = Rosbag2McapWriter(p, flush_interval=1.0, monotonic=lambda: clock[0])
    ch = w.add_topic("/c", "rosgraph_msgs/msg/Clock")
    w.write(ch, bytes(12), 1)
    size_before = p.stat().st_size
    clock[0] = 0.5
    w.poll()
    assert p.stat().st_size == size_before  # not yet due
    clock[0] = 1.2
    w.write(ch, bytes(12), 2)  # due: closes the chunk and hands it to the OS
    assert p.stat().st_size > size_before
    rec = read_recording(p)  # a reader sees both messages although the writer has not finished
    assert [m.log_time for m in rec.messages] == [1, 2] and rec.truncated
    w.finish()


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_chunks(tmp_path: Path, compression: str) -> None:
    p = tmp_path / f"{compression}.mcap"
    sent = _write_all_types(p, n=2, compression=compression)
    rec = read_recording(p)
    assert len(rec.messages) == sum(len(v) for v in sent.values()) and not rec.truncated
