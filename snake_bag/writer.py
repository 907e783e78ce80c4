"""Writing rosbag2-compatible MCAP bag folders, crash-safely (no rclpy).

A bag is a folder ``<name>/`` holding ``<name>_0.mcap``, ``<name>_1.mcap``, ... (one per split)
and ``metadata.yaml`` (:mod:`snake_bag.rosbag2_format`).  Each MCAP file has profile ``ros2``,
one ``ros2msg`` schema per type, one ``cdr`` channel per topic with the channel metadata
``offered_qos_profiles`` and ``topic_type_hash``, messages with log time = receive time and
publish time = the sender's timestamp (ns since the Unix epoch), chunked and compressed (zstd,
lz4 or none), and the ``rosbag2`` metadata record when the file is closed.

Crash safety:

- Every record leaves the process in one ``os.write`` (a chunk and its message indexes in one
  ``writev``) as soon as it is complete (no user-space buffer beyond the open chunk), so after
  SIGKILL the page cache holds every completed chunk; the file is
  fsync'ed at most every ``fsync_period`` seconds (and at close), which bounds what a power loss
  can take.  :mod:`snake_bag.recover` turns such a file back into a complete one.
- A chunk is closed when it exceeds ``chunk_size`` bytes or holds messages older than
  ``max_chunk_duration`` seconds (:meth:`BagWriter.poll`), so slow topics reach the disk too.
- ``metadata.yaml`` is written (atomically) when the bag is opened, at every split and at close.
- A failing write (disk full, I/O error) raises :class:`BagWriteError` naming the file and the
  OS error; the writer is then closed for writing.
"""
from dataclasses import dataclass, field
import array
import errno
import io
import os
import struct
import sys
import threading
import time
import zlib
from collections import deque

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)
from mcap.writer import CompressionType

from snake_bag import rosbag2_format as fmt

COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
#: The MCAP C++ writer's default chunk size, which rosbag2 uses.
DEFAULT_CHUNK_SIZE = 768 * 1024
LIBRARY = 'redundant_snake snake_bag (python mcap)'


# ---------------------------------------------------------------------------------------------
# MCAP file writer: the records mcap.writer.Writer writes (same order, same bytes), with the hot
# path (message -> chunk -> compression -> file) done without per-message record objects.
# ---------------------------------------------------------------------------------------------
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


class _LibraryMcapWriter:
    """TEMPORARY (benchmark A/B of issue 10): ``mcap.writer.Writer`` behind McapFileWriter's API."""

    def __init__(self, stream, options):
        from mcap.writer import Writer
        self._writer = Writer(stream, chunk_size=int(options.chunk_size),
                              compression=COMPRESSIONS[options.compression],
                              enable_crcs=bool(options.chunk_crc))
        self.start = self._writer.start
        self.register_schema = self._writer.register_schema
        self.register_channel = self._writer.register_channel
        self.add_message = self._writer.add_message
        self.add_metadata = self._writer.add_metadata
        self.finish_chunk = self._writer.flush
        self.finish = self._writer.finish


def _mcap_file_writer(stream, options):
    """TEMPORARY: SNAKE_BAG_BENCH_MCAP_WRITER=library selects mcap.writer.Writer (benchmark only)."""
    if os.environ.get('SNAKE_BAG_BENCH_MCAP_WRITER') == 'library':
        return _LibraryMcapWriter(stream, options)
    return McapFileWriter(stream, int(options.chunk_size), options.compression,
                          bool(options.chunk_crc))


class BagError(Exception):
    """Base of the bag errors; the message is meant for the user as is."""


class BagExistsError(BagError):
    """The output folder exists and is not empty."""


class BagWriteError(BagError):
    """Writing to the bag failed (disk full, unwritable path, I/O error)."""


@dataclass
class WriterOptions:
    """Storage options (the recorder's YAML/parameters map onto these).

    ``max_bag_size`` [bytes] and ``max_bag_duration`` [s] split the bag (0 = never);
    ``max_chunk_duration`` [s] closes a chunk that holds messages that long;
    ``fsync_period`` [s] bounds how long written data stays only in the page cache
    (negative = never fsync before close).
    """

    compression: str = 'lz4'
    chunk_size: int = DEFAULT_CHUNK_SIZE
    max_bag_size: int = 0
    max_bag_duration: float = 0.0
    max_chunk_duration: float = 1.0
    fsync_period: float = 1.0
    chunk_crc: bool = False
    custom_data: dict = field(default_factory=dict)

    def validate(self):
        if self.compression not in COMPRESSIONS:
            raise ValueError(f'compression {self.compression!r} is not one of '
                             f'{sorted(COMPRESSIONS)}')
        if int(self.chunk_size) < 1024:
            raise ValueError(f'chunk_size {self.chunk_size} must be at least 1024 bytes')
        if self.max_bag_size < 0 or (0 < self.max_bag_size < 1024):
            raise ValueError(f'max_bag_size {self.max_bag_size} must be 0 (no split) or at '
                             'least 1024 bytes (rosbag2_storage_mcap minimum)')
        if self.max_bag_duration < 0:
            raise ValueError(f'max_bag_duration {self.max_bag_duration} must be >= 0')
        if self.max_chunk_duration <= 0:
            raise ValueError(f'max_chunk_duration {self.max_chunk_duration} must be > 0')
        return self


class _DirectFile:
    """A write-only file object that hands every write to the kernel (crash-safe, see above).

    After each fsync the pages written so far are dropped from the page cache
    (``POSIX_FADV_DONTNEED``; they are on the disk by then): a bag is written once at ~100 MB/s
    and not read back while recording, and letting it fill the page cache made the copies into
    the cache the recorder's largest cost late in a 60 s benchmark run (fresh pages for every
    write instead of the same few hundred MB reused).
    """

    def __init__(self, path, fsync_period):
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._position = 0
        self._fsync_period = fsync_period
        self._last_fsync = time.monotonic()
        self._dropped_up_to = 0  # bytes [0, this) are synced and out of the page cache

    def write(self, data):
        view = memoryview(data)
        total = len(view)
        written = 0
        while written < total:
            count = os.write(self._fd, view[written:])
            if count <= 0:
                raise OSError(errno.EIO, 'write returned 0 bytes')
            written += count
        self._position += total
        self._maybe_sync()
        return total

    def writev(self, pieces):
        """Write several buffers in one system call (a chunk and its indexes leave together)."""
        total = sum(len(piece) for piece in pieces)
        written = os.writev(self._fd, pieces)
        if written < total:  # a short write (signal, nearly full disk): finish piece by piece
            skip = written
            for piece in pieces:
                if skip >= len(piece):
                    skip -= len(piece)
                    continue
                view = memoryview(piece)[skip:]
                skip = 0
                while len(view):
                    count = os.write(self._fd, view)
                    if count <= 0:
                        raise OSError(errno.EIO, 'write returned 0 bytes')
                    view = view[count:]
        self._position += total
        self._maybe_sync()
        return total

    def _maybe_sync(self):
        if self._fsync_period >= 0 and time.monotonic() - self._last_fsync >= self._fsync_period:
            self.sync()

    def tell(self):
        return self._position

    def flush(self):
        pass

    def sync(self):
        os.fsync(self._fd)
        self._last_fsync = time.monotonic()
        synced = self._position
        if synced > self._dropped_up_to and hasattr(os, 'posix_fadvise'):
            try:
                os.posix_fadvise(self._fd, self._dropped_up_to, synced - self._dropped_up_to,
                                 os.POSIX_FADV_DONTNEED)
            except OSError:  # advice only: a file system may not take it
                pass
            self._dropped_up_to = synced

    def close(self):
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            finally:
                os.close(self._fd)
                self._fd = None


@dataclass
class TopicRecord:
    """A topic of the bag: what metadata.yaml and the MCAP channel say about it."""

    name: str
    type_name: str
    definition: object  # msg_schemas.definitions.MessageDefinition (or None: empty schema)
    offered_qos_profiles: list
    type_hash: str
    serialization_format: str = fmt.MESSAGE_ENCODING
    message_count: int = 0
    byte_count: int = 0


@dataclass
class _FileStats:
    path: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0


class BagWriter:
    """Writes one bag folder.  Not thread-safe: one thread writes (see :class:`QueuedBagWriter`).

    ``opener(path) -> file object`` replaces the crash-safe file (tests use it to simulate a full
    disk).
    """

    def __init__(self, folder, options=None, opener=None):
        self.options = (options or WriterOptions()).validate()
        self.folder = os.path.abspath(folder)
        self.name = os.path.basename(os.path.normpath(self.folder))
        self._opener = opener or (lambda path: _DirectFile(path, self.options.fsync_period))
        self.topics = {}
        self._files = []
        self._mcap = None
        self._stream = None
        self._schema_ids = {}
        self._channel_ids = {}
        self._chunk_opened_at = None
        self._bag_start_ns = None
        self._bag_end_ns = None
        self._closed = False
        self.failed = None
        try:
            if os.path.exists(self.folder):
                if not os.path.isdir(self.folder):
                    raise BagExistsError(f'output path {self.folder} exists and is not a folder')
                if os.listdir(self.folder):
                    raise BagExistsError(f'output folder {self.folder} already exists and is '
                                         'not empty; choose another name')
            else:
                os.makedirs(self.folder)
            self._open_file()
            self._write_metadata_yaml()
        except BagError:
            raise
        except OSError as error:
            raise BagWriteError(f'cannot create bag {self.folder}: {error.strerror or error}'
                                f' ({type(error).__name__})') from None

    # -- files ------------------------------------------------------------------------------
    def _file_path(self, index):
        return os.path.join(self.folder, f'{self.name}_{index}.mcap')

    def _open_file(self):
        path = self._file_path(len(self._files))
        self._stream = self._opener(path)
        self._mcap = _mcap_file_writer(self._stream, self.options)
        self._mcap.start(profile=fmt.MCAP_PROFILE, library=LIBRARY)
        self._files.append(_FileStats(os.path.basename(path)))
        self._schema_ids = {}
        self._channel_ids = {}
        self._chunk_opened_at = None
        for topic in self.topics.values():
            self._register(topic)

    def _close_file(self):
        self._mcap.add_metadata(fmt.METADATA_RECORD_NAME,
                                {fmt.METADATA_RECORD_KEY: fmt.dump_yaml(self.metadata())})
        self._mcap.finish()
        self._stream.close()
        self._mcap = None
        self._stream = None

    def _register(self, topic):
        schema_id = self._schema_ids.get(topic.type_name)
        if schema_id is None:
            if topic.definition is not None:
                schema_id = self._mcap.register_schema(topic.type_name,
                                                       topic.definition.encoding,
                                                       topic.definition.data)
            else:
                schema_id = self._mcap.register_schema(topic.type_name, '', b'')
            self._schema_ids[topic.type_name] = schema_id
        self._channel_ids[topic.name] = self._mcap.register_channel(
            topic.name, topic.serialization_format, schema_id,
            {fmt.CHANNEL_QOS_KEY: fmt.channel_qos_metadata(topic.offered_qos_profiles),
             fmt.CHANNEL_TYPE_HASH_KEY: topic.type_hash})

    def _check_writable(self):
        if self.failed is not None:
            raise BagWriteError(self.failed)
        if self._closed:
            raise BagWriteError(f'bag {self.folder} is closed')

    def _write_failed(self, error):
        """Remember why writing failed (the writer is closed for writing from now on)."""
        path = self._stream.path if hasattr(self._stream, 'path') else self.folder
        reason = ('the disk is full' if error.errno == errno.ENOSPC
                  else (error.strerror or str(error)))
        self.failed = f'writing {path} failed: {reason} ({errno.errorcode.get(error.errno, "")})'
        return BagWriteError(self.failed)

    def _guard(self, action):
        self._check_writable()
        try:
            return action()
        except OSError as error:
            raise self._write_failed(error) from None

    # -- API --------------------------------------------------------------------------------
    def add_topic(self, name, type_name, definition, offered_qos_profiles, type_hash,
                  serialization_format=fmt.MESSAGE_ENCODING):
        """Declare a topic (once); it gets a channel in this and every later file."""
        if name in self.topics:
            return self.topics[name]
        topic = TopicRecord(name, type_name, definition, list(offered_qos_profiles), type_hash,
                            serialization_format)
        self.topics[name] = topic
        self._guard(lambda: self._register(topic))
        return topic

    def write(self, topic_name, data, log_time_ns, publish_time_ns, sequence=0):
        """Append one message (CDR bytes as received, any bytes-like object) to the current
        file; split if due."""
        topic = self.topics.get(topic_name)
        if topic is None:
            raise KeyError(f'topic {topic_name!r} was not added to the bag')
        log_time_ns = int(log_time_ns)
        stats = self._files[-1]
        if stats.message_count and self._split_due(log_time_ns):
            self._guard(self._split)
            stats = self._files[-1]
        self._check_writable()
        try:  # no _guard closure here: this runs for every message
            self._mcap.add_message(self._channel_ids[topic_name], log_time_ns, data,
                                   int(publish_time_ns), int(sequence) & 0xFFFFFFFF)
        except OSError as error:
            raise self._write_failed(error) from None
        if self._chunk_opened_at is None:
            self._chunk_opened_at = time.monotonic()
        topic.message_count += 1
        topic.byte_count += len(data)
        if stats.message_count == 0:
            stats.start_ns = stats.end_ns = log_time_ns
        elif log_time_ns < stats.start_ns:
            stats.start_ns = log_time_ns
        elif log_time_ns > stats.end_ns:
            stats.end_ns = log_time_ns
        stats.message_count += 1
        if self._bag_start_ns is None:
            self._bag_start_ns = self._bag_end_ns = log_time_ns
        elif log_time_ns < self._bag_start_ns:
            self._bag_start_ns = log_time_ns
        elif log_time_ns > self._bag_end_ns:
            self._bag_end_ns = log_time_ns

    def _split_due(self, log_time_ns):
        stats = self._files[-1]
        if stats.message_count == 0:
            return False
        if self.options.max_bag_size and self._stream.tell() >= self.options.max_bag_size:
            return True
        return bool(self.options.max_bag_duration) and (
            log_time_ns - stats.start_ns >= self.options.max_bag_duration * 1e9)

    def _split(self):
        self._close_file()
        self._open_file()
        self._write_metadata_yaml()

    def poll(self):
        """Close the open chunk if it holds messages older than ``max_chunk_duration``."""
        if (self._chunk_opened_at is not None and self._mcap is not None
                and time.monotonic() - self._chunk_opened_at >= self.options.max_chunk_duration):
            self._guard(self._mcap.finish_chunk)
            self._chunk_opened_at = None

    def close(self):
        """Finish the current file (summary, rosbag2 metadata record) and write metadata.yaml."""
        if self._closed:
            return
        try:
            if self.failed is None and self._mcap is not None:
                self._guard(self._close_file)
            if self.failed is None:
                try:
                    self._write_metadata_yaml()
                except OSError as error:
                    self.failed = f'writing {self.folder}/metadata.yaml failed: {error.strerror}'
                    raise BagWriteError(self.failed) from None
        finally:
            self._closed = True
            if self._stream is not None:
                try:
                    self._stream.close()
                except OSError:
                    pass

    # -- metadata ---------------------------------------------------------------------------
    def metadata(self):
        start = self._bag_start_ns or 0
        duration = (self._bag_end_ns - self._bag_start_ns) if self._bag_start_ns is not None else 0
        topics = [fmt.topic_information(t.name, t.type_name, t.offered_qos_profiles, t.type_hash,
                                        t.message_count, t.serialization_format)
                  for t in self.topics.values()]
        files = [fmt.file_information(f.path, f.start_ns, f.end_ns - f.start_ns, f.message_count)
                 for f in self._files]
        return fmt.bag_metadata(start, duration, sum(t.message_count for t in self.topics.values()),
                                topics, files, self.options.custom_data)

    def _write_metadata_yaml(self):
        fmt.write_metadata_yaml(self.folder, self.metadata())

    @property
    def file_paths(self):
        return [os.path.join(self.folder, f.path) for f in self._files]

    @property
    def bytes_written(self):
        if self._stream is None:
            return sum(os.path.getsize(p) for p in self.file_paths if os.path.exists(p))
        closed = sum(os.path.getsize(p) for p in self.file_paths[:-1] if os.path.exists(p))
        return closed + self._stream.tell()


class QueuedBagWriter:
    """A :class:`BagWriter` fed through a queue by a writer thread.

    The subscription callbacks only append to the queue (cheap, never blocks on the disk); the
    thread writes, closes chunks on time and stops at the first write error, which
    :attr:`error` then holds.  ``max_queue_bytes`` bounds the memory of a backlog; messages
    beyond it are counted in ``dropped_queue_full`` per topic (never silently lost).

    The thread writes what is queued every ``write_period`` seconds, or as soon as
    ``wake_bytes`` are queued: waking it for every message cost a thread switch and a GIL
    hand-over per message.
    """

    def __init__(self, writer, max_queue_bytes=512 * 1024 * 1024, write_period=0.02,
                 wake_bytes=8 * 1024 * 1024):
        self.writer = writer
        self.max_queue_bytes = int(max_queue_bytes)
        self.write_period = float(write_period)
        self.wake_bytes = int(wake_bytes)
        self._queue = deque()
        self._queued_bytes = 0
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = False
        self.error = None
        self.dropped_queue_full = {}
        self.on_error = None
        self._thread = threading.Thread(target=self._run, name='bag_writer', daemon=True)
        self._thread.start()

    def add_topic(self, *args, **kwargs):
        with self._lock:
            self._queue.append(('topic', args, kwargs))
        self._wake.set()

    def write(self, topic_name, data, log_time_ns, publish_time_ns, sequence=0):
        """Queue one message; False if it was refused (queue full or writer failed)."""
        if self.error is not None:
            return False
        size = len(data)
        with self._lock:
            if self._queued_bytes + size > self.max_queue_bytes:
                self.dropped_queue_full[topic_name] = self.dropped_queue_full.get(topic_name, 0) + 1
                return False
            self._queued_bytes += size
            self._queue.append(('msg', (topic_name, data, log_time_ns, publish_time_ns, sequence),
                                None))
            wake = self._queued_bytes >= self.wake_bytes
        if wake:
            self._wake.set()
        return True

    @property
    def queued_bytes(self):
        return self._queued_bytes

    def _run(self):
        while True:
            self._wake.wait(timeout=self.write_period)
            self._wake.clear()
            while True:
                with self._lock:
                    if not self._queue:
                        break
                    kind, args, kwargs = self._queue.popleft()
                    if kind == 'msg':
                        self._queued_bytes -= len(args[1])
                if self.error is not None:
                    continue
                try:
                    if kind == 'msg':
                        self.writer.write(*args)
                    else:
                        self.writer.add_topic(*args, **kwargs)
                except BagError as error:
                    self._fail(str(error))
                except Exception as error:  # an unexpected bug must still stop the recording
                    self._fail(f'bag writer failed: {type(error).__name__}: {error}')
            if self.error is None:
                try:
                    self.writer.poll()
                except BagError as error:
                    self._fail(str(error))
            if self._stop:
                with self._lock:
                    if not self._queue:
                        return

    def _fail(self, message):
        if self.error is None:
            self.error = message
            if self.on_error is not None:
                self.on_error(message)

    def close(self, timeout=30.0):
        """Write what is queued, finish the bag; returns :attr:`error` (None when all went well)."""
        self._stop = True
        self._wake.set()
        self._thread.join(timeout)
        if self._thread.is_alive():
            self._fail(f'the bag writer did not finish the queue within {timeout} s')
        try:
            self.writer.close()
        except BagError as error:
            self._fail(str(error))
        return self.error
