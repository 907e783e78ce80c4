"""
Bags we write are read back identically by rosbags (AnyReader), mcap_ros2 and our reader.

Splits, the rosbag2 records, and the write errors.
"""
from pathlib import Path
from test.snake_bag.support import (
    add_topic,
    joint_state_cdr,
    messages_of_complete_chunks,
    STORE,
    T0,
    write_sample_bag,
)

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.highlevel import AnyReader
from snake_bag import rosbag2_format as fmt
from snake_bag.bag_writer import BagWriter
from snake_bag.errors import BagExistsError, BagWriteError
from snake_bag.reader import BagReader
from snake_bag.writer_options import WriterOptions

_ = STORE


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_rosbags_mcap_ros2_and_our_reader_agree_byte_for_byte(tmp_path, compression):
    folder = tmp_path / 'bag'
    written = write_sample_bag(str(folder), WriterOptions(compression=compression,
                                                          chunk_size=8192))
    with AnyReader([Path(folder)]) as reader:  # checks type hashes against the schemas
        from_rosbags = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        decoded = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert from_rosbags == written
    with open(folder / 'bag_0.mcap', 'rb') as handle:
        from_mcap = [(c.topic, m.log_time, decoded_message) for _, c, m, decoded_message in
                     make_reader(handle, decoder_factories=[DecoderFactory()])
                     .iter_decoded_messages()]
    assert [(topic, t) for topic, t, _ in from_mcap] == [(w[0], w[1]) for w in written]
    for (topic, _, ours), theirs in zip(from_mcap, decoded):
        if topic == '/js':
            assert list(ours.position) == list(theirs.position)
            assert ours.header.stamp.nanosec == theirs.header.stamp.nanosec
        else:
            assert ours.pose.position.x == theirs.pose.position.x
    with BagReader(str(folder)) as bag:
        assert [(m.topic, m.log_time_ns, m.data) for m in bag.messages()] == written
        assert bag.topics['/js'].message_count == sum(1 for w in written if w[0] == '/js')
        assert bag.compressions == [compression]
        assert bag.files[0].profile == 'ros2'


def test_split_by_size_lists_every_file_in_metadata(tmp_path):
    folder = tmp_path / 'split'
    written = write_sample_bag(str(folder), WriterOptions(chunk_size=2048, max_bag_size=6000,
                                                          compression='lz4'))
    metadata = fmt.read_metadata_yaml(str(folder))
    files = metadata['relative_file_paths']
    assert len(files) >= 3 and files[:2] == ['split_0.mcap', 'split_1.mcap']
    assert sum(f['message_count'] for f in metadata['files']) == len(written)
    with AnyReader([Path(folder)]) as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == [w[2] for w in written]


def test_mcap_has_rosbag2_channel_and_metadata_records(tmp_path):
    from mcap.reader import make_reader
    folder = tmp_path / 'records'
    write_sample_bag(str(folder), count=8)
    with open(folder / 'records_0.mcap', 'rb') as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
    channel = next(c for c in summary.channels.values() if c.topic == '/js')
    assert channel.message_encoding == 'cdr'
    assert summary.schemas[channel.schema_id].encoding == 'ros2msg'
    assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    assert fmt.parse_qos_profiles(channel.metadata['offered_qos_profiles'])[0]['depth'] == 0
    (record,) = [r for r in records if r.name == 'rosbag2']
    import yaml
    embedded = yaml.safe_load(record.metadata['serialized_metadata'])
    assert embedded['version'] == 9 and embedded['message_count'] == 10


def test_disk_full_is_a_clear_error(tmp_path):
    def full_disk(path):
        handle = open('/dev/full', 'wb', buffering=0)
        handle.path = path
        return handle
    writer = BagWriter(str(tmp_path / 'full'), WriterOptions(chunk_size=1024),
                       opener=full_disk)
    with pytest.raises(BagWriteError, match='disk is full'):
        write_sample_bag_into(writer)


def write_sample_bag_into(writer):
    add_topic(writer, '/js', 'sensor_msgs/msg/JointState')
    for index in range(100):
        writer.write('/js', joint_state_cdr(index, index), index, index)


def test_existing_bag_and_unwritable_path_are_refused(tmp_path):
    write_sample_bag(str(tmp_path / 'taken'), count=4)
    with pytest.raises(BagExistsError, match='already exists'):
        BagWriter(str(tmp_path / 'taken'))
    (tmp_path / 'a_file').write_text('x')
    with pytest.raises(BagWriteError, match='cannot create bag'):
        BagWriter(str(tmp_path / 'a_file' / 'bag'))


def test_message_data_may_be_any_bytes_like_object(tmp_path):
    writer = BagWriter(str(tmp_path / 'views'), WriterOptions(chunk_size=1024))
    add_topic(writer, '/a', 'std_msgs/msg/String')
    payloads = [bytes(range(200)), bytearray(b'\x01' * 3000), memoryview(b'abc' * 700)[5:900]]
    for index, payload in enumerate(payloads):
        writer.write('/a', payload, T0 + index, T0 + index, index)
    writer.close()
    with BagReader(str(tmp_path / 'views')) as bag:
        assert [m.data for m in bag.messages()] == [bytes(p) for p in payloads]


def test_every_completed_chunk_is_in_the_file_before_close(tmp_path):
    """What SIGKILL leaves: the chunks closed so far, readable by mcap's stream reader."""
    writer = BagWriter(str(tmp_path / 'open'), WriterOptions(chunk_size=2048,
                                                             compression='zstd'))
    add_topic(writer, '/js', 'sensor_msgs/msg/JointState')
    messages = [joint_state_cdr(T0 + index, index) for index in range(300)]
    for index, data in enumerate(messages):
        writer.write('/js', data, T0 + index, T0 + index, index)
    # the file ends inside the open chunk's place: no summary yet
    on_disk = [data for _, data in messages_of_complete_chunks(writer.file_paths[0])]
    assert len(on_disk) > 250 and on_disk == messages[:len(on_disk)]
    writer.close()
