"""
Reading bags: a rosbag2 folder (metadata.yaml + MCAP files) or a single ``.mcap`` (no rclpy).

Every failure caused by the input (missing path, not MCAP, truncated, corrupt chunk, malformed
metadata) raises :class:`BagReadError` with a message naming the file and what is wrong, so
that the tools print one line instead of a traceback.

Times are ns since the Unix epoch (MCAP log time = receive time, publish time = sender stamp).
"""
from dataclasses import dataclass, field
import glob
import os
import re

from snake_bag import rosbag2_format as fmt
from snake_bag.errors import BagError, BagReadError, MetadataError, TruncatedBagError

MCAP_MAGIC = b'\x89MCAP0\r\n'


@dataclass
class TopicInfo:
    """A topic of a bag, merged over its files."""

    name: str
    type_name: str
    message_count: int = 0
    offered_qos_profiles: list = field(default_factory=list)
    type_hash: str = ''
    serialization_format: str = fmt.MESSAGE_ENCODING
    schema_encoding: str = ''
    schema_text: str = ''
    first_ns: int = None
    last_ns: int = None

    @property
    def rate_hz(self):
        """Mean rate from count and span (0 for fewer than two messages)."""
        if self.message_count < 2 or self.first_ns is None or self.last_ns <= self.first_ns:
            return 0.0
        return (self.message_count - 1) / ((self.last_ns - self.first_ns) * 1e-9)


@dataclass
class BagMessage:
    """One message as recorded: ``data`` the CDR bytes, times in ns since the Unix epoch."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    sequence: int = 0


def describe_error(error):
    """
    Return the text of ``error`` for a user.

    A :class:`BagError`'s message as is, else prefixed with the exception's type (a library's
    message alone is often unclear).
    """
    text = str(error) or type(error).__name__
    return f'{type(error).__name__}: {text}' if not isinstance(error, BagError) else text


def check_mcap_magic(path):
    """:class:`BagReadError` unless ``path`` is a file that starts with the MCAP magic."""
    try:
        with open(path, 'rb') as handle:
            head = handle.read(len(MCAP_MAGIC))
    except IsADirectoryError:
        raise BagReadError(f'{path} is a folder, not an MCAP file') from None
    except OSError as error:
        raise BagReadError(f'cannot open {path}: {error.strerror}') from None
    if head != MCAP_MAGIC:
        raise BagReadError(f'{path} is not an MCAP file (it does not start with the MCAP magic)')


def _bag_files(path):
    """(folder or None, [mcap paths], metadata or None) for a bag folder or an .mcap file."""
    if not os.path.exists(path):
        raise BagReadError(f'bag {path} does not exist')
    if os.path.isfile(path):
        return None, [path], None
    metadata = None
    metadata_path = os.path.join(path, fmt.METADATA_FILENAME)
    if os.path.exists(metadata_path):
        try:
            metadata = fmt.read_metadata_yaml(path)
        except MetadataError as error:
            raise BagReadError(f'{error}; run `snake bag reindex {path}` to rebuild it') from None
        if metadata.get('storage_identifier') != fmt.STORAGE_IDENTIFIER:
            raise BagReadError(f'{metadata_path}: storage_identifier '
                               f'{metadata.get("storage_identifier")!r} is not supported '
                               '(only mcap)')
        files = [os.path.join(path, str(name)) for name in metadata['relative_file_paths']]
        missing = [f for f in files if not os.path.exists(f)]
        if missing:
            raise BagReadError(f'{metadata_path} lists {missing[0]}, which does not exist')
    else:
        files = mcap_files_in_folder(path)
        if not files:
            raise BagReadError(f'{path} has neither metadata.yaml nor .mcap files')
    return path, files, metadata


def mcap_files_in_folder(folder):
    """Return the ``*.mcap`` of ``folder`` in split order (``<name>_<index>.mcap`` by index)."""
    def index(path):
        match = re.search(r'_(\d+)\.mcap$', os.path.basename(path))
        return (int(match.group(1)) if match else 1 << 30, os.path.basename(path))
    return sorted(glob.glob(os.path.join(folder, '*.mcap')), key=index)


class McapFile:
    """One MCAP file with its summary (schemas, channels, statistics, chunk indexes)."""

    def __init__(self, path):
        from mcap.reader import SeekingReader
        self.path = path
        check_mcap_magic(path)
        self._handle = open(path, 'rb')
        try:
            self.size = os.fstat(self._handle.fileno()).st_size
            self._reader = SeekingReader(self._handle)
            self.header = self._reader.get_header()
            try:
                self.summary = self._reader.get_summary()
            except Exception as error:
                raise TruncatedBagError(
                    f'{path} is truncated or its summary is damaged ({describe_error(error)}); '
                    f'recover it with `snake bag recover`') from None
            if self.summary is None or self.summary.statistics is None:
                raise TruncatedBagError(f'{path} has no summary section; recover it with '
                                        '`snake bag recover`')
        except BagError:
            self._handle.close()
            raise
        except Exception as error:
            self._handle.close()
            raise BagReadError(f'{path} is not a readable MCAP file: {describe_error(error)}') \
                from None

    def close(self):
        self._handle.close()

    @property
    def profile(self):
        return self.header.profile

    @property
    def compressions(self):
        return sorted({c.compression or 'none' for c in self.summary.chunk_indexes})

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """Yield (schema, channel, message) in log-time order; ``end_ns`` exclusive."""
        try:
            for schema, channel, message in self._reader.iter_messages(
                    topics=topics, start_time=start_ns, end_time=end_ns, log_time_order=True):
                yield schema, channel, message
        except (GeneratorExit, KeyboardInterrupt):
            raise
        except Exception as error:
            raise BagReadError(f'{self.path} is corrupt: {describe_error(error)}') from None


class BagReader:
    """A bag folder or a single .mcap, opened for reading (use as a context manager)."""

    def __init__(self, path):
        self.path = os.path.abspath(path)
        self.folder, paths, self.metadata = _bag_files(self.path)
        self.files = []
        try:
            for file_path in paths:
                self.files.append(McapFile(file_path))
                if self.files[-1].profile != fmt.MCAP_PROFILE:
                    raise BagReadError(f'{file_path} has MCAP profile '
                                       f'{self.files[-1].profile!r}, not {fmt.MCAP_PROFILE!r}')
        except BaseException:
            self.close()
            raise
        self.topics = self._merge_topics()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        for handle in self.files:
            handle.close()

    def _merge_topics(self):
        topics = {}
        for handle in self.files:
            summary = handle.summary
            counts = summary.statistics.channel_message_counts
            per_channel_span = self._channel_spans(handle)
            for channel_id, channel in summary.channels.items():
                schema = summary.schemas.get(channel.schema_id)
                type_name = schema.name if schema is not None else ''
                info = topics.get(channel.topic)
                if info is None:
                    try:
                        qos = fmt.parse_qos_profiles(channel.metadata.get(fmt.CHANNEL_QOS_KEY, ''))
                    except MetadataError as error:
                        raise BagReadError(f'{handle.path}: topic {channel.topic}: {error}') \
                            from None
                    info = TopicInfo(
                        channel.topic, type_name, offered_qos_profiles=qos,
                        type_hash=channel.metadata.get(fmt.CHANNEL_TYPE_HASH_KEY, ''),
                        serialization_format=channel.message_encoding,
                        schema_encoding=schema.encoding if schema is not None else '',
                        schema_text=(schema.data.decode('utf-8', 'replace')
                                     if schema is not None else ''))
                    topics[channel.topic] = info
                info.message_count += counts.get(channel_id, 0)
                span = per_channel_span.get(channel_id)
                if span:
                    info.first_ns = span[0] if info.first_ns is None else min(info.first_ns,
                                                                              span[0])
                    info.last_ns = span[1] if info.last_ns is None else max(info.last_ns, span[1])
        return topics

    @staticmethod
    def _channel_spans(handle):
        """
        Per channel (first, last) log time.

        From the message indexes of the first and last chunk holding it (exact; falls back to the
        chunk bounds if an index is unreadable).
        """
        from mcap.data_stream import ReadDataStream
        from mcap.records import MessageIndex
        first_chunk, last_chunk = {}, {}
        for index in handle.summary.chunk_indexes:
            for channel_id in index.message_index_offsets:
                first_chunk.setdefault(channel_id, index)
                last_chunk[channel_id] = index

        def times(index, channel_id):
            try:
                handle._handle.seek(index.message_index_offsets[channel_id] + 9)
                records = MessageIndex.read(ReadDataStream(handle._handle)).records
                if records:
                    return [t for t, _ in records]
            except Exception:  # a damaged index only costs precision
                pass
            return [index.message_start_time, index.message_end_time]

        spans = {}
        for channel_id, index in first_chunk.items():
            spans[channel_id] = (min(times(index, channel_id)),
                                 max(times(last_chunk[channel_id], channel_id)))
        return spans

    @property
    def message_count(self):
        return sum(h.summary.statistics.message_count for h in self.files)

    @property
    def start_ns(self):
        starts = [h.summary.statistics.message_start_time for h in self.files
                  if h.summary.statistics.message_count]
        return min(starts) if starts else 0

    @property
    def end_ns(self):
        ends = [h.summary.statistics.message_end_time for h in self.files
                if h.summary.statistics.message_count]
        return max(ends) if ends else 0

    @property
    def duration_ns(self):
        return self.end_ns - self.start_ns if self.message_count else 0

    @property
    def size_bytes(self):
        return sum(h.size for h in self.files)

    @property
    def compressions(self):
        return sorted({c for h in self.files for c in h.compressions})

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """:class:`BagMessage` of the selected topics in log-time order (file after file)."""
        for handle in self.files:
            stats = handle.summary.statistics
            if stats.message_count == 0:
                continue
            if end_ns is not None and stats.message_start_time >= end_ns:
                continue
            if start_ns is not None and stats.message_end_time < start_ns:
                continue
            for schema, channel, message in handle.messages(topics, start_ns, end_ns):
                yield BagMessage(channel.topic, schema.name if schema is not None else '',
                                 message.log_time, message.publish_time, message.data,
                                 message.sequence)


def decode_cdr(type_name, data):
    """
    Deserialize CDR ``data`` of ``type_name`` with the installed message class (rclpy).

    Raises :class:`BagReadError` if the type is unknown here or the bytes do not decode.
    """
    from msg_schemas.contract import message_class
    try:
        cls = message_class(type_name)
    except LookupError:
        raise BagReadError(f'message type {type_name!r} is not installed here') from None
    from rclpy.serialization import deserialize_message
    try:
        return deserialize_message(data, cls)
    except Exception as error:
        raise BagReadError(f'a {type_name} message does not decode: {describe_error(error)}') \
            from None


__all__ = ['BagReader', 'BagMessage', 'TopicInfo', 'decode_cdr', 'mcap_files_in_folder']
