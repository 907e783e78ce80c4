"""The reader's errors name the file and what is wrong."""
from test.snake_bag.support import write_sample_bag

import pytest
from snake_bag.errors import BagReadError
from snake_bag.reader import BagReader


def test_reader_errors_name_the_problem(tmp_path):
    with pytest.raises(BagReadError, match='does not exist'):
        BagReader(str(tmp_path / 'missing'))
    (tmp_path / 'text.mcap').write_text('hello')
    with pytest.raises(BagReadError, match='not an MCAP file'):
        BagReader(str(tmp_path / 'text.mcap'))
    folder = tmp_path / 'bag'
    write_sample_bag(str(folder), count=20)
    (folder / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2')
    with pytest.raises(BagReadError, match='metadata.yaml'):
        BagReader(str(folder))
