"""An MCAP file writer that writes what ``mcap.writer.Writer`` writes, record for record and
byte for byte, with the hot path (message -> chunk -> compression -> file) done without
per-message record objects (no rclpy)."""
import array
import io
import struct
import sys
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX = 0x05, 0x06, 0x07
#: opcode, record length, channel id, sequence, log time, publish time (the Message record head)
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
#: opcode, record length, start time, end time, uncompressed size, uncompressed crc
_CHUNK_HEAD = struct.Struct('<BQQQQI')
#: opcode, record length, channel id, byte length of the (log time, offset) entries
_MESSAGE_INDEX_HEAD = struct.Struct('<BQHI')
_LITTLE_ENDIAN = sys.byteorder == 'little'


def _chunk_compressor(compression):
    """``(name in the Chunk record, function bytes-like -> bytes)``; the C libraries mcap uses,
    with mcap's settings (lz4 frame defaults, zstd level 3), so chunks are identical."""
    if compression == 'lz4':
        import lz4.frame
        return 'lz4', lz4.frame.compress
    if compression == 'zstd':
        import zstandard
        return 'zstd', zstandard.ZstdCompressor(level=3).compress
    return '', None


class McapFileWriter:
    """Writes one chunked, indexed MCAP file, record for record what ``mcap.writer.Writer``
    (``index_types=ALL``, schemas/channels/statistics/summary offsets on) writes for the same
    calls; a test compares the two byte for byte.

    Why not ``mcap.writer.Writer``: it builds every message as a ``Message`` object, copies the
    data into a ``BytesIO``, copies the chunk out (``getvalue``), copies the compressed chunk
    into another ``BytesIO`` and out again, and rewrites record lengths with seeks.  Here a
    message is one ``pack_into`` of its 31-byte head and one copy of its data into a reused
    chunk buffer; the chunk is compressed from that buffer (lz4/zstd in C, which release the
    GIL) and leaves, with its message indexes, in a single ``writev``.

    ``stream`` needs ``write``, ``tell`` and optionally ``writev(pieces)``; a raw file object
    (``io.RawIOBase``) gets a ``BufferedWriter``, as ``mcap.writer.Writer`` gives it.
    """

    def __init__(self, stream, chunk_size, compression, enable_crcs=False):
        self._stream = io.BufferedWriter(stream) if isinstance(stream, io.RawIOBase) else stream
        self._chunk_size = int(chunk_size)
        self._compression_name, self._compress = _chunk_compressor(compression)
        self._compression_field = struct.pack('<I', len(self._compression_name)) + \
            self._compression_name.encode()
        self._enable_crcs = bool(enable_crcs)
        self._buffer = bytearray(self._chunk_size + 64 * 1024)
        self._used = 0  # bytes of the open chunk in _buffer
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._chunk_index_entries = {}  # channel id -> array('Q') [log_time, offset, ...]
        self._schemas = {}
        self._channels = {}
        self._chunk_indexes = []
        self._metadata_indexes = []
        self._channel_message_counts = {}
        self._message_count = 0
        self._message_start = 0
        self._message_end = 0
        self._metadata_count = 0
        self._chunk_count = 0

    # -- output ------------------------------------------------------------------------------
    def _write_pieces(self, pieces):
        writev = getattr(self._stream, 'writev', None)
        if writev is not None:
            writev(pieces)
        else:
            self._stream.write(b''.join(pieces))

    def _write_records(self, build):
        """Write the records ``build(RecordBuilder)`` adds, straight to the file."""
        builder = RecordBuilder()
        build(builder)
        data = builder.end()
        self._stream.write(data)
        return len(data)

    def _append_to_chunk(self, data):
        end = self._used + len(data)
        self._buffer[self._used:end] = data  # grows the buffer when the chunk outgrows it
        self._used = end

    # -- records -------------------------------------------------------------------------------
    def start(self, profile, library):
        self._stream.write(_MCAP_MAGIC)
        self._write_records(Header(profile, library).write)

    def register_schema(self, name, encoding, data):
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas[schema.id] = schema
        builder = RecordBuilder()
        schema.write(builder)
        self._append_to_chunk(builder.end())
        self._maybe_finish_chunk()
        return schema.id

    def register_channel(self, topic, message_encoding, schema_id, metadata):
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata))
        self._channels[channel.id] = channel
        builder = RecordBuilder()
        channel.write(builder)
        self._append_to_chunk(builder.end())
        self._maybe_finish_chunk()
        return channel.id

    def add_message(self, channel_id, log_time, data, publish_time, sequence):
        """Append one Message record to the open chunk (``data``: any bytes-like object)."""
        size = len(data)
        offset = self._used
        end = offset + _MESSAGE_HEAD.size + size
        buffer = self._buffer
        if end > len(buffer):
            buffer.extend(bytes(end - len(buffer)))
        _MESSAGE_HEAD.pack_into(buffer, offset, _OP_MESSAGE, _MESSAGE_HEAD.size - 9 + size,
                                channel_id, sequence, log_time, publish_time)
        buffer[offset + _MESSAGE_HEAD.size:end] = data
        self._used = end
        if self._message_count == 0:
            self._message_start = self._message_end = log_time
        elif log_time < self._message_start:
            self._message_start = log_time
        if log_time > self._message_end:
            self._message_end = log_time
        self._message_count += 1
        counts = self._channel_message_counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        if self._chunk_messages == 0:
            self._chunk_start = self._chunk_end = log_time
        else:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            if log_time > self._chunk_end:
                self._chunk_end = log_time
        self._chunk_messages += 1
        entries = self._chunk_index_entries.get(channel_id)
        if entries is None:
            entries = self._chunk_index_entries[channel_id] = array.array('Q')
        entries.append(log_time)
        entries.append(offset)
        if end > self._chunk_size:
            self.finish_chunk()

    def _maybe_finish_chunk(self):
        if self._used > self._chunk_size:
            self.finish_chunk()

    def finish_chunk(self):
        """Compress and write the open chunk and its message indexes (if it has messages)."""
        if self._chunk_messages == 0:
            return  # like mcap: schema/channel records wait for the next chunk with messages
        used = self._used
        with memoryview(self._buffer) as whole, whole[:used] as chunk:
            crc = zlib.crc32(chunk) if self._enable_crcs else 0
            compressed = self._compress(chunk) if self._compress is not None else chunk
            head = _CHUNK_HEAD.pack(_OP_CHUNK, 8 + 8 + 8 + 4 + len(self._compression_field) + 8
                                    + len(compressed), self._chunk_start, self._chunk_end, used,
                                    crc) + self._compression_field + \
                struct.pack('<Q', len(compressed))
            chunk_offset = self._stream.tell()
            chunk_length = len(head) + len(compressed)
            index_offsets = {}
            index_pieces = []
            position = chunk_offset + chunk_length
            for channel_id, entries in self._chunk_index_entries.items():
                if not _LITTLE_ENDIAN:
                    entries.byteswap()
                body = entries.tobytes()
                index_offsets[channel_id] = position
                index_pieces.append(_MESSAGE_INDEX_HEAD.pack(_OP_MESSAGE_INDEX, 6 + len(body),
                                                             channel_id, len(body)))
                index_pieces.append(body)
                position += _MESSAGE_INDEX_HEAD.size + len(body)
            self._write_pieces([head, compressed] + index_pieces)
            del compressed  # may be a view of the buffer (no compression)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_offset, chunk_length=chunk_length,
            message_index_offsets=index_offsets,
            message_index_length=position - chunk_offset - chunk_length,
            compression=self._compression_name, compressed_size=chunk_length - len(head),
            uncompressed_size=used))
        self._chunk_count += 1
        self._used = 0
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0
        self._chunk_index_entries = {}

    def add_metadata(self, name, data):
        """A Metadata record, written at once (outside any chunk, as mcap does)."""
        offset = self._stream.tell()
        length = self._write_records(Metadata(name=name, metadata=data).write)
        self._metadata_count += 1
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def finish(self):
        """Last chunk, DataEnd, summary (schemas, channels, statistics, chunk/attachment/
        metadata indexes, summary offsets), footer and closing magic."""
        self.finish_chunk()
        self._write_records(DataEnd(0).write)
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets = []

        def group(opcode, records):
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=builder.count - start))

        statistics = Statistics(
            attachment_count=0, channel_count=len(self._channels),
            channel_message_counts=self._channel_message_counts,
            chunk_count=self._chunk_count, message_count=self._message_count,
            metadata_count=self._metadata_count,
            message_start_time=self._message_start if self._message_count else 0,
            message_end_time=self._message_end if self._message_count else 0,
            schema_count=len(self._schemas))
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        summary_crc = 0
        if self._enable_crcs:
            summary_crc = zlib.crc32(summary)
            summary_crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4,
                                                 summary_start if summary else 0,
                                                 summary_offset_start), summary_crc)
        footer_builder = RecordBuilder()
        Footer(summary_start=summary_start if summary else 0,
               summary_offset_start=summary_offset_start,
               summary_crc=summary_crc).write(footer_builder)
        self._write_pieces([summary, footer_builder.end(), _MCAP_MAGIC])
        flush = getattr(self._stream, 'flush', None)
        if flush is not None:
            flush()
