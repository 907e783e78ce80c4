"""
Writing rosbag2-compatible MCAP bag folders, crash-safely (no rclpy).

A bag is a folder ``<name>/`` holding ``<name>_0.mcap``, ``<name>_1.mcap``, ... (one per split)
and ``metadata.yaml`` (:mod:`snake_bag.rosbag2_format`).  Each MCAP file has profile ``ros2``,
one ``ros2msg`` schema per type, one ``cdr`` channel per topic with the channel metadata
``offered_qos_profiles`` and ``topic_type_hash``, messages with log time = receive time and
publish time = the sender's timestamp (ns since the Unix epoch), chunked and compressed (zstd,
lz4 or none), and the ``rosbag2`` metadata record when the file is closed.

Crash safety:

- The MCAP files are written by ``mcap.writer.Writer``, which hands every record to the file
  object as soon as it is complete (a chunk, then its message indexes; nothing buffered beyond
  the open chunk), into a :class:`snake_bag.direct_file.DirectFile` (no user-space buffer), so
  after SIGKILL the page cache holds every completed chunk; the file is fsync'ed at most every
  ``fsync_period`` seconds (and at close).  :mod:`snake_bag.recover` turns such a file back
  into a complete one.
- A chunk is closed when it exceeds ``chunk_size`` bytes or holds messages older than
  ``max_chunk_duration`` seconds (:meth:`BagWriter.poll`), so slow topics reach the disk too.
- ``metadata.yaml`` is written (atomically) when the bag is opened, at every split and at close.
- A failing write (disk full, I/O error) raises :class:`~snake_bag.errors.BagWriteError`
  naming the file and the OS error; the writer is then closed for writing.
"""
from dataclasses import dataclass
import errno
import os
import time

from mcap.writer import Writer as McapWriter
from snake_bag import rosbag2_format as fmt
from snake_bag.direct_file import DirectFile
from snake_bag.errors import BagError, BagExistsError, BagWriteError
from snake_bag.writer_options import COMPRESSIONS, LIBRARY, WriterOptions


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


@dataclass
class FileStatistics:
    """What metadata.yaml says about one MCAP file of the bag (log times in ns)."""

    path: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0


class BagWriter:
    """
    Writes one bag folder.

    Not thread-safe: one thread writes (see :class:`snake_bag.queued_writer.QueuedBagWriter`).

    ``opener(path) -> file object`` replaces the crash-safe file (tests use it to simulate a full
    disk).
    """

    def __init__(self, folder, options=None, opener=None):
        self.options = (options or WriterOptions()).validate()
        self.folder = os.path.abspath(folder)
        self.name = os.path.basename(os.path.normpath(self.folder))
        self._opener = opener or (lambda path: DirectFile(path, self.options.fsync_period))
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
        self._mcap = McapWriter(self._stream, chunk_size=int(self.options.chunk_size),
                                compression=COMPRESSIONS[self.options.compression],
                                enable_crcs=bool(self.options.chunk_crc))
        self._mcap.start(profile=fmt.MCAP_PROFILE, library=LIBRARY)
        self._files.append(FileStatistics(os.path.basename(path)))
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
        """
        Append one message (CDR bytes as received, any bytes-like object) to the current file.

        Split if due.
        """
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
            self._guard(self._mcap.flush)  # finishes the chunk; DirectFile buffers nothing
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
        count = sum(t.message_count for t in self.topics.values())
        return fmt.bag_metadata(start, duration, count, topics, files, self.options.custom_data)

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
