"""MCAP files: a writer that survives a kill, a reader of protobuf and JSON channels, recovery
of an unfinished file, and ``mcap doctor``-style checks.

Messages of Foxglove's published schemas (``foxglove.CompressedImage``,
``foxglove.FrameTransforms``, ...) are protobuf, from ``foxglove-schemas-protobuf``; modsoccer's
own records are JSON with a JSON Schema (``jsonschema`` encoding), which Foxglove reads too.

Durability: the file is written as ``NAME.partial`` and renamed when complete. The ``mcap``
writer buffers the chunk in progress and writes every finished chunk in one write straight to
the file (no Python buffer in between), so a process killed mid-file leaves every finished
chunk on disk: :func:`recover` keeps them all, and loses only the chunk in progress. An
unfinished file reads as zero messages through ``mcap.reader.make_reader`` (it looks for the
summary at the end); a streaming read over its complete records finds them.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from modsoccer.errors import UsageError
from modsoccer.io.atomic import PARTIAL_SUFFIX, atomic_path, check_writable

MAGIC = b"\x89MCAP0\r\n"
COMPRESSIONS = ("zstd", "lz4", "none")


class _WriteThrough:
    """A file whose writes go straight to the OS: a finished chunk survives a SIGKILL.

    (``mcap``'s writer wraps a raw file in a ``BufferedWriter``; this object is not one.)
    """

    def __init__(self, path: Path) -> None:
        self._raw = open(path, "wb", buffering=0)  # noqa: SIM115 (closed by close())

    def write(self, data: bytes) -> int:  # noqa: D102
        view = memoryview(data)
        while view:
            view = view[self._raw.write(view) :]
        return len(data)

    def tell(self) -> int:  # noqa: D102
        return self._raw.tell()

    def flush(self) -> None:  # noqa: D102
        pass

    def close(self) -> None:  # noqa: D102
        self._raw.close()


class McapLog:
    """A chunked, compressed MCAP file of protobuf and JSON channels.

    Written as ``path.partial``; :meth:`close` finishes it and renames it to ``path``. After
    an error, :meth:`abort` finishes what was written and leaves it as ``path.partial``
    (complete as far as it goes, never under the final name).

    Args:
        path: The final file name.
        chunk_size: Bytes of messages a chunk holds before it is compressed and written: what
            a kill can lose at most.
        compression: ``zstd``, ``lz4`` or ``none``.
        profile: The MCAP header's profile (empty: none).
        library: The MCAP header's library string.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        profile: str = "",
        library: str = "modsoccer",
    ) -> None:
        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise UsageError(
                f"unknown compression {compression!r}: choose one of {', '.join(COMPRESSIONS)}"
            )
        self.path = check_writable(path)
        self.partial = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
        self._file = _WriteThrough(self.partial)
        self._writer = Writer(
            self._file,
            chunk_size=chunk_size,
            compression=CompressionType[compression.upper()],
        )
        self._writer.start(profile=profile, library=library)
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema name)
        self._schemas: dict[tuple[str, str], int] = {}  # (encoding, name) -> schema id
        self.messages = 0
        self._open = True

    # ------------------------------------------------------------------ channels
    def _channel(self, topic: str, schema: str, make: Any) -> int:
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != schema:
                raise ValueError(f"topic {topic!r} carries {known[1]}, not {schema}")
            return known[0]
        schema_encoding, data, message_encoding = make()
        key = (schema_encoding, schema)
        if key not in self._schemas:
            self._schemas[key] = self._writer.register_schema(schema, schema_encoding, data)
        channel = self._writer.register_channel(topic, message_encoding, self._schemas[key])
        self._channels[topic] = (channel, schema)
        return channel

    def write_proto(self, topic: str, message: Any, log_time: int) -> None:
        """Write a protobuf message (e.g. a ``foxglove.CompressedImage``) at ``log_time`` ns."""
        from mcap_protobuf.schema import build_file_descriptor_set

        cls = type(message)
        name = cls.DESCRIPTOR.full_name
        channel = self._channel(
            topic,
            name,
            lambda: ("protobuf", build_file_descriptor_set(cls).SerializeToString(), "protobuf"),
        )
        self._add(channel, message.SerializeToString(), log_time)

    def write_json(self, topic: str, schema: str, json_schema: dict, record: dict, log_time: int):
        """Write a JSON record on ``topic``, whose JSON Schema, named ``schema``, is given."""
        channel = self._channel(
            topic, schema, lambda: ("jsonschema", json.dumps(json_schema).encode(), "json")
        )
        self._add(channel, json.dumps(record, allow_nan=False).encode(), log_time)

    def _add(self, channel: int, data: bytes, log_time: int) -> None:
        self._writer.add_message(channel, log_time, data, log_time, self.messages)
        self.messages += 1

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        """A metadata record: strings as they are, anything else as JSON."""
        self._writer.add_metadata(
            name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        )

    # ------------------------------------------------------------------ ending
    def _finish(self) -> None:
        if self._open:
            self._open = False
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def close(self) -> Path:
        """Finish the file and rename it into place; returns its path."""
        self._finish()
        os.replace(self.partial, self.path)
        return self.path

    def abort(self) -> Path:
        """Finish what was written and leave it as ``path.partial``; returns that path."""
        self._finish()
        return self.partial


# ---------------------------------------------------------------------- reading
class _JsonDecoderFactory:
    """Decodes ``json`` messages (``mcap``'s decoder-factory interface)."""

    def decoder_for(self, message_encoding: str, schema):  # noqa: D102
        return json.loads if message_encoding == "json" else None


def decoder_factories() -> list:
    """Decoders for every channel modsoccer writes: protobuf and JSON."""
    from mcap_protobuf.decoder import DecoderFactory

    return [DecoderFactory(), _JsonDecoderFactory()]


@dataclass(frozen=True)
class Message:
    """One decoded message.

    Attributes:
        topic: Its channel's topic.
        schema: Its schema's name (``foxglove.CompressedImage``, ``modsoccer.Step``...).
        log_time: Nanoseconds.
        data: A protobuf message object or a JSON value.
    """

    topic: str
    schema: str
    log_time: int
    data: Any


def read_messages(
    path: str | os.PathLike, topics: Iterable[str] | None = None
) -> Iterator[Message]:
    """The decoded messages of a finished MCAP file, in log-time order."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=decoder_factories())
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=list(topics) if topics is not None else None
        ):
            yield Message(channel.topic, schema.name if schema else "", message.log_time, decoded)


def read_metadata(path: str | os.PathLike) -> list[tuple[str, dict[str, str]]]:
    """The metadata records of a finished MCAP file, ``(name, values)`` in file order."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(m.name, dict(m.metadata)) for m in make_reader(f).iter_metadata()]


# ---------------------------------------------------------------------- recovery
def _complete_length(f) -> int:
    """Bytes of ``f`` up to the end of its last complete record (after the magic)."""
    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    if f.read(len(MAGIC)) != MAGIC:
        raise UsageError(f"{f.name} is not an MCAP file (its magic is wrong)")
    end = len(MAGIC)
    while end + 9 <= size:
        f.seek(end + 1)
        length = int.from_bytes(f.read(8), "little")
        if end + 9 + length > size:
            break
        end += 9 + length
    return end


def recover(partial: str | os.PathLike, out: str | os.PathLike) -> dict:
    """Copy every complete record of an MCAP file, finished or not, into a finished file.

    A record cut off by the end of the file (the chunk being written when the writer was
    killed) is dropped, as is anything after a chunk that fails its CRC. Schemas, channels,
    messages and metadata keep their order; the new file gets its own index and summary.

    Returns:
        ``{"messages", "chunks", "metadata", "kept_bytes", "dropped_bytes", "finished"}``:
        ``finished`` says the input already had its footer.
    """
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel as ChannelRecord
    from mcap.records import Chunk, Footer, Header, Metadata, Schema
    from mcap.records import Message as MessageRecord
    from mcap.stream_reader import StreamReader, breakup_chunk
    from mcap.writer import CompressionType, Writer

    partial = Path(partial)
    if not partial.is_file():
        raise UsageError(f"{partial} is not a file")
    with open(partial, "rb") as f:
        keep = _complete_length(f)
        f.seek(0)
        data = f.read(keep)
    size = partial.stat().st_size
    counts = {"messages": 0, "chunks": 0, "metadata": 0}
    finished = False
    with atomic_path(out) as tmp, open(tmp, "wb") as target:
        writer = Writer(target, compression=CompressionType.ZSTD)
        header = None
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        records = StreamReader(io.BytesIO(data), emit_chunks=True).records
        try:
            for record in records:
                if header is None:
                    if not isinstance(record, Header):
                        break
                    header = record
                    writer.start(profile=record.profile, library=record.library)
                    continue
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except (McapError, ValueError):
                        break  # a damaged chunk: keep what came before it
                    counts["chunks"] += 1
                elif isinstance(record, Footer):
                    finished = True
                    break
                else:
                    inner = [record]
                for r in inner:
                    if isinstance(r, Schema) and r.id not in schemas:
                        schemas[r.id] = writer.register_schema(r.name, r.encoding, r.data)
                    elif isinstance(r, ChannelRecord) and r.id not in channels:
                        channels[r.id] = writer.register_channel(
                            r.topic, r.message_encoding, schemas.get(r.schema_id, 0), r.metadata
                        )
                    elif isinstance(r, MessageRecord) and r.channel_id in channels:
                        writer.add_message(
                            channels[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence
                        )
                        counts["messages"] += 1
                    elif isinstance(r, Metadata):
                        writer.add_metadata(r.name, r.metadata)
                        counts["metadata"] += 1
        except EndOfFile:
            pass  # the complete records end here
        if header is None:
            raise UsageError(f"{partial} holds no complete MCAP header: nothing to recover")
        writer.finish()
    dropped = 0 if finished else size - keep
    return {**counts, "kept_bytes": size - dropped, "dropped_bytes": dropped, "finished": finished}


# ---------------------------------------------------------------------- checks
def check(path: str | os.PathLike) -> list[str]:
    """``mcap doctor``-style checks of a finished MCAP file; returns the problems found.

    Checks: the magic at both ends; a header first and a footer last; every chunk's CRC and
    compression; every message's log time within its chunk's range; schemas before the
    channels that use them and channels before their messages; log times that never go back
    on a channel; a summary whose statistics (message, chunk, channel, schema and metadata
    counts, per-channel counts, time range) and chunk indexes match the data; every message
    decodable with its schema.
    """
    from mcap.reader import make_reader
    from mcap.records import Channel as ChannelRecord
    from mcap.records import Chunk, Footer, Header, Metadata, Schema
    from mcap.records import Message as MessageRecord
    from mcap.stream_reader import StreamReader, breakup_chunk

    problems: list[str] = []
    raw = Path(path).read_bytes()
    if not raw.startswith(MAGIC) or not raw.endswith(MAGIC):
        return ["the magic is missing at the start or the end"]
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    per_channel: dict[int, int] = {}
    last_time: dict[int, int] = {}
    chunks = metadata = messages = 0
    times: list[int] = []
    try:
        records = list(StreamReader(io.BytesIO(raw), emit_chunks=True, validate_crcs=True).records)
    except Exception as error:  # noqa: BLE001 (any damage is a finding)
        return [f"the records do not read: {error!r}"]
    if not records or not isinstance(records[0], Header):
        problems.append("the first record is not a header")
    if not records or not isinstance(records[-1], Footer):
        problems.append("the last record is not a footer")

    def visit(r, chunk=None) -> None:
        nonlocal messages, metadata
        if isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, ChannelRecord):
            if r.schema_id and r.schema_id not in schemas:
                problems.append(f"channel {r.topic} uses schema {r.schema_id} before it is defined")
            channels[r.id] = r
        elif isinstance(r, MessageRecord):
            messages += 1
            if r.channel_id not in channels:
                problems.append(f"a message on channel {r.channel_id} precedes its channel")
            if chunk is not None and not (
                chunk.message_start_time <= r.log_time <= chunk.message_end_time
            ):
                problems.append(f"a message at {r.log_time} lies outside its chunk's time range")
            if r.log_time < last_time.get(r.channel_id, r.log_time):
                problems.append(f"log time goes back on channel {r.channel_id}")
            last_time[r.channel_id] = r.log_time
            per_channel[r.channel_id] = per_channel.get(r.channel_id, 0) + 1
            times.append(r.log_time)
        elif isinstance(r, Metadata):
            metadata += 1

    for record in records:
        if isinstance(record, Chunk):
            chunks += 1
            if record.compression not in ("zstd", "lz4", ""):
                problems.append(f"chunk {chunks} has unknown compression {record.compression!r}")
                continue
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception as error:  # noqa: BLE001 (report any damage, keep checking)
                problems.append(f"chunk {chunks} is damaged: {error}")
                continue
            for r in inner:
                visit(r, record)
        else:
            visit(record)

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=decoder_factories())
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return [*problems, "the file has no summary statistics"]
        stats = summary.statistics
        expect = {
            "messages": (stats.message_count, messages),
            "chunks": (stats.chunk_count, chunks),
            "chunk indexes": (len(summary.chunk_indexes), chunks),
            "channels": (stats.channel_count, len(channels)),
            "schemas": (stats.schema_count, len(schemas)),
            "metadata": (stats.metadata_count, metadata),
        }
        for name, (said, found) in expect.items():
            if said != found:
                problems.append(f"the summary counts {said} {name}, the data holds {found}")
        if dict(stats.channel_message_counts) != per_channel:
            problems.append("the summary's per-channel message counts differ from the data")
        if times and (stats.message_start_time, stats.message_end_time) != (min(times), max(times)):
            problems.append("the summary's time range differs from the messages'")
        try:
            decoded = sum(1 for _ in reader.iter_decoded_messages(log_time_order=False))
        except Exception as error:  # noqa: BLE001
            problems.append(f"a message does not decode: {error}")
        else:
            if decoded != messages:
                problems.append(f"{decoded} messages decode of {messages}")
    return problems
