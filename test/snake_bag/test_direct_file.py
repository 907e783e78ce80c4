"""The crash-safe file buffers nothing: what was written is in the file at once."""
import os

import pytest
from snake_bag.direct_file import DirectFile


def test_every_write_is_in_the_file_before_close(tmp_path):
    path = tmp_path / 'data.mcap'
    handle = DirectFile(str(path), fsync_period=-1.0)  # never fsync before close
    try:
        for index in range(50):
            handle.write(bytes([index]) * 1000)
            assert path.read_bytes() == b''.join(bytes([i]) * 1000 for i in range(index + 1))
        assert handle.tell() == 50_000
    finally:
        handle.close()
    handle.close()  # closing twice is harmless
    assert os.path.getsize(path) == 50_000


def test_an_existing_file_is_never_overwritten(tmp_path):
    path = tmp_path / 'taken.mcap'
    path.write_bytes(b'recorded before')
    with pytest.raises(FileExistsError, match='taken.mcap'):
        DirectFile(str(path), fsync_period=1.0)
    assert path.read_bytes() == b'recorded before'


def test_sync_at_the_period_keeps_writing(tmp_path):
    path = tmp_path / 'synced.mcap'
    handle = DirectFile(str(path), fsync_period=0.0)  # fsync (and drop the pages) every write
    for _ in range(20):
        handle.write(b'x' * 4096)
    handle.close()
    assert path.read_bytes() == b'x' * 4096 * 20
