"""
The recorder's logic without ROS: options, topic selection, queue depths, statistics.

:mod:`snake_bag.recorder_node` wires these to rclpy.  Topic selection follows
``ros2 bag record``: with neither ``topics`` nor ``regex`` every topic is recorded (``-a``),
otherwise the listed topics plus those matching ``regex`` (full match); ``exclude_topics`` and
``exclude_regex`` then remove topics; hidden topics (a name token starting with ``_``) only with
``include_hidden_topics``.
"""
from dataclasses import dataclass, field
import datetime
import re

from msg_schemas.contract import contract_topic
from msg_schemas.qos import depth_for_rate
from snake_bag.errors import RecorderConfigError
from snake_bag.writer_options import WriterOptions

#: the recorder's storage options: WriterOptions' fields of the same names, defaults and types
STORAGE_OPTIONS = ('compression', 'chunk_size', 'max_bag_size', 'max_bag_duration',
                   'max_chunk_duration', 'fsync_period', 'reserve_bytes')


@dataclass
class RecorderConfig:
    """
    Options of the recorder (ROS parameters of the same names; config/recorder.yaml).

    Sizes in bytes, durations in seconds.  Subscription history depths
    (:func:`queue_depth_for`): topics of the contract get ``queue_seconds`` of their nominal
    rate (at least ``min_queue_depth``); topics of small messages get at least ``queue_depth``
    (their actual rate may exceed the nominal one: joint states are nominally 200 Hz, the
    driver can publish 500 Hz); ``drain_period`` is how often queued messages are taken.
    """

    output: str = ''
    # images gain almost nothing from lz4, which costs 0.27 core at 110 MB/s (docs/recording.md)
    compression: str = 'none'
    chunk_size: int = WriterOptions.chunk_size
    max_bag_size: int = WriterOptions.max_bag_size
    max_bag_duration: float = WriterOptions.max_bag_duration
    max_chunk_duration: float = WriterOptions.max_chunk_duration
    fsync_period: float = WriterOptions.fsync_period
    reserve_bytes: int = WriterOptions.reserve_bytes
    topics: list = field(default_factory=list)
    regex: str = ''
    exclude_topics: list = field(default_factory=list)
    exclude_regex: str = ''
    include_hidden_topics: bool = False
    discovery_period: float = 0.1
    drain_period: float = 0.01
    queue_depth: int = 1000
    min_queue_depth: int = 100
    queue_seconds: float = 1.0
    max_queue_bytes: int = 512 * 1024 * 1024
    diagnostics_period: float = 1.0
    frames: bool = True
    cameras_config: str = 'cameras'
    extrinsics_config: str = 'extrinsics'
    exit_on_write_error: bool = False

    def validate(self):
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as error:
                raise RecorderConfigError(f'{name} {getattr(self, name)!r} is not a valid '
                                          f'regular expression: {error}') from None
        for name in ('topics', 'exclude_topics'):
            for topic in getattr(self, name):
                if not isinstance(topic, str) or not topic.startswith('/'):
                    raise RecorderConfigError(f'{name} entry {topic!r} must be an absolute '
                                              'topic name (starting with /)')
        positive = ('discovery_period', 'queue_seconds', 'diagnostics_period', 'drain_period')
        for name in positive:
            if not getattr(self, name) > 0:
                raise RecorderConfigError(f'{name} {getattr(self, name)!r} must be > 0')
        for name in ('queue_depth', 'min_queue_depth', 'max_queue_bytes'):
            if int(getattr(self, name)) < 1:
                raise RecorderConfigError(f'{name} {getattr(self, name)!r} must be >= 1')
        try:      # compression, chunk and split sizes, chunk duration
            self.writer_options().validate()
        except ValueError as error:
            raise RecorderConfigError(str(error)) from None
        return self

    def writer_options(self):
        """
        Return the :class:`WriterOptions` of these storage options.

        Each as the writer's type.
        """
        return WriterOptions(**{name: type(getattr(WriterOptions, name))(getattr(self, name))
                                for name in STORAGE_OPTIONS})

    def output_folder(self, now=None):
        """``output``, or rosbag2's default name ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
        if self.output:
            return self.output
        now = now or datetime.datetime.now()
        return now.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


#: The recorder node's ROS parameters: (name, kind, description, range or None); each is the
#: :class:`RecorderConfig` field of the same name, whose default it takes.
PARAMETERS = [
    ('output', 'str', 'Bag folder to create (must not exist or be empty); empty = '
                      'rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory.', None),
    ('compression', 'str', 'MCAP chunk compression: lz4, zstd or none.', None),
    ('chunk_size', 'int', 'MCAP chunk size [bytes] before compression.', (1024, 1 << 30)),
    ('max_bag_size', 'int', 'Split the bag when a file reaches this size [bytes]; 0 = never.',
     (0, 1 << 62)),
    ('max_bag_duration', 'float', 'Split the bag when a file spans this long [s]; 0 = never.',
     (0.0, 1e9)),
    ('max_chunk_duration', 'float', 'Close a chunk holding messages this old [s] (crash '
                                    'safety for slow topics).', (0.01, 3600.0)),
    ('fsync_period', 'float', 'fsync the file at most this often [s]; negative = only at '
                              'close.', (-1.0, 3600.0)),
    ('reserve_bytes', 'int', 'Space kept allocated in the bag folder (.reserve) and freed when '
                             'the disk fills, for the file summary and metadata.yaml [bytes]; '
                             '0 = none.', (0, 1 << 30)),
    ('topics', 'str[]', 'Topics to record (absolute names); empty with empty regex = all.', None),
    ('regex', 'str', 'Also record topics fully matching this regular expression.', None),
    ('exclude_topics', 'str[]', 'Topics never to record.', None),
    ('exclude_regex', 'str', 'Never record topics fully matching this regular expression.', None),
    ('include_hidden_topics', 'bool', 'Record hidden topics (a name token starting with _).',
     None),
    ('discovery_period', 'float', 'Graph polling period for new topics [s].', (0.01, 60.0)),
    ('drain_period', 'float', "Take the recorded topics' messages in batches this often [s] "
                              '(subscription depths cover it many times).', (0.001, 0.5)),
    ('queue_depth', 'int', 'Subscription depth of topics of small messages whose rate is '
                           'unknown, and the least depth of every small-message topic.',
     (1, 100000)),
    ('min_queue_depth', 'int', 'Smallest subscription depth.', (1, 100000)),
    ('queue_seconds', 'float', 'Contract topics get this many seconds of their rate as depth.',
     (0.01, 60.0)),
    ('max_queue_bytes', 'int', 'Bound of the writer backlog [bytes]; beyond it messages are '
                               'counted as dropped.', (1, 1 << 40)),
    ('diagnostics_period', 'float', 'Period of the statistics on the diagnostics topic [s].',
     (0.05, 3600.0)),
    ('frames', 'bool', 'Write /tf_static (the cameras in world) and /tf (world -> each head, '
                       'from the head poses) into the bag (snake_vision.frames).', None),
    ('cameras_config', 'str', 'Stereo intrinsics for the camera frame names (config/vision name '
                              'or path).', None),
    ('extrinsics_config', 'str', 'Camera poses in world for /tf_static (config/vision name or '
                                 'path).', None),
    ('exit_on_write_error', 'bool', 'Exit (code 1) when writing fails; default: stop recording, '
                                    'close the bag and stay up reporting the error.', None),
]

#: Storage options: fixed once the bag is open.
FIXED_AFTER_START = ('output', 'compression', 'chunk_size', 'max_bag_size', 'max_bag_duration',
                     'max_chunk_duration', 'fsync_period', 'reserve_bytes', 'queue_depth',
                     'min_queue_depth', 'queue_seconds', 'max_queue_bytes', 'frames',
                     'cameras_config', 'extrinsics_config')


def config_from_parameters(values):
    """
    Return a validated :class:`RecorderConfig` from parameter values (name -> value).

    A string-array parameter may be ``None`` (rclpy's unset empty array) or hold empty strings
    (``topics:=['']`` on a command line): both mean no entry.

    >>> config_from_parameters({'topics': [''], 'exclude_topics': None}).topics
    []
    >>> config_from_parameters({'regex': '('})
    Traceback (most recent call last):
    ...
    snake_bag.errors.RecorderConfigError: regex '(' is not a valid regular expression: ...
    """
    values = dict(values)
    for name, kind, _, _ in PARAMETERS:
        if kind == 'str[]' and name in values:
            values[name] = [v for v in (values[name] or []) if v]
    return RecorderConfig(**values).validate()


def is_hidden_topic(name):
    """Return a topic with a name token starting with ``_`` (rcl's hidden-topic rule)."""
    return any(token.startswith('_') for token in name.split('/') if token)


class TopicSelector:
    """Decides which discovered topics to record (see the module docstring)."""

    def __init__(self, topics=(), regex='', exclude_topics=(), exclude_regex='',
                 include_hidden_topics=False):
        self.topics = set(topics)
        self.regex = re.compile(regex) if regex else None
        self.exclude_topics = set(exclude_topics)
        self.exclude_regex = re.compile(exclude_regex) if exclude_regex else None
        self.include_hidden_topics = include_hidden_topics

    @classmethod
    def from_config(cls, config):
        return cls(config.topics, config.regex, config.exclude_topics, config.exclude_regex,
                   config.include_hidden_topics)

    @property
    def record_all(self):
        return not self.topics and self.regex is None

    def selected(self, name):
        if name in self.exclude_topics:
            return False
        if self.exclude_regex is not None and self.exclude_regex.fullmatch(name):
            return False
        if name in self.topics:  # an explicitly listed topic is recorded even if hidden
            return True
        if is_hidden_topic(name) and not self.include_hidden_topics:
            return False
        if self.record_all:
            return True
        return self.regex is not None and self.regex.fullmatch(name) is not None


#: Types whose messages are large (an image is ~1 MB): their depth follows the rate only, so
#: that a second of history does not become a gigabyte.
LARGE_MESSAGE_TYPES = frozenset({
    'sensor_msgs/msg/Image', 'sensor_msgs/msg/CompressedImage', 'sensor_msgs/msg/PointCloud2',
    'sensor_msgs/msg/LaserScan', 'nav_msgs/msg/OccupancyGrid', 'stereo_msgs/msg/DisparityImage',
})


def queue_depth_for(topic_name, config, contract_topics, type_name=None):
    """
    Subscription history depth for ``topic_name`` (of type ``type_name``).

    Contract topics (in any namespace): ``queue_seconds`` of the contract rate (at least the
    contract depth and ``min_queue_depth``).  Small-message topics get at least ``queue_depth``
    whatever their rate (a 1 kHz topic of unknown rate gets a full second; a small message costs a
    few hundred bytes of history).  A large-message topic of unknown rate gets ``min_queue_depth``.
    """
    large = type_name in LARGE_MESSAGE_TYPES
    in_namespace = contract_topic(topic_name)   # e.g. /snake2/snake/joint_states
    for spec in contract_topics.values():
        same = spec.name == topic_name or (in_namespace and in_namespace[0] == spec.key)
        if same and spec.rate_hz > 0:
            depth = max(int(config.min_queue_depth), spec.depth,
                        depth_for_rate(spec.rate_hz, config.queue_seconds,
                                       int(config.min_queue_depth)))
            if not (large or spec.type_name in LARGE_MESSAGE_TYPES):
                depth = max(depth, int(config.queue_depth))
            return depth
    return int(config.min_queue_depth) if large else int(config.queue_depth)


@dataclass
class TopicStatistics:
    """Counters of one recorded topic."""

    name: str
    type_name: str
    received: int = 0
    bytes_received: int = 0
    sequence_gaps: int = 0
    lost_reported: int = 0
    queue_full: int = 0
    _last_sequence: int = None

    def observe(self, size, sequence, single_publisher):
        """
        Count a received message; a jump in the publisher's sequence number is a drop.

        Sequence numbers are per publisher, so gaps are only counted while the topic has
        exactly one publisher; a smaller number (publisher restarted) starts over.
        """
        self.received += 1
        self.bytes_received += size
        if sequence is None or sequence <= 0:
            self._last_sequence = None
            return 0
        gap = 0
        if single_publisher and self._last_sequence is not None and sequence > self._last_sequence:
            gap = sequence - self._last_sequence - 1
            self.sequence_gaps += gap
        self._last_sequence = sequence if single_publisher else None
        return gap

    @property
    def dropped(self):
        # Gaps and the middleware's lost-sample events count the same losses from two sides.
        return max(self.sequence_gaps, self.lost_reported) + self.queue_full


def statistics_table(stats, written_counts, bytes_written=None):
    """Return a text table of the per-topic counters (shown when the recorder exits)."""
    rows = [('topic', 'type', 'received', 'written', 'dropped', 'MB')]
    for name in sorted(stats):
        s = stats[name]
        rows.append((name, s.type_name, str(s.received), str(written_counts.get(name, 0)),
                     str(s.dropped), f'{s.bytes_received / 1e6:.1f}'))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ['  '.join(cell.ljust(w) if i < 2 else cell.rjust(w)
                       for i, (cell, w) in enumerate(zip(row, widths))) for row in rows]
    total_received = sum(s.received for s in stats.values())
    total_written = sum(written_counts.get(n, 0) for n in stats)
    total_dropped = sum(s.dropped for s in stats.values())
    footer = (f'total: {len(stats)} topics, {total_received} received, {total_written} written, '
              f'{total_dropped} dropped')
    if bytes_written is not None:
        footer += f', {bytes_written / 1e6:.1f} MB on disk'
    return '\n'.join(lines + [footer])
