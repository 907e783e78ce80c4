"""
Recovery of a cut-off MCAP file keeps the messages of every complete chunk.

And reindex rebuilds metadata.yaml from the files.
"""
import os
from test.snake_bag.support import messages_of_complete_chunks, write_sample_bag

from mcap.records import Chunk
from mcap.stream_reader import StreamReader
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
