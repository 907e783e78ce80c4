"""
Recovery of a cut-off MCAP file keeps the messages of every complete chunk.

And reindex rebuilds metadata.yaml from the files.
"""
import os
from test.snake_bag.support import messages_of_complete_chunks, write_sample_bag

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
