"""A second copy of each channel's definition, outside the chunks (pure: no rclpy).

MCAP puts a topic's Schema and Channel records into the chunk that holds the
topic's first message, and a finished file repeats them in its summary. A bit
flipped in that first chunk fails the chunk's CRC and the reader skips the
chunk: without another copy every later message of those topics would be on an
unknown channel, and the whole recording would read as empty. The reader then
takes the definitions from the summary (protected by the summary CRC). A file
left by a killed recorder has no summary, so the writer also writes, when it
registers a topic, one Metadata record named ``iqv_channel`` holding the
channel and its schema, with a CRC-32 of its own (key ``record_crc32``, the
same rule as the manifest's ``manifest_crc32``). Metadata records go straight
to the file, never into a chunk, so the copy is on disk no later than the chunk.

Keys of an ``iqv_channel`` record (all strings): ``channel_id``, ``topic``,
``message_encoding``, ``channel_metadata`` (JSON object), ``schema_id``,
``schema_name``, ``schema_encoding``, ``schema_data`` (the definition text,
UTF-8), ``record_crc32`` (8 hex digits).
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Mapping

from mcap.records import Channel, Schema

#: Name of the Metadata record that repeats one channel and its schema.
CHANNEL_RECORD = "iqv_channel"
#: Key of that record holding the CRC-32 (8 hex digits) of its other keys and values.
CHANNEL_CRC_KEY = "record_crc32"

__all__ = ["CHANNEL_CRC_KEY", "CHANNEL_RECORD", "channel_record", "parse_channel_record", "record_crc32"]


def record_crc32(record: Mapping[str, str], crc_key: str) -> int:
    """CRC-32 of a metadata record's keys and values except ``crc_key`` (sorted, as UTF-8 JSON)."""
    body = {k: v for k, v in record.items() if k != crc_key}
    return zlib.crc32(json.dumps(body, sort_keys=True, ensure_ascii=False).encode("utf-8"))


def channel_record(schema: Schema, channel: Channel) -> dict[str, str]:
    """The ``iqv_channel`` record of ``channel`` (whose schema is ``schema``; its data UTF-8 text)."""
    if channel.schema_id != schema.id:
        raise ValueError(f"channel {channel.topic}: schema_id {channel.schema_id} is not schema {schema.id}")
    record = {
        "channel_id": str(channel.id),
        "topic": channel.topic,
        "message_encoding": channel.message_encoding,
        "channel_metadata": json.dumps(dict(channel.metadata), sort_keys=True),
        "schema_id": str(schema.id),
        "schema_name": schema.name,
        "schema_encoding": schema.encoding,
        "schema_data": schema.data.decode("utf-8"),
    }
    record[CHANNEL_CRC_KEY] = f"{record_crc32(record, CHANNEL_CRC_KEY):08x}"
    return record


def parse_channel_record(record: Mapping[str, str]) -> tuple[Schema, Channel]:
    """(schema, channel) from an ``iqv_channel`` record; ValueError naming what is wrong."""
    stored = record.get(CHANNEL_CRC_KEY)
    computed = f"{record_crc32(record, CHANNEL_CRC_KEY):08x}"
    if stored != computed:
        raise ValueError(f"{CHANNEL_CRC_KEY}: stored {stored}, computed {computed}")
    try:
        metadata = json.loads(record["channel_metadata"])
        schema = Schema(
            id=int(record["schema_id"]),
            name=record["schema_name"],
            encoding=record["schema_encoding"],
            data=record["schema_data"].encode("utf-8"),
        )
        channel = Channel(
            id=int(record["channel_id"]),
            topic=record["topic"],
            message_encoding=record["message_encoding"],
            metadata={str(k): str(v) for k, v in metadata.items()},
            schema_id=schema.id,
        )
    except KeyError as exc:
        raise ValueError(f"missing key {exc.args[0]!r}") from exc
    except (TypeError, AttributeError) as exc:  # channel_metadata not a JSON object
        raise ValueError(f"channel_metadata: expected a JSON object ({exc})") from exc
    return schema, channel
