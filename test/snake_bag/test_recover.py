"""
Recovery of a cut-off MCAP file keeps the messages of every complete chunk.

And reindex rebuilds metadata.yaml from the files.
"""
import os
from test.snake_bag.support import messages_of_complete_chunks, write_sample_bag

from mcap.records import Chunk
from mcap.stream_reader import StreamReader
import pytest
from snake_bag import rosbag2_format as fmt
from snake_bag.reader import BagReader
from snake_bag.recover import recover_bag, reindex
from snake_bag.writer_options import WriterOptions


def test_a_cut_off_file_keeps_every_complete_chunk(tmp_path):
    folder = tmp_path / 'cut'
    written = write_sample_bag(str(folder), WriterOptions(compression='lz4', chunk_size=2048),
                               count=400)
    path = folder / 'cut_0.mcap'
    with open(path, 'r+b') as handle:  # what SIGKILL leaves: no summary, a record cut in two
        handle.truncate(int(os.path.getsize(path) * 0.6))
    expected = [data for _, data in messages_of_complete_chunks(path)]
    assert 100 < len(expected) < len(written)

    results, metadata = recover_bag(str(folder))
    assert not results[0].was_complete and results[0].messages == len(expected)
    assert results[0].bytes_dropped > 0 and (folder / 'cut_0.mcap.damaged').exists()
    assert metadata['message_count'] == len(expected)
    with BagReader(str(folder)) as bag:
        assert [m.data for m in bag.messages()] == [w[2] for w in written[:len(expected)]]


def test_reindex_rebuilds_the_counts_of_metadata_yaml(tmp_path):
    folder = tmp_path / 'bag'
    written = write_sample_bag(str(folder), WriterOptions(max_bag_size=6000, chunk_size=2048))
    original = fmt.read_metadata_yaml(str(folder))
    (folder / 'metadata.yaml').unlink()
    rebuilt = reindex(str(folder))
    assert rebuilt['message_count'] == original['message_count'] == len(written)
    assert rebuilt['relative_file_paths'] == original['relative_file_paths']
    assert fmt.read_metadata_yaml(str(folder))['message_count'] == len(written)


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

def _chunk_spans(path):
    """``[(start, end)]`` byte spans of the Chunk records of ``path``, in file order."""
    spans = []
    with open(path, 'rb') as handle:
        reader = StreamReader(handle, emit_chunks=True)
        start = 8
        for record in reader.records:
            end = handle.tell()
            if isinstance(record, Chunk):
                spans.append((start, end))
            start = end
    return spans


def _sample_file(tmp_path, compression, chunk_crc=False):
    folder = tmp_path / compression
    write_sample_bag(str(folder), WriterOptions(compression=compression, chunk_size=2048,
                                                chunk_crc=chunk_crc), count=200)
    (name,) = [n for n in os.listdir(folder) if n.endswith('.mcap')]
    return str(folder / name)


def test_a_file_cut_at_a_record_boundary_keeps_its_chunks_as_chunks(tmp_path):
    from snake_bag.recover import scan_complete_chunks
    path = _sample_file(tmp_path, 'lz4')
    spans = _chunk_spans(path)
    cut = str(tmp_path / 'cut.mcap')
    with open(path, 'rb') as source, open(cut, 'wb') as target:
        target.write(source.read(spans[2][1]))          # ends right after the third chunk
    _, _, _, items, end_offset, reason = scan_complete_chunks(cut)
    assert reason.startswith('the file ends inside a record after byte')
    assert end_offset == spans[2][1]
    assert [kind for kind, _ in items] == ['chunk', 'chunk', 'chunk']


def test_a_flipped_byte_inside_an_uncompressed_chunk_fails_its_crc(tmp_path):
    from snake_bag.recover import scan_complete_chunks
    path = _sample_file(tmp_path, 'none', chunk_crc=True)
    spans = _chunk_spans(path)
    with open(path, 'r+b') as handle:
        handle.seek(spans[1][1] - 10)                   # inside the last message of chunk 2
        byte = handle.read(1)
        handle.seek(spans[1][1] - 10)
        handle.write(bytes([byte[0] ^ 0x01]))
    _, _, _, items, end_offset, reason = scan_complete_chunks(path)
    assert [kind for kind, _ in items] == ['chunk']       # the damaged chunk is not kept
    assert end_offset == spans[1][0]                      # after chunk 1 and its indexes
    assert reason.startswith(f'damaged after byte {spans[1][0]}')


def test_a_complete_file_is_left_as_it_is_and_counted_per_topic(tmp_path):
    from snake_bag.recover import recover_file
    folder = tmp_path / 'whole'
    written = write_sample_bag(str(folder), WriterOptions(compression='zstd'), count=40)
    path = str(folder / 'whole_0.mcap')
    with open(path, 'rb') as handle:
        before = handle.read()
    result = recover_file(path)
    per_topic = {}
    for topic, _, _ in written:
        per_topic[topic] = per_topic.get(topic, 0) + 1
    assert (result.path, result.was_complete, result.messages) == (path, True, len(written))
    assert result.per_topic == per_topic == {'/js': 40, '/pose': 10}
    with open(path, 'rb') as handle:
        assert handle.read() == before
    assert sorted(os.listdir(folder)) == ['metadata.yaml', 'whole_0.mcap']


def test_recovery_replaces_a_stale_temporary_and_keeps_the_damaged_original(tmp_path):
    from snake_bag.recover import recover_file
    path = _sample_file(tmp_path, 'lz4')
    with open(path, 'r+b') as handle:
        handle.truncate(int(os.path.getsize(path) * 0.6))
    with open(path, 'rb') as handle:
        damaged = handle.read()
    with open(path + '.recovering', 'wb') as stale:   # left by an earlier, killed recovery
        stale.write(b'garbage')
    result = recover_file(path)
    assert not result.was_complete and result.messages > 0
    assert not os.path.exists(path + '.recovering')
    with open(path + '.damaged', 'rb') as handle:
        assert handle.read() == damaged
    with BagReader(os.path.dirname(path)) as bag:      # the recovered file is whole again
        assert sum(1 for _ in bag.messages()) == result.messages


def _unchunked_file(path):
    """
    Write an MCAP without chunks: top-level Schema, Channel, Message and Metadata records.

    Other writers than rosbag2 (and mcap's own with ``use_chunking=False``) write such files.
    Returns ``(schema ids {name: id}, channel ids {topic: id}, [(channel id, log time, data)])``.
    """
    from mcap.writer import Writer
    with open(path, 'wb') as handle:
        writer = Writer(handle, use_chunking=False)
        writer.start(profile='ros2', library='test')
        schemas = {name: writer.register_schema(name, 'ros2msg', f'# {name}\n'.encode())
                   for name in ('std_msgs/msg/String', 'std_msgs/msg/Int32')}
        channels = {'/words': writer.register_channel('/words', 'cdr',
                                                      schemas['std_msgs/msg/String']),
                    '/numbers': writer.register_channel('/numbers', 'cdr',
                                                        schemas['std_msgs/msg/Int32'])}
        messages = []
        for index in range(6):
            topic = '/words' if index % 2 else '/numbers'
            data = bytes([index]) * (index + 4)
            writer.add_message(channels[topic], 1000 + index, data, 1000 + index, index)
            messages.append((channels[topic], 1000 + index, data))
        writer.add_metadata('calibration', {'camera': 'left'})
        writer.finish()
    return schemas, channels, messages


def _footer_summary_start(path):
    """Return the Footer's summary_start: the byte after DataEnd (MCAP spec, Footer record)."""
    with open(path, 'rb') as handle:
        data = handle.read()
    # the file ends with Footer (opcode, u64 length, u64 summary_start, u64 summary_offset_start,
    # u32 crc) and the 8-byte magic
    footer = data[-8 - 29:-8]
    assert footer[0] == 0x02
    return int.from_bytes(footer[9:17], 'little')


def test_a_complete_unchunked_file_is_scanned_to_its_data_end(tmp_path):
    from snake_bag.recover import scan_complete_chunks
    path = str(tmp_path / 'flat.mcap')
    schemas, channels, messages = _unchunked_file(path)
    header, found_schemas, found_channels, items, end_offset, reason = scan_complete_chunks(path)
    assert header.profile == 'ros2'
    assert {schema_id: record.name for schema_id, record in found_schemas.items()} == {
        schema_id: name for name, schema_id in schemas.items()}
    assert {channel_id: (record.topic, record.schema_id)
            for channel_id, record in found_channels.items()} == {
        channel_id: (topic, schemas['std_msgs/msg/String' if topic == '/words'
                                    else 'std_msgs/msg/Int32'])
        for topic, channel_id in channels.items()}
    assert [kind for kind, _ in items] == ['message'] * len(messages) + ['metadata']
    assert [(m.channel_id, m.log_time, m.data) for _, m in items[:-1]] == messages
    assert items[-1][1].name == 'calibration'
    assert reason == ''
    assert end_offset == _footer_summary_start(path)


def _recovered_records(path):
    """``([(topic, log time, data)], {topic: schema name}, {metadata name: map})`` of ``path``."""
    from mcap.reader import make_reader
    with open(path, 'rb') as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        names = {channel.topic: summary.schemas[channel.schema_id].name
                 for channel in summary.channels.values()}
        recovered = [(channel.topic, message.log_time, message.data)
                     for _, channel, message in reader.iter_messages()]
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
    return recovered, names, metadata


@pytest.mark.parametrize('bytes_short, kept, metadata_kept', [(3, 6, True), (20, 6, False),
                                                              (60, 5, False)])
def test_a_cut_off_unchunked_file_keeps_its_top_level_records(tmp_path, bytes_short, kept,
                                                              metadata_kept):
    """
    The file cut ``bytes_short`` before the end of its DataEnd record.

    3: inside DataEnd; 20: inside the metadata record; 60: inside the sixth message.  Every
    record the writer finished is kept, with its channel's schema.
    """
    from snake_bag.recover import recover_file, scan_complete_chunks
    path = str(tmp_path / 'flat.mcap')
    schemas, channels, messages = _unchunked_file(path)
    with open(path, 'r+b') as handle:
        handle.truncate(_footer_summary_start(path) - bytes_short)
    last_good = scan_complete_chunks(path)[4]
    result = recover_file(path)
    assert not result.was_complete and result.messages == kept
    assert result.reason == (f'the file ends inside a record after byte {last_good} '
                             '(the writer was interrupted)')
    recovered, names, metadata = _recovered_records(path)
    topics = {channel_id: topic for topic, channel_id in channels.items()}
    assert recovered == [(topics[channel_id], time, data)
                         for channel_id, time, data in messages[:kept]]
    assert names == {'/words': 'std_msgs/msg/String', '/numbers': 'std_msgs/msg/Int32'}
    assert ('calibration' in metadata) == metadata_kept
    assert fmt.METADATA_RECORD_NAME in metadata


def test_a_recovered_chunked_file_keeps_each_channel_with_its_own_schema(tmp_path):
    from mcap.reader import make_reader
    from snake_bag.recover import recover_file
    path = _sample_file(tmp_path, 'lz4')
    with open(path, 'rb') as handle:
        summary = make_reader(handle).get_summary()
        expected = {channel.topic: summary.schemas[channel.schema_id].name
                    for channel in summary.channels.values()}
    with open(path, 'r+b') as handle:
        handle.truncate(int(os.path.getsize(path) * 0.6))
    recover_file(path)
    with open(path, 'rb') as handle:
        summary = make_reader(handle).get_summary()
        names = {channel.topic: summary.schemas[channel.schema_id].name
                 for channel in summary.channels.values()}
    assert names == expected and len(set(expected.values())) == 2


def test_a_damaged_chunk_is_named_in_the_reason(tmp_path):
    from snake_bag.recover import scan_complete_chunks
    path = _sample_file(tmp_path, 'none', chunk_crc=True)
    spans = _chunk_spans(path)
    with open(path, 'r+b') as handle:
        handle.seek(spans[1][1] - 10)
        byte = handle.read(1)
        handle.seek(spans[1][1] - 10)
        handle.write(bytes([byte[0] ^ 0x01]))
    reason = scan_complete_chunks(path)[5]
    assert 'crc' in reason.lower() and 'None' not in reason, reason


def test_a_file_without_a_header_is_refused_naming_it(tmp_path):
    from snake_bag.errors import BagReadError
    from snake_bag.recover import scan_complete_chunks
    path = tmp_path / 'magic_only.mcap'
    path.write_bytes(b'\x89MCAP0\r\n')
    with pytest.raises(BagReadError, match='magic_only.mcap has no readable MCAP header'):
        scan_complete_chunks(str(path))


def test_a_complete_file_counts_channels_that_share_a_topic_and_empty_ones(tmp_path):
    from mcap.writer import Writer
    from snake_bag.recover import recover_file
    path = str(tmp_path / 'shared.mcap')
    with open(path, 'wb') as handle:
        writer = Writer(handle)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data\n')
        first = writer.register_channel('/a', 'cdr', schema, {'offered_qos_profiles': ''})
        second = writer.register_channel('/a', 'cdr', schema, {'offered_qos_profiles': 'x'})
        writer.register_channel('/quiet', 'cdr', schema)
        for index, channel in enumerate([first] * 3 + [second] * 2):
            writer.add_message(channel, index, b'\x00' * 8, index)
        writer.finish()
    result = recover_file(path)
    assert result.was_complete and result.messages == 5
    assert result.per_topic == {'/a': 5, '/quiet': 0}


def test_a_failed_rewrite_leaves_the_original_and_no_temporary(tmp_path, monkeypatch):
    import errno

    from snake_bag import recover
    path = _sample_file(tmp_path, 'lz4')
    with open(path, 'r+b') as handle:
        handle.truncate(int(os.path.getsize(path) * 0.6))
    with open(path, 'rb') as handle:
        damaged = handle.read()

    def disk_full(descriptor):
        raise OSError(errno.ENOSPC, 'No space left on device')
    monkeypatch.setattr(recover.os, 'fsync', disk_full)
    with pytest.raises(OSError, match='No space left'):
        recover.recover_file(path)
    assert not os.path.exists(path + '.recovering')
    assert not os.path.exists(path + '.damaged')
    with open(path, 'rb') as handle:
        assert handle.read() == damaged
